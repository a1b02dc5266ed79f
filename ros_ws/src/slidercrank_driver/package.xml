<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_driver</name>
  <version>0.1.0</version>
  <description>The driver kit: everything of the plant contract that is not the device (lifecycle, topics and QoS, stamps, command guard and watchdog, status and diagnostics, realtime and lockstep clocks); a rig's driver writes only its Device.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>slidercrank_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
