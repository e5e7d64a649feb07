<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_dpc</name>
  <version>0.1.0</version>
  <description>DPC: a feedback policy trained by differentiable predictive control through the sampled loop (torch), and an inference controller node on pretrained policies.</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_plant</exec_depend>
  <exec_depend>vdp_controllers</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
