<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_model</name>
  <version>0.1.0</version>
  <description>Physics model of the slider-crank without rclpy (Beckers et al., Eq. 2 / Appendix A, Table 1): parameters, kinematics, dynamics, rod load, integrator, oscillation, imperfection model and the plant core.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
