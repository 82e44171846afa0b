<?xml version="1.0"?>
<package format="3">
  <name>fc_esc_common</name>
  <version>0.1.0</version>
  <description>What the fc-esc nodes share: the build loader (fc_native), the digout contract (fc_digout), the tunable parameters (fc_tunables), ROS glue (fc_ros), bags (fc_bag) and the harness (fc_harness)</description>
  <maintainer email="maintainers@fc-esc.invalid">fc-esc maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>msgs_schema</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <export><build_type>ament_python</build_type></export>
</package>
