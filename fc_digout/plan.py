"""Digout requests and plans: the contract between the simulator and the planner.

Pure Python, no ROS. A storage block is a ``rows x cols`` grid of cells,
indexed row-major (``cell = row * cols + col``). Each cell holds at most one
pod. Boundary cells are those next to a travel lane: a pod leaves the block
only from a boundary cell.

Actions (the paper's atomic actions):

- ``LIFT(p, u)``: a robot under pod ``p`` at cell ``u`` lifts it.
- ``SLIDE(p, u, v)``: the lifted pod ``p`` moves from ``u`` to the adjacent
  free cell ``v``.
- ``LOWER(p, u)``: the lifted pod ``p`` is set down at ``u``.
- ``DIG(p, u)``: the lifted pod ``p`` leaves the block from boundary cell
  ``u`` for storage in another block (through the lanes).

A plan ends with the target pod lifted on a boundary cell, ready to leave for
the station. Its cost is ``alpha * n_slide + beta * n_lift + gamma * n_dig``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

FREE = -1
"""Occupancy value of a cell holding no pod."""


class PlannerUnavailable(Exception):
    """The planner cannot be reached (it stopped answering for longer than the
    caller accepts). Unlike a failed plan, the floor cannot go on without it:
    the simulator lets this through and the run stops, naming the planner."""


class ActionType(enum.IntEnum):
    """Atomic action kinds; values match ``msgs_schema/msg/DigoutAction``."""

    SLIDE = 0
    LIFT = 1
    LOWER = 2
    DIG = 3


class PlanStatus(enum.IntEnum):
    """Outcome of a request; values match ``msgs_schema/srv/PlanDigout``."""

    OK = 0
    BUDGET_EXHAUSTED = 1
    NO_PLAN = 2
    BAD_REQUEST = 3


@dataclass(frozen=True)
class CostWeights:
    """Weights of the plan cost; all must be finite and non-negative."""

    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 8.0

    def validate(self) -> str | None:
        """Return a reason when a weight is negative or not finite, else None."""
        for name in ("alpha", "beta", "gamma"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                return f"{name} must be finite and >= 0, got {value!r}"
        return None


@dataclass(frozen=True)
class DigoutRequest:
    """One target pod to extract from one block.

    ``occupancy`` has ``rows * cols`` entries: a pod id (>= 0) or ``FREE``.
    ``boundary`` has ``rows * cols`` booleans, or is empty, meaning every edge
    cell of the block is a boundary cell. ``weights`` of None means the
    planner's own parameters.
    """

    rows: int
    cols: int
    occupancy: tuple[int, ...]
    target_pod: int
    boundary: tuple[bool, ...] = ()
    weights: CostWeights | None = None

    def boundary_mask(self) -> tuple[bool, ...]:
        """Per-cell boundary flags, with the every-edge-cell default applied."""
        if self.boundary:
            return tuple(self.boundary)
        return tuple(
            r in (0, self.rows - 1) or c in (0, self.cols - 1)
            for r in range(self.rows)
            for c in range(self.cols)
        )


@dataclass(frozen=True)
class Action:
    """One atomic action. ``dst`` is the SLIDE target, ``src`` for LIFT and
    LOWER, and -1 for DIG. Actions sharing ``step`` may run at once."""

    type: ActionType
    pod: int
    src: int
    dst: int
    robot: int = 0
    step: int = 0


@dataclass
class Plan:
    """A planner's answer. ``actions`` is empty unless status is OK, or
    BUDGET_EXHAUSTED with the best complete plan found so far."""

    status: PlanStatus
    reason: str = ""
    actions: list[Action] = field(default_factory=list)
    cost: float = math.inf
    weights: CostWeights = field(default_factory=CostWeights)
    nodes_expanded: int = 0
    planning_time_ms: float = 0.0

    def count(self, kind: ActionType) -> int:
        """Number of actions of one kind."""
        return sum(1 for a in self.actions if a.type == kind)

    @property
    def n_slide(self) -> int:
        return self.count(ActionType.SLIDE)

    @property
    def n_lift(self) -> int:
        return self.count(ActionType.LIFT)

    @property
    def n_lower(self) -> int:
        return self.count(ActionType.LOWER)

    @property
    def n_dig(self) -> int:
        return self.count(ActionType.DIG)

    def most_lifted(self) -> int:
        """Most pods lifted at once (robots under pods): per step, those still
        lifted from earlier steps plus the step's LIFTs (a step's actions run
        at once, so its LOWERs free their robots only after it)."""
        lifted: set[int] = set()
        most = 0
        for step in sorted({a.step for a in self.actions}):
            actions = [a for a in self.actions if a.step == step]
            lifted |= {a.pod for a in actions if a.type == ActionType.LIFT}
            most = max(most, len(lifted))
            lifted -= {a.pod for a in actions if a.type in (ActionType.LOWER, ActionType.DIG)}
        return most


def direct_lift(request: DigoutRequest) -> Plan | None:
    """The plan of a target that needs no digout: it already stands on a
    boundary cell, so one LIFT brings it out. Every plan must lift the
    target, so under any non-negative weights nothing is cheaper, and the
    A* planner answers the same actions; callers may lift such a target
    without asking it. ``cost`` is NaN: it is ``beta`` under the planner's
    weights, which the caller need not know.

    None (ask the planner) unless the target is on a boundary cell of a
    well-formed request without weights of its own: occupancy and boundary
    of the block's length, the target there once. Further checks (pod ids,
    block size) are the planner's; the simulator's requests pass them.
    """
    n = request.rows * request.cols
    occupancy = request.occupancy
    if request.weights is not None or len(occupancy) != n or len(request.boundary) not in (0, n) \
            or request.target_pod == FREE or occupancy.count(request.target_pod) != 1:
        return None
    cell = occupancy.index(request.target_pod)
    if not request.boundary_mask()[cell]:
        return None
    return Plan(PlanStatus.OK, actions=[Action(ActionType.LIFT, request.target_pod, cell, cell)], cost=math.nan)
