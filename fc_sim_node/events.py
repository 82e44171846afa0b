"""The event loop's queue: what happens next, in time order.

Entries are ``(time, sequence, kind, a, b)``: ties in time run in the order
they were scheduled (the sequence), so a run is deterministic. ``a`` and
``b`` are the handler's two arguments (robot, segment, station, ...), as
each kind documents.
"""

from __future__ import annotations

import enum
import heapq
import math
from typing import Any


class EventKind(enum.IntEnum):
    """What an event means, and its handler's arguments ``(a, b)``."""

    SEG_END = 0       # robot a reaches the end of lane segment b
    STEP = 1          # plan step of request a ends
    AT_STATION = 2    # robot a stands in station b's queue space
    PICK_DONE = 3     # station b finished picking from robot a
    STORED = 4        # robot a has lowered its pod at its put-away cell
    WAIT_TIMEOUT = 5  # robot a has waited too long at a segment mouth; b = (segment, wait token)
    WINDOW = 6        # a throughput window closes
    SCENARIO = 7      # scenario event a (index into SimConfig.events) happens
    RETRY = 8         # a planner back-off ends
    WAKE = 9          # lane segment a has room: admit its waiters
    HEAD = 10         # robot a is now first in segment b


Event = tuple[float, int, EventKind, Any, Any]


class EventQueue:
    """A heap of events keyed ``(time, sequence)``, and the current time ``now`` (s)."""

    __slots__ = ("now", "heap", "_seq")

    def __init__(self) -> None:
        self.now = 0.0
        self.heap: list[Event] = []
        self._seq = 0

    def push(self, t: float, kind: EventKind, a: Any = 0, b: Any = 0) -> None:
        """Schedule ``kind(a, b)`` at time ``t`` (s); ``t`` may equal ``now``."""
        self._seq += 1
        heapq.heappush(self.heap, (t, self._seq, kind, a, b))

    def rebase(self, t_s: float) -> None:
        """Make time ``t_s`` the new zero: ``now`` and every pending event move back by ``t_s``."""
        self.now -= t_s
        self.heap = [(t - t_s, *rest) for t, *rest in self.heap]
        heapq.heapify(self.heap)

    def next_time(self) -> float:
        """Time of the next pending event (inf when none)."""
        return self.heap[0][0] if self.heap else math.inf

    def drop(self, kind: EventKind) -> None:
        """Unschedule every pending event of one kind."""
        self.heap = [e for e in self.heap if e[2] != kind]
        heapq.heapify(self.heap)

    def scheduled(self, kind: EventKind) -> list[float]:
        """Times of the pending events of one kind, earliest first."""
        return sorted(e[0] for e in self.heap if e[2] == kind)
