<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_bringup</name>
  <version>0.1.0</version>
  <description>Recorder (rosbag2 MCAP), replay, bag recovery and reading, graph runner and configurations of the slidercrank graph.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>slidercrank_msgs</exec_depend>
  <exec_depend>slidercrank_plant</exec_depend>
  <exec_depend>slidercrank_controller</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Not in rosdep; pip, at the versions of requirements/jazzy.lock: mcap (zstandard, lz4),
       dask + distributed, pyarrow, tqdm, bokeh (Dask dashboard) for slidercrank-study,
       mcap-ros2-support, rosbags. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
