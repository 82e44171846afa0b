"""A place of limited capacity that robots use in order: a lane segment or a
station's queue space (one abstraction for both, like SimPy's ``Resource``)."""

from __future__ import annotations

import collections
from typing import Any

from mypy_extensions import mypyc_attr


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Resource:
    """``capacity`` robots at once; ``users`` in order of entry, ``waiters``
    in order of arrival. Who may enter when is the owner's rule: a newcomer
    enters at once only when there is room and nobody waits (``admits``)."""

    __slots__ = ("index", "capacity", "users", "waiters")

    def __init__(self, index: int, capacity: int):
        self.index = index
        self.capacity = capacity
        self.users: collections.deque[int] = collections.deque()
        self.waiters: collections.deque[Any] = collections.deque()

    def has_room(self) -> bool:
        return len(self.users) < self.capacity

    def admits(self) -> bool:
        """A newcomer may enter now: room, and nobody waiting before it."""
        return len(self.users) < self.capacity and not self.waiters


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class LaneSegment(Resource):
    """A directed lane between two crossings; waiters are ``(robot, cells, from_crossing)``."""

    __slots__ = ("last_exit",)

    def __init__(self, index: int, capacity: int):
        super().__init__(index, capacity)
        self.last_exit = 0.0   # when the last robot to enter reaches the segment's end


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class QueueSpace(Resource):
    """The cells in front of station ``index`` where robots queue to be picked; waiters are robots."""

    __slots__ = ()
