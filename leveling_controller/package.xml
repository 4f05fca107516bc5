<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_controller</name>
  <version>0.1.0</version>
  <description>T2FNN inverse controller that levels an eccentric payload on a cable-driven parallel mechanism, with the demo supervisor, bag tools, training and experiments.</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>t2fnn_core</exec_depend>
  <exec_depend>cable_rig_sim</exec_depend>
  <exec_depend>angle_sensor_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <!-- No rosdep key exists (ros/rosdistro rosdep/python.yaml) for the Python modules
       zstandard and lz4 (MCAP chunk compression) nor for mcap itself, which
       mcap-ros2-support pulls in: requirements.txt pins all three for pip. Nor is a key
       checked for dask and distributed (only the study on a Dask cluster uses
       them): requirements.txt pins them too. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
