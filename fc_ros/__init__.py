"""ROS 2 glue shared by the node adapters: parameter declaration and checks,
the graph's QoS profiles, time conversions, the shared ``main``. The pure
cores never import this package."""
