<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_bringup</name>
  <version>0.1.0</version>
  <description>Above the plant and the controllers: the launch file and the paper's parameter files, starting and supervising a run (separate or composed), switching, replay, sweeps, the vdp command (one module per verb) and the offline analysis (bag reading, metrics, tables, figures, report).</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_plant</exec_depend>
  <exec_depend>vdp_controllers</exec_depend>
  <exec_depend>vdp_pidoc</exec_depend>
  <exec_depend>vdp_dpc</exec_depend>
  <exec_depend>vdp_rl</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
