<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_gym</name>
  <version>0.1.0</version>
  <description>The forced van der Pol loop as a gymnasium environment (no ROS): the plant's dynamics, integrator, grid and perturbations, for model-free reinforcement learning.</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_plant</exec_depend>
  <exec_depend>vdp_controllers</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-gymnasium</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
