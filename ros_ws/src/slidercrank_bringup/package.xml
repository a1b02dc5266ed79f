<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_bringup</name>
  <version>0.1.0</version>
  <description>Graph runner, graph file, main job and the driver conformance suite (contract.yaml) of the slidercrank graph.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>slidercrank_model</exec_depend>
  <exec_depend>slidercrank_analysis</exec_depend>
  <exec_depend>slidercrank_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The nodes the runner starts as processes. -->
  <exec_depend>slidercrank_plant</exec_depend>
  <exec_depend>slidercrank_controller</exec_depend>
  <exec_depend>slidercrank_bag</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
