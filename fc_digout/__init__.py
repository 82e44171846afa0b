"""The digout contract shared by the simulator and the planner: ``plan``
(pure Python, no ROS), and its side on the ``PlanDigout`` service,
``messages`` (conversions, both ends) and ``client`` (the simulator's)."""
