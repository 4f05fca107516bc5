<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_bringup</name>
  <version>0.1.0</version>
  <description>Brings the simulated leveling stack up: the simulation launch file, the demo supervisor (leveling-demo) with the launch-file interpreter it uses, and the ament install of the venv.</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_controller</exec_depend>
  <exec_depend>cable_rig_sim</exec_depend>
  <exec_depend>angle_sensor_sim</exec_depend>
  <exec_depend>leveling_bag</exec_depend>
  <exec_depend>leveling_evaluation</exec_depend>
  <exec_depend>leveling_training</exec_depend>
  <exec_depend>leveling_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rig_picture renders with mujoco (PyPI, pinned in requirements.txt): no rosdep key. -->
  <!-- leveling-view serves Foxglove with foxglove (the foxglove-sdk wheel, PyPI, pinned in
       requirements.txt): no rosdep key. -->
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
