"""The digout contract shared by the simulator and the planner (pure Python, no ROS)."""
