<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP bags of the slider-crank graph: bag format and writer, recorder node, replay node, recovery of interrupted bags, bag reader.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The message types the recorder and replay load by name (the graph's topics). -->
  <exec_depend>slidercrank_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- Not in rosdep; pip, at the versions of requirements/jazzy.lock: mcap (zstandard, lz4),
       mcap-ros2-support, rosbags; foxglove-sdk (the live view). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
