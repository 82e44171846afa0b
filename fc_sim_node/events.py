"""The event loop: what happens next, in time order, and who handles it.

Entries are ``(time, sequence, kind, a, b)``: ties in time run in the order
they were scheduled (the sequence), so a run is deterministic. ``a`` and
``b`` are the handler's two arguments (robot, segment, station, ...), as
each kind documents. Each kind has one handler, registered with
:meth:`EventQueue.on`; :meth:`EventQueue.run_until` calls them in order.
"""

from __future__ import annotations

import enum
import heapq
import math
from collections.abc import Callable
from typing import Any, Protocol

from mypy_extensions import mypyc_attr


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
Handler = Callable[[Any, Any], None]
Trace = Callable[[float, EventKind, Any, Any], None]


class Settling(Protocol):
    """Work that events leave pending and that is done before the next event
    (the dispatcher: requests waiting for a plan or a crew)."""

    dirty: bool

    def dispatch(self) -> None: ...


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class EventQueue:
    """A heap of events keyed ``(time, sequence)``, the current time ``now``
    (s) and the handler of each kind."""

    __slots__ = ("now", "heap", "_seq", "_handlers")

    def __init__(self) -> None:
        self.now = 0.0
        self.heap: list[Event] = []
        self._seq = 0
        self._handlers: list[Handler | None] = [None] * len(EventKind)

    def on(self, kind: EventKind, handler: Handler) -> None:
        """Handle events of ``kind`` with ``handler(a, b)``; ValueError when the kind has one already."""
        if self._handlers[kind] is not None:
            raise ValueError(f"{kind.name} has a handler already")
        self._handlers[kind] = handler

    def wrap(self, kind: EventKind, wrapper: Callable[[Handler], Handler]) -> None:
        """Handle ``kind`` with ``wrapper(its handler)`` from now on (a spy in a
        test, a timer in a bench); KeyError when the kind has none."""
        handler = self._handlers[kind]
        if handler is None:
            raise KeyError(f"{kind.name} has no handler")
        self._handlers[kind] = wrapper(handler)

    def unhandled(self) -> list[EventKind]:
        """The kinds no handler is registered for."""
        return [k for k in EventKind if self._handlers[k] is None]

    def run_until(self, t_s: float, settle: Settling, trace: Trace | None = None) -> int:
        """Process every event with time <= ``t_s`` in order: ``now`` becomes
        its time, ``trace`` (when given) sees it, its kind's handler runs, and
        then ``settle`` dispatches if an event left it dirty. ``now`` ends at
        ``t_s`` (or the last event's time, if later). Returns how many events
        ran. Settles first if work is pending before any event."""
        heap, handlers, heappop = self.heap, self._handlers, heapq.heappop
        n = 0
        if settle.dirty:
            settle.dispatch()
        while heap and heap[0][0] <= t_s:
            t, _, kind, a, b = heappop(heap)
            self.now = t
            n += 1
            if trace is not None:
                trace(t, kind, a, b)
            handlers[kind](a, b)  # type: ignore[misc]
            if settle.dirty:
                settle.dispatch()
        if t_s > self.now:
            self.now = t_s
        return n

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
