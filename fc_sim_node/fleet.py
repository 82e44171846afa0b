"""The fleet: every robot's state, position, load and goal, and the idle pool.

Robots are indices ``0 .. n-1`` into parallel arrays (the hot paths of a
1600-robot floor read them millions of times).
"""

from __future__ import annotations

import collections
import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mypy_extensions import mypyc_attr

# Imported at run time: the goals' dataclass fields name them (a compiled
# dataclass resolves its field types when the module loads).
from fc_sim_node.floor import BlockExit
from fc_sim_node.request import Request

if TYPE_CHECKING:
    from fc_sim_node.floor import Floor
    from fc_sim_node.resource import Resource

NO_POD = -1
"""A robot that carries no pod."""
NOT_STORED = -1
"""Block of a pod that is on a robot, not in storage."""


class RobotState(enum.IntEnum):
    """What a robot is doing, for the time shares and window counts."""

    IDLE = 0
    FETCH = 1        # driving unladen to a plan's block (or a shuffle helper to its block)
    IN_BLOCK = 2     # executing plan steps
    DIG_TRIP = 3     # carrying a dug pod to another block
    TO_STATION = 4   # carrying a target pod to its station
    AT_STATION = 5   # in a station's queue space
    PUT_AWAY = 6     # carrying a picked pod back to storage


STATE_NAMES = tuple(s.name.lower() for s in RobotState)


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass(slots=True)
class StationGoal:
    """Carry the request's pod to its station (the station may change on a logout)."""

    request: Request


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass(slots=True)
class StoreGoal:
    """Carry a pod to reserved ``cell`` of ``block``, entering by ``exit``.

    ``shift`` is empty but for a shuffled put-away, where it is the line of
    cells from the reserved inner cell to the edge whose pods shift one cell
    inward first. ``path`` is empty when ``cell`` is the edge cell the robot
    enters by; otherwise it is the walk through free cells from that edge
    cell to ``cell``, both included. ``last_leg`` is set once the robot is on
    the side lane into the block; ``helper`` is the robot doing the shifts,
    or -1.
    """

    block: int
    cell: int
    exit: BlockExit
    shift: tuple[int, ...]
    path: tuple[int, ...] = ()
    last_leg: bool = False
    helper: int = -1

    def cells(self) -> tuple[int, ...]:
        """The block cells the put-away needs until the pod is lowered."""
        return self.shift or self.path or (self.cell,)


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass(slots=True)
class UnladenGoal:
    """Drive unladen through the lanes to crossing ``node``, walk in under the
    pods to cell ``xy``, then call ``on_arrival(robot, t)`` with the time it
    gets there (a digout crew robot or a shuffle helper reaching its block)."""

    node: int
    xy: tuple[float, float]
    on_arrival: Callable[[int, float], None]


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class AwaitingCell:
    """Laden with nowhere to go yet: waiting for a put-away cell to be assigned."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "AWAITING_CELL"


AWAITING_CELL = AwaitingCell()
Goal = StationGoal | StoreGoal | UnladenGoal | AwaitingCell | None


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Fleet:
    """Per-robot arrays, time in each state, and idle robots by parking crossing.

    Idle robots start spread evenly over the crossings. ``take_idle`` gives
    the idle robot nearest a crossing (lane hops, ties by crossing index,
    then the robot parked there last).
    """

    def __init__(self, floor: Floor, n: int):
        self.floor = floor
        self.n = n
        self.state = [RobotState.IDLE] * n
        self.since = [0.0] * n                  # when the current state began
        self.node = [0] * n                     # last crossing (parking crossing when idle)
        self.xy: list[tuple[float, float]] = [(0.0, 0.0)] * n
        self.pod = [NO_POD] * n                 # pod carried
        self.heading = [0] * n                  # direction of the last lane segment
        self.hold: list[Resource | None] = [None] * n   # lane segment or queue space occupied
        self.goal: list[Goal] = [None] * n
        self.waiting = [False] * n              # waiting at a segment mouth or station
        self.wait_token = [0] * n               # tells a stale wait timeout from a live one
        self.moving = [False] * n               # arrives at a segment end without stopping
        self.arrived = [False] * n              # standing in a station's queue space
        self.blocked = [False] * n              # at a segment end behind a robot that has not left
        self.forced = [False] * n               # entered its segment over capacity (deadlock back-off)
        self.state_counts = [0] * len(RobotState)
        self.state_counts[RobotState.IDLE] = n
        self.state_time = [0.0] * len(RobotState)
        self.idle_at: dict[int, list[int]] = collections.defaultdict(list)
        self.idle_count = n
        self._nodes_by_node: dict[int, list[int]] = {}
        for r in range(n):
            node = r * floor.n_nodes // n
            self.node[r] = node
            self.xy[r] = floor.node_xy[node]
            self.idle_at[node].append(r)

    def set_state(self, r: int, state: RobotState, now: float) -> None:
        old = self.state[r]
        self.state_time[old] += now - self.since[r]
        self.since[r] = now
        self.state_counts[old] -= 1
        self.state_counts[state] += 1
        self.state[r] = state

    def park(self, r: int, now: float) -> None:
        """Robot ``r`` becomes idle at its crossing."""
        self.set_state(r, RobotState.IDLE, now)
        self.idle_at[self.node[r]].append(r)
        self.idle_count += 1

    def take_idle(self, near_node: int) -> int:
        """Remove and return the idle robot nearest crossing ``near_node``, or -1."""
        if not self.idle_count:
            return -1
        f = self.floor
        order = self._nodes_by_node.get(near_node)
        if order is None:
            order = sorted(range(f.n_nodes), key=lambda n: (f.hops(n, near_node), n))
            self._nodes_by_node[near_node] = order
        for n in order:
            robots = self.idle_at.get(n)
            if robots:
                self.idle_count -= 1
                return robots.pop()
        return -1

    def rebase(self) -> None:
        """The run's clock restarts now (at 0): each robot's state counts from
        it, the time spent in states so far is forgotten."""
        self.since = [0.0] * self.n
        self.state_time = [0.0] * len(RobotState)

    def state_shares(self, now: float) -> list[float]:
        """Share of robot time spent in each state so far."""
        times = list(self.state_time)
        for r in range(self.n):
            times[self.state[r]] += now - self.since[r]
        total = sum(times)
        return [x / total if total > 0 else 0.0 for x in times]
