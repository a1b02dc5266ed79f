<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>slidercrank_analysis</name>
  <version>0.1.0</version>
  <description>The one offline closed loop of the slider-crank (the lockstep mirror of the graph, actuator guard included), its figures of merit, the paper's figures and the run report.</description>
  <maintainer email="dev@slidercrank.invalid">slidercrank developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>slidercrank_interface</exec_depend>
  <exec_depend>slidercrank_model</exec_depend>
  <exec_depend>slidercrank_driver</exec_depend>
  <exec_depend>slidercrank_plant</exec_depend>
  <exec_depend>slidercrank_controller</exec_depend>
  <exec_depend>slidercrank_bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- Not in rosdep; pip, at the versions of requirements/jazzy.lock: dask + distributed,
       pyarrow, tqdm, bokeh (the Dask dashboard) for slidercrank-study. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
