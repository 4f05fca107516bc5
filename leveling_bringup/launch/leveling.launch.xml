<?xml version="1.0"?>
<!--
  The leveling stack: the simulated rig, the simulated inclinometer, the T2FNN (or T1FNN)
  controller and, optionally, a bag recorder, in one ROS namespace.

    ros2 launch leveling_bringup leveling.launch.xml
    ros2 launch leveling_bringup leveling.launch.xml namespace:=/cellA tilt_x_deg:=-3.0 record:=true

  `make demo` and `leveling-demo` start the same file with the project's own interpreter
  (leveling_bringup.launch_file), which reads exactly the subset used here.
  Parameters come from each package's config/<node>.yaml first, then from the arguments.
-->
<launch>
  <arg name="namespace" default="" description="ROS namespace of the whole set, e.g. /cellA (empty: none)"/>
  <arg name="network" default="t2fnn" description="network the controller runs: t2fnn or t1fnn"/>
  <arg name="model_path" default="" description="model file (JSON); empty: the shipped trained model"/>
  <arg name="enabled" default="true" description="controller levels from start-up (false: wait for ~/enable)"/>
  <arg name="payload_mass_kg" default="50.0" description="payload mass, kg"/>
  <arg name="cog_depth_m" default="0.2" description="depth of the payload centre of gravity below the worktable, m"/>
  <arg name="tilt_x_deg" default="5.8" description="start tilt theta_x with the units at 0, deg"/>
  <arg name="tilt_y_deg" default="2.7" description="start tilt theta_y with the units at 0, deg"/>
  <arg name="engine" default="native" description="rig physics: native or mujoco (docs/rig.md, Two engines)"/>
  <arg name="real_time_factor" default="1.0" description="simulated s per wall s"/>
  <arg name="use_sim_time" default="true" description="controller on the rig's simulated clock"/>
  <arg name="clock" default="/clock" description="clock topic of this set (e.g. clock: one clock per namespace)"/>
  <arg name="record" default="false" description="record the set's topics to a bag"/>
  <arg name="bag_path" default="bags/leveling" description="bag directory written when record is true"/>
  <arg name="view" default="false" description="serve the set live to Foxglove (leveling-view, a WebSocket server)"/>
  <arg name="view_port" default="8765" description="TCP port of the live view on 127.0.0.1"/>

  <!-- What a recorder of this set keeps: its own topics, its clock and /diagnostics. -->
  <let name="record_regex" value="^$(var namespace)/(rig|leveling|clock)(/|$)|^/diagnostics$|^/clock$"/>

  <group>
    <push_ros_namespace namespace="$(var namespace)"/>

    <node pkg="cable_rig_sim" exec="cable_rig_sim" name="cable_rig_sim" output="screen">
      <param from="$(find-pkg-share cable_rig_sim)/config/cable_rig_sim.yaml"/>
      <param name="payload_mass_kg" value="$(var payload_mass_kg)" type="float"/>
      <param name="cog_offset_m" value="[0.0, 0.0, -$(var cog_depth_m)]"/>
      <param name="initial_tilt_deg" value="[$(var tilt_x_deg), $(var tilt_y_deg)]"/>
      <param name="real_time_factor" value="$(var real_time_factor)" type="float"/>
      <param name="engine" value="$(var engine)" type="str"/>
      <remap from="/clock" to="$(var clock)"/>
    </node>

    <node pkg="angle_sensor_sim" exec="angle_sensor_sim" name="angle_sensor_sim" output="screen">
      <param from="$(find-pkg-share angle_sensor_sim)/config/angle_sensor_sim.yaml"/>
    </node>

    <node pkg="leveling_controller" exec="leveling_controller" name="leveling_controller" output="screen">
      <param from="$(find-pkg-share leveling_controller)/config/leveling_controller.yaml"/>
      <param name="network" value="$(var network)" type="str"/>
      <param name="model_path" value="$(var model_path)" type="str"/>
      <param name="enabled" value="$(var enabled)" type="bool"/>
      <param name="use_sim_time" value="$(var use_sim_time)" type="bool"/>
      <remap from="/clock" to="$(var clock)"/>
    </node>

    <node pkg="leveling_bringup" exec="leveling_view" name="leveling_view" output="screen" if="$(var view)">
      <param name="port" value="$(var view_port)" type="int"/>
    </node>

    <node pkg="leveling_bag" exec="bag_record" name="bag_recorder" output="screen" if="$(var record)"
          args="-o $(var bag_path) --regex $(var record_regex) --compression-format zstd --no-progress"/>
  </group>
</launch>
