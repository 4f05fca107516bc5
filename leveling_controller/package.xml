<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_controller</name>
  <version>0.1.0</version>
  <description>T2FNN inverse controller that levels an eccentric payload on a cable-driven parallel mechanism: the managed node, its policy, the shipped models, its config and the real-rig launch file. What a robot installs.</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>t2fnn_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- rclpy.lifecycle (the managed node) serves and publishes lifecycle_msgs. -->
  <exec_depend>lifecycle_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
