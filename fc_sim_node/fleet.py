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

    # -------------------------------------------------- state changes
    # The sub-models change a robot's arrays only through these methods
    # (tests/test_layering.py checks it); reads stay direct.

    def stop(self, r: int) -> None:
        """Robot ``r`` comes to a stop (the next segment starts from rest)."""
        self.moving[r] = False

    def turn(self, r: int, heading: int) -> None:
        """Robot ``r`` now heads in lane direction ``heading``."""
        self.heading[r] = heading

    def wait(self, r: int) -> None:
        """Robot ``r`` stops to wait (at a station's crossing)."""
        self.waiting[r] = True
        self.moving[r] = False

    def wait_at_mouth(self, r: int) -> int:
        """Robot ``r`` stops to wait at a segment mouth; returns the wait's token."""
        self.waiting[r] = True
        self.moving[r] = False
        token = self.wait_token[r] + 1
        self.wait_token[r] = token
        return token

    def stop_waiting(self, r: int) -> None:
        """Robot ``r``'s wait is over."""
        self.waiting[r] = False

    def enter_segment(self, r: int, segment: Resource) -> None:
        """Robot ``r`` holds lane ``segment`` and drives along it."""
        self.hold[r] = segment
        self.moving[r] = True

    def leave_segment(self, r: int) -> None:
        """Robot ``r`` no longer holds a lane segment."""
        self.forced[r] = False
        self.hold[r] = None

    def force(self, r: int, forced: bool) -> None:
        """Whether robot ``r`` holds its segment over capacity (deadlock back-off)."""
        self.forced[r] = forced

    def block(self, r: int) -> None:
        """Robot ``r`` stands at a segment end behind a robot that has not left."""
        self.blocked[r] = True
        self.moving[r] = False

    def unblock(self, r: int) -> None:
        """Robot ``r`` is no longer blocked behind another."""
        self.blocked[r] = False

    def enter_space(self, r: int, space: Resource) -> None:
        """Robot ``r`` holds a station's queue ``space``, not yet standing in it."""
        self.hold[r] = space
        self.arrived[r] = False

    def free_space(self, r: int) -> None:
        """Robot ``r`` no longer holds a station's queue space."""
        self.hold[r] = None

    def leave_queue(self, r: int) -> None:
        """Robot ``r`` leaves a station's queue (sent to another station)."""
        self.arrived[r] = False
        self.hold[r] = None

    def reach_station(self, r: int, xy: tuple[float, float]) -> None:
        """Robot ``r`` stands at ``xy`` in its station's queue space."""
        self.xy[r] = xy
        self.moving[r] = False
        self.arrived[r] = True

    def arrive(self, r: int, node: int, xy: tuple[float, float]) -> None:
        """Robot ``r`` is at ``xy``, its last crossing now ``node``."""
        self.node[r] = node
        self.xy[r] = xy

    def set_node(self, r: int, node: int) -> None:
        """Robot ``r``'s crossing (the one it leaves a block by, or parks at) is ``node``."""
        self.node[r] = node

    def place(self, r: int, xy: tuple[float, float]) -> None:
        """Robot ``r`` is at ``xy`` (a cell of a block)."""
        self.xy[r] = xy

    def send(self, r: int, goal: Goal) -> None:
        """Robot ``r``'s goal is now ``goal``."""
        self.goal[r] = goal

    def lift(self, r: int, pod: int) -> None:
        """Robot ``r`` lifts ``pod``."""
        self.pod[r] = pod

    def lower(self, r: int) -> None:
        """Robot ``r`` lowers its pod."""
        self.pod[r] = NO_POD

    def await_cell(self, r: int, node: int) -> None:
        """Laden robot ``r``, leaving by crossing ``node``, waits for a put-away cell."""
        self.node[r] = node
        self.goal[r] = AWAITING_CELL

    def picked(self, r: int, node: int) -> None:
        """Robot ``r``'s pod is picked at the station at crossing ``node``: it waits for a put-away cell."""
        self.arrived[r] = False
        self.node[r] = node
        self.goal[r] = AWAITING_CELL

    def store(self, r: int, node: int) -> None:
        """Robot ``r`` has lowered its pod into storage and is unladen at crossing ``node``."""
        self.pod[r] = NO_POD
        self.goal[r] = None
        self.node[r] = node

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
