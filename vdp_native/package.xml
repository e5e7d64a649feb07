<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vdp_native</name>
  <version>0.1.0</version>
  <description>The loop's native nodes, in C on rcl (the ROS 2 C client library that ships in the ROS wheels; there is no rclcpp wheel): native_controller, the paper's C law speaking docs/protocol.md (its second example), and pingpong, the bench's native round-trip baseline. It depends on no other vdp package; scripts/setup skips it, with one line, where there is no C compiler or cmake.</description>
  <maintainer email="vdp-control@users.noreply.github.com">vdp-control developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>rcl</depend>
  <depend>rcl_yaml_param_parser</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>
  <depend>trajectory_msgs</depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
