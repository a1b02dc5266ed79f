<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_rig_example</name>
  <version>0.1.0</version>
  <description>A reference rig driver a lab copies: the driver kit plus a device behind a binary protocol on UDP with a CiA 402 state machine, and the example device process (drive, encoders, load cell) that stands for the hardware.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>slidercrank_driver</exec_depend>
  <exec_depend>slidercrank_model</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
