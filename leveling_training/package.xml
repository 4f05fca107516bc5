<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_training</name>
  <version>0.1.0</version>
  <description>Trains the T2FNN (or T1FNN) inverse model from a recorded manual session: pair extraction from bags, CDR decoding, t2fnn-train.</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_bag</exec_depend>
  <exec_depend>t2fnn_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>leveling_common</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
