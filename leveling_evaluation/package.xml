<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>leveling_evaluation</name>
  <version>0.1.0</version>
  <description>Evaluation on the simulators: the lockstep runner, the simulated manual session, bag replay, the paper protocol, the payload sweep and the powered study (leveling-experiment, leveling-replay).</description>
  <maintainer email="maintainers@t2fnn-leveling.invalid">t2fnn-leveling maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>leveling_controller</exec_depend>
  <exec_depend>leveling_training</exec_depend>
  <exec_depend>leveling_bag</exec_depend>
  <exec_depend>leveling_common</exec_depend>
  <exec_depend>t2fnn_core</exec_depend>
  <exec_depend>cable_rig_sim</exec_depend>
  <exec_depend>angle_sensor_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep key is checked for dask and distributed (only the study on a Dask
       cluster uses them): requirements.txt pins them for pip. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
