"""Conversions between sim seconds and ROS time messages.

``to_s`` needs no message type, so modules that only read stamps (run
summaries) import this without loading any ROS package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time


def to_msg(t_s: float) -> Time:
    """Sim seconds (>= 0) as builtin_interfaces/Time."""
    from builtin_interfaces.msg import Time

    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_s(stamp: Time) -> float:
    """builtin_interfaces/Time (or anything with ``sec`` and ``nanosec``) as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9
