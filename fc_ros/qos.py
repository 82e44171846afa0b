"""QoS profiles of the graph's own topics, shared by their publishers and subscribers."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

THROUGHPUT_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``/throughput``: reliable, the last 50 windows kept for late joiners (a restarted tuner)."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``/esc/state``, ``/sim_summary``: reliable, the latest message kept for late joiners."""
