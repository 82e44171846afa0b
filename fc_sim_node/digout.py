"""Digouts: checking a planner's plan against the block, and running it.

``check_plan`` is pure: it replays a plan on a copy of the block and either
returns the steps with a crew index per action, or raises ``IllegalPlan``
naming the first illegal action. The simulator assigns robots itself: a
LIFT goes to the nearest unladen crew robot, or to a new one; a DIG takes
its robot away with the pod.

``Digouts`` is the dispatcher: it takes pending requests oldest first,
asks the planner, and executes valid plans step by step with robots from
the idle pool (robots in a step work in parallel, each robot's actions in
order). The robot that lifts the target carries it to its station.
"""

from __future__ import annotations

import collections
import functools
import math
import time
from collections.abc import Callable, Sequence, Sized
from typing import TYPE_CHECKING, NamedTuple, Protocol

from mypy_extensions import mypyc_attr

from fc_digout.plan import FREE, Action, ActionType, DigoutRequest, Plan, PlannerUnavailable, PlanStatus, direct_lift
from fc_sim_node.events import EventKind
from fc_sim_node.fleet import NOT_STORED, RobotState, StationGoal

if TYPE_CHECKING:
    from fc_sim_node.events import EventQueue
    from fc_sim_node.fleet import Fleet
    from fc_sim_node.floor import Floor
    from fc_sim_node.kinematics import Kinematics
    from fc_sim_node.metrics import Metrics
    from fc_sim_node.request import Request

Planner = Callable[[DigoutRequest], Plan]


class LanesPeer(Protocol):
    """What a plan's crew asks of the lanes (fc_sim_node.lanes)."""

    def leave_block(self, r: int, block: int, cell: int) -> None: ...

    def send_unladen(self, r: int, node: int, xy: tuple[float, float],
                     on_arrival: Callable[[int, float], None]) -> None: ...


class StationsPeer(Protocol):
    """The stations' pending requests, which the dispatcher takes (fc_sim_node.stations)."""

    pending: list[Request]
    pending_by_pod: dict[int, Request]

    def unpend(self, req: Request) -> None: ...


class StoragePeer(Protocol):
    """The blocks' state a plan reads and changes, and the put-aways it starts (fc_sim_node.storage)."""

    occ: list[list[int]]
    pod_block: list[int]
    pod_cell: list[int]
    pod_requested: list[bool]
    locked: list[bool]
    inbound: list[int]
    awaiting_inbound: list[set[int]]
    retry_at: list[float]
    reserved: list[set[int]]
    busy: list[frozenset[int]]
    reach: list[list[int] | None]
    demand: list[int]
    home_node: list[int]
    cell_conflicts: bool

    @property
    def waiting(self) -> Sized: ...

    def draw_pod(self) -> int: ...

    def put_away(self, r: int, from_node: int, from_block: int | None = None, from_cell: int | None = None) -> None: ...

    def retry_waiting(self) -> None: ...

LIFT, SLIDE, LOWER, DIG = ActionType.LIFT, ActionType.SLIDE, ActionType.LOWER, ActionType.DIG
_STEP, _RETRY = EventKind.STEP, EventKind.RETRY
_FETCH, _IN_BLOCK, _DIG_TRIP, _TO_STATION = (RobotState.FETCH, RobotState.IN_BLOCK, RobotState.DIG_TRIP,
                                             RobotState.TO_STATION)


class IllegalPlan(ValueError):
    """A plan that cannot be executed on the block; the message names why."""


class Move(NamedTuple):
    """One action of a checked plan, with the crew robot that does it."""

    action: ActionType
    pod: int
    src: int
    dst: int
    crew: int


class CheckedPlan(NamedTuple):
    """A legal plan: ``steps`` of moves that run at once, each crew robot's
    start cell, which crew robot carries the target, and the plan's counts."""

    steps: list[list[Move]]
    crew_cells: list[int]
    target_crew: int
    n_dig: int
    n_slide: int


def manhattan(a: int, b: int, n: int) -> int:
    """Cells between local cells ``a`` and ``b`` of an n x n block."""
    return abs(a // n - b // n) + abs(a % n - b % n)


def check_plan(occupancy: Sequence[int], size: int, boundary: Sequence[bool], target: int,
               plan: Plan) -> CheckedPlan:
    """Replay ``plan`` (actions in step order) on a ``size x size`` block.

    Raises IllegalPlan when an action is not an ``Action`` with integer
    step, pod and cells and a pod id >= 0; lifts a pod that is not at its
    cell or already lifted; moves, lowers or digs a pod that is not lifted or not
    where it says; slides off the block, onto a pod or not to an adjacent
    cell; digs off a non-boundary cell or digs the target; has an unknown
    type; or when the plan does not end with the target lifted on a boundary
    cell. Pods still lifted at the end (other than the target) are lowered
    in a final step.
    """
    n = size
    occ = list(occupancy)
    carrier: dict[int, int] = {}      # lifted pod -> crew index
    crew_cell: list[int] = []
    crew_free: list[bool] = []
    pos: list[int] = []               # crew robot's cell; -1 once gone with a dug pod
    grouped: dict[int, list[Move]] = {}
    n_dig = n_slide = 0
    for a in plan.actions:
        # the fields as given (vars: an Action checks no types; read as typed, a compiled build would raise)
        if not isinstance(a, Action) or not all(isinstance(vars(a)[k], int) for k in ("step", "pod", "src", "dst")):
            raise IllegalPlan(f"malformed action {a!r}")
        if a.pod < 0:
            raise IllegalPlan(f"{_name(a.type)} of pod {a.pod}: not a pod id")
    for a in sorted(plan.actions, key=lambda a: a.step):
        t, p = a.type, a.pod
        if t == LIFT:
            if not 0 <= a.src < n * n:
                raise IllegalPlan(f"LIFT of pod {p} from cell {a.src}: off the block")
            if occ[a.src] != p:
                raise IllegalPlan(f"LIFT of pod {p} from cell {a.src}: the pod is not there")
            if p in carrier:
                raise IllegalPlan(f"LIFT of pod {p}: already lifted")
            free = [i for i, ok in enumerate(crew_free) if ok]
            if free:
                i = min(free, key=lambda i: (manhattan(pos[i], a.src, n), i))
            else:
                i = len(crew_cell)
                crew_cell.append(a.src)
                crew_free.append(True)
                pos.append(a.src)
            crew_free[i] = False
            carrier[p] = i
            pos[i] = a.src
        elif p not in carrier:
            raise IllegalPlan(f"{_name(t)} of pod {p}: not lifted")
        elif not 0 <= a.src < n * n or occ[a.src] != p:
            raise IllegalPlan(f"{_name(t)} of pod {p} from cell {a.src}: the pod is not there")
        else:
            i = carrier[p]
            if t == SLIDE:
                if not 0 <= a.dst < n * n:
                    raise IllegalPlan(f"SLIDE of pod {p} to cell {a.dst}: off the block")
                if occ[a.dst] != FREE:
                    raise IllegalPlan(f"SLIDE of pod {p} to cell {a.dst}: not free")
                if manhattan(a.src, a.dst, n) != 1:
                    raise IllegalPlan(f"SLIDE of pod {p} from cell {a.src} to {a.dst}: not adjacent")
                occ[a.src], occ[a.dst] = FREE, p
                pos[i] = a.dst
                n_slide += 1
            elif t == LOWER:
                del carrier[p]
                crew_free[i] = True
            elif t == DIG:
                if not boundary[a.src]:
                    raise IllegalPlan(f"DIG of pod {p} from cell {a.src}: not a boundary cell")
                if p == target:
                    raise IllegalPlan(f"DIG of the target pod {p}")
                occ[a.src] = FREE
                del carrier[p]
                crew_free[i] = False
                pos[i] = -1
                n_dig += 1
            else:
                raise IllegalPlan(f"action type {t!r} of pod {p}: unknown")
        grouped.setdefault(a.step, []).append(Move(t, p, a.src, a.dst, i))
    if target not in carrier:
        raise IllegalPlan(f"the plan ends without the target pod {target} lifted")
    if not boundary[pos[carrier[target]]]:
        raise IllegalPlan(f"the plan ends with the target pod {target} on inner cell {pos[carrier[target]]}")
    steps = [grouped[k] for k in sorted(grouped)]
    leftovers = [Move(LOWER, p, pos[i], pos[i], i) for p, i in sorted(carrier.items()) if p != target]
    if leftovers:
        steps.append(leftovers)
    return CheckedPlan(steps, crew_cell, carrier[target], n_dig, n_slide)


def plan_cells(steps: Sequence[Sequence[Move]]) -> frozenset[int]:
    """The block cells a checked plan's moves use (each move's source and destination)."""
    return frozenset(c for step in steps for m in step for c in (m.src, m.dst))


def step_times(step: Sequence[Move], crew_ready: Sequence[float], crew_cell: list[int], now: float,
               kin: Kinematics, n: int) -> dict[int, float]:
    """When each crew robot of ``step`` is done with its moves in it.

    A robot starts at ``max(now, crew_ready[i])`` from ``crew_cell[i]``
    (updated in place as it moves); its moves run in order. A move onto or
    off a cell that an earlier move of the step uses starts only when that
    move is done: robots and lifted pods occupy cells, so moves of different
    robots run at once only where their cells do not conflict.
    """
    ready: dict[int, float] = {}
    cell_free: dict[int, float] = {}   # when the step's last move on a cell is done
    for t, _p, src, dst, i in step:
        if i not in ready:
            ready[i] = max(now, crew_ready[i])
        cells = (src, dst) if t == SLIDE else (src,)
        start = max(ready[i], *(cell_free.get(c, 0.0) for c in cells))
        if t == LIFT:
            d = manhattan(crew_cell[i], src, n)
            ready[i] = start + (kin.stop_to_stop_s(d) + kin.turn_s if d else 0.0) + kin.lift_s
            crew_cell[i] = src
        elif t == SLIDE:
            ready[i] = start + kin.slide_s
            crew_cell[i] = dst
        elif t == LOWER:
            ready[i] = start + kin.lower_s
        else:  # DIG: one cell out of the block into the lane
            ready[i] = start + kin.stop_to_stop_s(1)
        for c in cells:
            cell_free[c] = ready[i]
    return ready


def _name(t: object) -> str:
    return t.name if isinstance(t, ActionType) else repr(t)


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class PlanRun:
    """A checked plan being executed in ``block``.

    ``crew[i]`` is the robot of crew index ``i``, None until one is
    assigned; ``crew_gone[i]`` once it has left with a dug pod.
    ``crew_ready[i]`` is when that robot is free for its next action and
    ``crew_cell[i]`` its current cell. ``waiting``: the current step needs a
    crew robot not yet assigned.
    """

    __slots__ = ("req", "block", "steps", "step", "crew", "crew_gone", "crew_ready", "crew_cell",
                 "waiting", "target_crew")

    def __init__(self, req: Request, block: int, checked: CheckedPlan):
        crew_size = len(checked.crew_cells)
        self.req, self.block, self.steps, self.step = req, block, checked.steps, 0
        self.crew: list[int | None] = [None] * crew_size
        self.crew_gone = [False] * crew_size
        self.crew_ready = [0.0] * crew_size
        self.crew_cell = list(checked.crew_cells)
        self.waiting = False
        self.target_crew = checked.target_crew

    def unassigned(self) -> int:
        """First crew index with no robot yet, or -1 when the crew is complete."""
        return self.crew.index(None) if None in self.crew else -1


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Digouts:
    """Dispatching requests to plans, and executing plans with crews.

    ``dirty`` is set by anything that may let a pending request start (a
    robot freed, a block unlocked, a request issued); the event loop then
    calls ``dispatch``. Planner failures of any kind (no plan, an exception,
    an illegal plan) make the request wait ``retry_s``; after
    ``max_plan_failures`` its station asks for another pod instead.
    """

    def __init__(self, floor: Floor, events: EventQueue, kin: Kinematics, fleet: Fleet, planner: Planner,
                 retry_s: float, max_plan_failures: int, direct_lifts: bool = True):
        self.floor = floor
        self.planner = planner
        self.direct_lifts = direct_lifts
        self.retry_s, self.max_plan_failures = retry_s, max_plan_failures
        self.runs: dict[int, PlanRun] = {}
        self.crew_waiters: collections.deque[PlanRun] = collections.deque()
        self.dirty = True
        self._events, self._kin, self._fleet = events, kin, fleet

    def connect(self, lanes: LanesPeer, stations: StationsPeer, storage: StoragePeer, metrics: Metrics) -> None:
        self._lanes, self._stations, self._storage, self._metrics = lanes, stations, storage, metrics

    def rebase(self, t_s: float) -> None:
        """Time ``t_s`` becomes the new zero: when each running plan's crew is ready moves back by it."""
        for run in self.runs.values():
            run.crew_ready = [t - t_s for t in run.crew_ready]

    # ------------------------------------------------------------ dispatching

    def dispatch(self) -> None:
        """Start plans for pending requests, oldest first, while robots are idle."""
        self.dirty = False
        pending = self._stations.pending
        if not pending:
            return
        fleet, now = self._fleet, self._events.now
        i = 0
        held = self.held
        while i < len(pending) and fleet.idle_count:
            req = pending[i]
            if held(req, now) is not None:
                i += 1
                continue
            if self._start_plan(req):
                self._stations.unpend(req)
                self._metrics.dispatched(req)
            else:
                i += 1

    def held(self, req: Request, now: float) -> str | None:
        """Why the dispatcher passes pending ``req`` by now, or None: its pod
        is off storage (``not_stored``), its block has a plan running
        (``locked``), a pod on its way in holds it (``inbound``: any pod with
        block conflicts, one whose cells its plan needs with cell
        conflicts), or its block is in planner back-off (``retry``)."""
        st = self._storage
        b = st.pod_block[req.pod]
        if b == NOT_STORED:
            return "not_stored"
        if st.locked[b]:
            return "locked"
        if st.inbound[b] and (req.id in st.awaiting_inbound[b] or not st.cell_conflicts):
            return "inbound"
        if st.retry_at[b] > now:
            return "retry"
        return None

    def free_robot(self, r: int) -> None:
        """Robot ``r`` has nothing to do: give it to a plan waiting for crew, or park it."""
        self._fleet.stop(r)
        if self.crew_waiters:
            run = self.crew_waiters[0]
            self._assign_crew(run, run.unassigned(), r)
            if run.unassigned() < 0:
                self.crew_waiters.popleft()
            if run.waiting:
                run.waiting = False
                self._run_step(run)
            return
        self._fleet.park(r, self._events.now)
        self.dirty = True

    def _call_planner(self, req: Request) -> Plan | None:
        f, m = self.floor, self._metrics
        request = DigoutRequest(f.size, f.size, tuple(self._storage.occ[req.block]), req.pod)
        lift = direct_lift(request) if self.direct_lifts else None
        if lift is not None:  # on a boundary cell: the planner's answer is known
            m.direct_lifts += 1
            return lift
        m.planner_calls += 1
        t0 = time.perf_counter()
        try:
            plan = self.planner(request)
            if not isinstance(plan, Plan):
                raise TypeError(f"the planner returned {type(plan).__name__}, not a Plan")
            status = PlanStatus(plan.status)  # ValueError on an unknown status
        except PlannerUnavailable:
            raise
        except Exception as err:  # a planner bug must not stop the floor
            m.planner_failures["EXCEPTION"] += 1
            m.last_planner_exception = f"{type(err).__name__}: {err}"
            return None
        finally:
            m.planner_ms += (time.perf_counter() - t0) * 1000.0
        if status not in (PlanStatus.OK, PlanStatus.BUDGET_EXHAUSTED) or not plan.actions:
            m.planner_failures[status.name] += 1
            return None
        return plan

    def _start_plan(self, req: Request) -> bool:
        plan = self._call_planner(req)
        if plan is None:
            self._plan_failed(req)
            return False
        try:
            checked = check_plan(self._storage.occ[req.block], self.floor.size, self.floor.boundary, req.pod, plan)
        except IllegalPlan:
            self._metrics.planner_failures["INVALID_PLAN"] += 1
            self._plan_failed(req)
            return False
        st = self._storage
        if st.cell_conflicts:
            cells = plan_cells(checked.steps)
            if not cells.isdisjoint(st.reserved[req.block]):
                # It needs a cell reserved for a pod on its way in: plan it again once one is lowered.
                st.awaiting_inbound[req.block].add(req.id)
                self._metrics.plans_deferred += 1
                return False
            st.busy[req.block] = cells
            st.reach[req.block] = None
        req.n_dig, req.n_slide = checked.n_dig, checked.n_slide
        self._metrics.plans_started += 1
        st.locked[req.block] = True
        run = PlanRun(req, req.block, checked)
        self.runs[req.id] = run
        home = self._storage.home_node[req.block]
        for i in range(len(run.crew)):
            r = self._fleet.take_idle(home)
            if r < 0:
                self.crew_waiters.append(run)
                break
            self._assign_crew(run, i, r)
        self._run_step(run)
        return True

    def _plan_failed(self, req: Request) -> None:
        st = self._storage
        req.fails += 1
        b = req.block
        st.retry_at[b] = self._events.now + self.retry_s
        self._events.push(st.retry_at[b], _RETRY, 0, 0)
        if req.fails >= self.max_plan_failures:
            # Give up on this pod: the station asks for another one instead.
            pod = st.draw_pod()
            if pod >= 0:
                stations = self._stations
                stations.unpend(req)
                st.pod_requested[req.pod] = False
                st.pod_requested[pod] = True
                req.pod, req.block, req.fails = pod, st.pod_block[pod], 0
                stations.pending.insert(0, req)
                stations.pending_by_pod[pod] = req
                st.demand[req.block] += 1
                self._metrics.retargeted += 1

    def on_retry(self, _a: object, _b: object) -> None:
        self.dirty = True

    # ------------------------------------------------------------ execution

    def _assign_crew(self, run: PlanRun, i: int, r: int) -> None:
        """Robot ``r`` becomes crew robot ``i``: it drives to the block's
        crossing (through the lanes) and walks in under the pods."""
        run.crew[i] = r
        run.crew_ready[i] = math.inf
        self._fleet.set_state(r, _FETCH, self._events.now)
        self._lanes.send_unladen(r, self._storage.home_node[run.block], self.floor.cell_xy(run.block, run.crew_cell[i]),
                                 functools.partial(self._crew_arrived, run, i))

    def _crew_arrived(self, run: PlanRun, i: int, _r: int, t: float) -> None:
        run.crew_ready[i] = t
        if run.waiting:
            run.waiting = False
            self._run_step(run)

    def _run_step(self, run: PlanRun) -> None:
        """Schedule the end of the current step (its timing: ``step_times``),
        or wait for a crew robot not yet assigned or still on its way."""
        fleet, kin, now = self._fleet, self._kin, self._events.now
        step = run.steps[run.step]
        for m in step:
            if run.crew[m.crew] is None or run.crew_ready[m.crew] == math.inf:
                run.waiting = True
                if run.crew[m.crew] is None and run not in self.crew_waiters:
                    self.crew_waiters.append(run)
                return
        for m in step:
            r = run.crew[m.crew]
            assert r is not None
            if fleet.state[r] == _FETCH and run.crew_ready[m.crew] <= now:
                fleet.set_state(r, _IN_BLOCK, now)
        ready = step_times(step, run.crew_ready, run.crew_cell, now, kin, self.floor.size)
        end = max(ready.values())
        for i in ready:
            run.crew_ready[i] = ready[i]
        self._events.push(end, _STEP, run.req.id, 0)

    def on_step(self, rid: int, _unused: object) -> None:
        run = self.runs[rid]
        fleet, st, now = self._fleet, self._storage, self._events.now
        occ = st.occ[run.block]
        step = run.steps[run.step]
        for t, p, src, dst, i in step:
            r = run.crew[i]
            assert r is not None
            if fleet.state[r] == _FETCH:
                fleet.set_state(r, _IN_BLOCK, now)
            if t == LIFT:
                fleet.lift(r, p)
            elif t == SLIDE:
                occ[src], occ[dst] = FREE, p
                st.pod_cell[p] = dst
                fleet.place(r, self.floor.cell_xy(run.block, dst))
            elif t == LOWER:
                fleet.lower(r)
            else:
                occ[src] = FREE
                st.pod_block[p] = NOT_STORED
                self._metrics.digs += 1
                fleet.set_state(r, _DIG_TRIP, now)
                run.crew_gone[i] = True
                fleet.await_cell(r, st.home_node[run.block])
                st.put_away(r, fleet.node[r], run.block, src)
        self._metrics.slides += sum(1 for m in step if m.action == SLIDE)
        st.reach[run.block] = None
        run.step += 1
        if run.step < len(run.steps):
            self._run_step(run)
            return
        self._finish(run)

    def _finish(self, run: PlanRun) -> None:
        """The target leaves for its station; the rest of the crew is released."""
        del self.runs[run.req.id]
        fleet, st, now = self._fleet, self._storage, self._events.now
        b, req = run.block, run.req
        r = run.crew[run.target_crew]
        assert r is not None
        cell = st.pod_cell[req.pod]
        st.occ[b][cell] = FREE
        st.pod_block[req.pod] = NOT_STORED
        st.locked[b] = False
        st.busy[b] = frozenset()
        st.reach[b] = None
        self.dirty = True
        for i, other in enumerate(run.crew):
            if i != run.target_crew and other is not None and not run.crew_gone[i] \
                    and fleet.state[other] in (_FETCH, _IN_BLOCK):
                fleet.set_node(other, st.home_node[b])
                self.free_robot(other)
        fleet.set_node(r, st.home_node[b])
        fleet.set_state(r, _TO_STATION, now)
        fleet.send(r, StationGoal(req))
        self._lanes.leave_block(r, b, cell)
        if st.waiting:
            st.retry_waiting()
