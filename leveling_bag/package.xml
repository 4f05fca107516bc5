<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP bags in Python: reader, writer, recorder, player, recovery, and the bag-record, bag-play, bag-info and bag-recover tools.</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- No rosdep key exists (ros/rosdistro rosdep/python.yaml) for the Python modules
       mcap, zstandard and lz4 (MCAP files and their chunk compression):
       requirements.txt pins all three for pip. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
