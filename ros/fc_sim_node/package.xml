<?xml version="1.0"?>
<package format="3">
  <name>fc_sim_node</name>
  <version>0.1.0</version>
  <description>Discrete-event fulfillment-center simulator: owns /clock, publishes throughput and station status</description>
  <maintainer email="maintainers@fc-esc.invalid">fc-esc maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>fc_esc_common</exec_depend>
  <exec_depend>msgs_schema</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-mypy-extensions</exec_depend>
  <export><build_type>ament_python</build_type></export>
</package>
