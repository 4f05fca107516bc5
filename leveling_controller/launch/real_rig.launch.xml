<?xml version="1.0"?>
<!--
  The controller alone, wired for a real rig: its units behind a ros2_control forward
  command controller, its tilt from an inclinometer driver (input angles) or any IMU
  (input imu). A managed node that waits to be configured and activated, by an operator or
  a lifecycle manager, so that nothing moves before everything is ready (docs/controller.md):

    ros2 launch leveling_controller real_rig.launch.xml input:=imu imu_topic:=/imu/data
    ros2 lifecycle set /leveling_controller configure
    ros2 lifecycle set /leveling_controller activate

  Parameters come from config/leveling_controller.yaml, then config/real_rig.yaml (the
  ros2_control conventions: no empty release, no keepalive, the command's joint order),
  then the arguments.
-->
<launch>
  <arg name="namespace" default="" description="ROS namespace of the controller (empty: none)"/>
  <arg name="network" default="t2fnn" description="network the controller runs: t2fnn or t1fnn"/>
  <arg name="model_path" default="" description="model file (JSON); empty: the shipped trained model"/>
  <arg name="input" default="angles" description="angles (Vector3Stamped on inclination_topic) or imu (sensor_msgs/Imu on imu_topic)"/>
  <arg name="inclination_topic" default="rig/inclination" description="the inclinometer driver's tilt, rad"/>
  <arg name="imu_topic" default="/imu/data" description="the IMU driver's sensor_msgs/Imu"/>
  <arg name="commands_topic" default="/forward_position_controller/commands" description="the forward command controller's input"/>
  <arg name="joint_states_topic" default="/joint_states" description="joint_state_broadcaster's output"/>
  <arg name="autostart" default="false" description="configure and activate at once (false: wait for ros2 lifecycle set)"/>
  <arg name="enabled" default="true" description="level once active (false: also wait for ~/enable)"/>

  <group>
    <push_ros_namespace namespace="$(var namespace)"/>
    <node pkg="leveling_controller" exec="leveling_controller" name="leveling_controller" output="screen">
      <param from="$(find-pkg-share leveling_controller)/config/leveling_controller.yaml"/>
      <param from="$(find-pkg-share leveling_controller)/config/real_rig.yaml"/>
      <param name="network" value="$(var network)" type="str"/>
      <param name="model_path" value="$(var model_path)" type="str"/>
      <param name="input" value="$(var input)" type="str"/>
      <param name="autostart" value="$(var autostart)" type="bool"/>
      <param name="enabled" value="$(var enabled)" type="bool"/>
      <remap from="rig/inclination" to="$(var inclination_topic)"/>
      <remap from="rig/imu" to="$(var imu_topic)"/>
      <remap from="rig/position_commands" to="$(var commands_topic)"/>
      <remap from="rig/joint_states" to="$(var joint_states_topic)"/>
    </node>
  </group>
</launch>
