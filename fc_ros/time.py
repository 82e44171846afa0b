"""Conversions between sim seconds and ROS time (messages, a node's clock).

``to_s`` needs no message type, so modules that only read stamps (run
summaries) import this without loading any ROS package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time
    from rclpy.clock import Clock


def to_msg(t_s: float) -> Time:
    """Sim seconds (>= 0) as builtin_interfaces/Time."""
    from builtin_interfaces.msg import Time

    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_s(stamp: Time) -> float:
    """builtin_interfaces/Time (or anything with ``sec`` and ``nanosec``) as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_s(clock: Clock) -> float | None:
    """``clock``'s time in seconds (a node's: sim time with ``use_sim_time``);
    None for a clock on ``/clock`` that has had no message yet."""
    from rclpy.clock import ROSClock

    now_ns = clock.now().nanoseconds
    return None if isinstance(clock, ROSClock) and clock.ros_time_is_active and now_ns == 0 else now_ns * 1e-9
