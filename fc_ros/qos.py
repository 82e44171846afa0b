"""QoS profiles of the graph's own topics, shared by their publishers and subscribers."""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

THROUGHPUT_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``/throughput``: reliable, the last 50 windows kept for late joiners (a restarted tuner)."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``/sim_summary``, and ``/esc/state``'s subscribers: reliable, the latest message kept for late joiners."""
ESC_STATE_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``/esc/state`` as published: the last 200 updates (16 h at 5 min) kept for late joiners, so a
respawned recorder gets the updates its killed predecessor had not flushed. Subscribers that
need only the latest (the simulator, fc-run) use LATCHED_QOS: depth is not part of QoS matching."""
