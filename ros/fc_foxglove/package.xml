<?xml version="1.0"?>
<package format="3">
  <name>fc_foxglove</name>
  <version>0.1.0</version>
  <description>The live fulfillment-center graph in Foxglove: every topic forwarded as CDR over foxglove-sdk's WebSocket server, and the nodes' parameters</description>
  <maintainer email="maintainers@fc-esc.invalid">fc-esc maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>fc_esc_common</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <export><build_type>ament_python</build_type></export>
</package>
