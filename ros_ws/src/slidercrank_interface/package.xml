<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_interface</name>
  <version>0.1.0</version>
  <description>The slider-crank contract in code, with no emulator and no physics: topic, service and frame names, named QoS profiles, the Sample and its message codec, the actuator-guard semantics a driver reuses, the node main and spin loop, the parameter-table machinery.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
