<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_rl</name>
  <version>0.1.0</version>
  <description>The model-free baseline: a SAC policy trained in the gymnasium environment of the loop (vdp_gym, stable-baselines3), shipped as a plain torch module, and its controller node.</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_plant</exec_depend>
  <exec_depend>vdp_controllers</exec_depend>
  <exec_depend>vdp_gym</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-gymnasium</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
