<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_controllers</name>
  <version>0.1.0</version>
  <description>The paper's deterministic controllers of the van der Pol loop: feed-forward (ff), linearized feedback (fb) and their combination (c); and nonlinear model-predictive control (mpc, CasADi).</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-control-pip</exec_depend>
  <exec_depend>python3-casadi-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
