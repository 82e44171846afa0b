"""Discrete-event model of a robotic fulfillment-center floor: the façade.

Pure Python, no ROS. One ``Simulation`` runs one floor with a fleet of
robots; the planner is a plain callable ``DigoutRequest -> Plan``. The
model is in sub-models, one file each (docs/simulator.md describes them):

- ``events``: the event queue and the kinds of event;
- ``config``: ``SimConfig`` and the typed ``ScenarioEvent``;
- ``kinematics``: robot motion times;
- ``fleet``: robots' states, goals and the idle pool;
- ``resource``: capacity plus FIFO, for lane segments and queue spaces;
- ``lanes``: lane segments, crossings, routing, congestion;
- ``stations``: requests, queue space, picks, logout;
- ``storage``: pods in blocks, popularity, the put-away policy and trips;
- ``digout``: the plan checker, the dispatcher and plan execution;
- ``metrics``: integrals, windows and the run summary.

Determinism: one ``random.Random`` per stream (pods, picks, scenario), all
seeded from ``SimConfig.seed``; the event heap is keyed ``(time, seq)``.
"""

from __future__ import annotations

import copyreg
import heapq
import io
import math
import pickle
import random
from collections.abc import Callable
from typing import Any

from fc_digout.plan import FREE, DigoutRequest, Plan
from fc_sim_node.config import RQ4_WINDOW_S, ScenarioEvent, SimConfig, rq4_events
from fc_sim_node.digout import Digouts, Planner, plan_cells
from fc_sim_node.events import EventKind, EventQueue
from fc_sim_node.fleet import STATE_NAMES, Fleet, RobotState, StoreGoal
from fc_sim_node.floor import Floor
from fc_sim_node.kinematics import run_kinematics
from fc_sim_node.lanes import Lanes
from fc_sim_node.metrics import Metrics, StationSnapshot, WindowReport
from fc_sim_node.resource import LaneSegment, QueueSpace
from fc_sim_node.stations import Stations
from fc_sim_node.storage import PUTAWAY_POLICIES, NearestBlockPutAway, PutAwayPolicy, Storage

Trace = Callable[[float, EventKind, Any, Any], None]

_WINDOW, _SCENARIO = EventKind.WINDOW, EventKind.SCENARIO


class Simulation:
    """A floor, a fleet and stations, advanced by ``run_until``.

    ``planner`` is called synchronously with a DigoutRequest; any status is
    handled (no plan: the request waits ``retry_s`` and after
    ``max_plan_failures`` failures its station asks for another pod).
    ``putaway`` chooses where pods go back to storage (default: the policy
    ``config.putaway`` names). The floor is laid out (``initial_floor``)
    and, with ``aging_s`` > 0, worked that long at the run's own settings
    (this planner, no scenario events, no trace); that moment becomes t = 0
    (:meth:`_age`), so the run starts with the floor, the fleet and the
    requests as that work left them. :meth:`checkpoint` keeps such a start
    for another process. ``trace``, when given, is called with every event
    as it is processed: ``(time, kind, a, b)``.
    Raises ValueError/FloorError from ``SimConfig.validate``.
    """

    def __init__(self, floor: Floor, config: SimConfig, planner: Planner,
                 putaway: PutAwayPolicy | None = None, trace: Trace | None = None):
        config.validate(floor)
        self.floor, self.cfg = floor, config
        self.trace: Trace | None = None
        seed = config.seed
        self.events = EventQueue()
        self.kinematics = run_kinematics(floor.cell_m, config)
        policy = putaway or PUTAWAY_POLICIES[config.putaway](floor)
        self.storage = Storage(floor, config.zipf_s, random.Random(f"{seed}:pods"), policy, config.shuffle_helpers,
                               config.block_conflicts == "cells",
                               random.Random(f"{seed}:stow") if config.initial_floor == "stowed" else None)
        self.fleet = Fleet(floor, config.robots)
        self.metrics = Metrics(floor, self.events, self.fleet, config.window_s)
        self.lanes = Lanes(floor, self.events, self.kinematics, self.fleet, self.metrics, config.deadlock_timeout_s,
                           config.unladen_in_lanes)
        self.stations = Stations(floor, self.events, self.kinematics, self.fleet, random.Random(f"{seed}:pick"))
        self.digouts = Digouts(floor, self.events, self.kinematics, self.fleet, planner, config.retry_s,
                               config.max_plan_failures, config.direct_lifts)
        self.storage.connect(self.events, self.kinematics, self.fleet, self.lanes, self.stations, self.digouts,
                             self.metrics)
        self.lanes.connect(self.stations, self.storage)
        self.stations.connect(self.lanes, self.storage, self.digouts, self.metrics)
        self.digouts.connect(self.lanes, self.stations, self.storage, self.metrics)
        self.metrics.connect(self.stations)
        self.set_rho(config.rho)
        self.events.push(config.window_s, _WINDOW)
        self._handlers: tuple[Callable[[Any, Any], None] | None, ...] = (
            self.lanes.on_seg_end, self.digouts.on_step, self.stations.on_at_station, self.stations.on_pick_done,
            self.storage.on_stored, self.lanes.on_wait_timeout, None, self._on_scenario, self.digouts.on_retry,
            self.lanes.on_wake, self.lanes.on_head)
        assert len(self._handlers) == len(EventKind)
        self.aging: dict | None = None   # what the aging did, for the summary (None: not aged)
        if config.aging_s > 0:
            self._age(config.aging_s)
        self.trace = trace
        self._rng_scenario = random.Random(f"{seed}:scenario")
        self.event_times_s: list[float] = []  # scenario event times, drawn ones included
        for i, ev in enumerate(config.events):
            t_s = self._rng_scenario.uniform(*RQ4_WINDOW_S) if ev.t_s is None else ev.t_s
            self.event_times_s.append(float(t_s))
            self.events.push(float(t_s), _SCENARIO, i, 0)

    def _age(self, aging_s: float) -> None:
        """Work the floor ``aging_s`` (its windows discarded), then make that
        moment t = 0: every time the state holds moves back by ``aging_s``
        and the run's measurements start from zero. The run goes on as the
        longer run would, its clock shifted (up to the rounding of the
        shifted times: two events a rounding apart may tie, or untie)."""
        self.run_until(aging_s)
        m = self.metrics
        self.aging = {"aging_s": aging_s, "completed": m.completed, "planner_calls": m.planner_calls,
                      "planner_failures": dict(m.planner_failures), "last_planner_exception": m.last_planner_exception}
        self.events.rebase(aging_s)
        for part in (self.lanes, self.stations, self.storage, self.digouts):
            part.rebase(aging_s)
        self.fleet.rebase()
        self.metrics.restart()

    # ------------------------------------------------------------ public API

    @property
    def now(self) -> float:
        """Sim time (s)."""
        return self.events.now

    @property
    def rho(self) -> float:
        return self.stations.rho

    @property
    def queue_limit(self) -> int:
        return self.stations.queue_limit

    def set_rho(self, rho: float) -> None:
        """Queue scale from now on; ValueError on non-finite or <= 0."""
        if isinstance(rho, bool) or not (isinstance(rho, (int, float)) and math.isfinite(rho) and rho > 0):
            raise ValueError(f"rho must be finite and > 0, got {rho!r}")
        self.stations.set_rho(float(rho))

    def set_station_online(self, station_id: str, online: bool) -> None:
        """Log a station on or off; KeyError on an unknown id.

        Logging off cancels the station's pending (not yet planned) requests
        and redirects its in-flight ones to the online station with the
        fewest outstanding requests; with none online they wait at their
        station until it logs on again.
        """
        ids = [st.id for st in self.floor.stations]
        if station_id not in ids:
            raise KeyError(f"unknown station {station_id!r}")
        self.stations.set_online(ids.index(station_id), online)
        if self.digouts.dirty:
            self.digouts.dispatch()

    def run_until(self, t_s: float) -> list[WindowReport]:
        """Process every event with time <= t_s; return the windows closed."""
        reports: list[WindowReport] = []
        q, heap, handlers, digouts, trace = self.events, self.events.heap, self._handlers, self.digouts, self.trace
        close_window = self.metrics.close_window
        heappop = heapq.heappop
        n = 0
        if digouts.dirty:  # requests issued before any event (at start, on set_rho or a login)
            digouts.dispatch()
        while heap and heap[0][0] <= t_s:
            t, _, kind, a, b = heappop(heap)
            q.now = t
            n += 1
            if trace is not None:
                trace(t, kind, a, b)
            if kind == _WINDOW:
                reports.append(close_window())
            else:
                handlers[kind](a, b)  # type: ignore[misc]
            if digouts.dirty:
                digouts.dispatch()
        self.metrics.events += n
        if t_s > q.now:
            q.now = t_s
        return reports

    def checkpoint(self) -> bytes:
        """The whole state (events, robots, pods, stations, metrics, RNG
        streams) as bytes; :meth:`restore` continues the run from it exactly.
        The floor, planner and trace are not in it: ``restore`` is given them."""
        planner, trace = self.digouts.planner, self.trace
        self.digouts.planner, self.trace = _detached_planner, None
        try:
            buf = io.BytesIO()
            pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
            pickler.dispatch_table = {**copyreg.dispatch_table, Floor: lambda _floor: (_restored_floor, ())}
            pickler.dump((CHECKPOINT_VERSION, self))
        finally:
            self.digouts.planner, self.trace = planner, trace
        return buf.getvalue()

    @classmethod
    def restore(cls, data: bytes, floor: Floor, planner: Planner, trace: Trace | None = None) -> Simulation:
        """The simulation saved by :meth:`checkpoint`, on ``floor`` (the map it
        ran on) with ``planner`` and ``trace``. ValueError for data that is not
        a checkpoint of this version."""
        _RESTORING.append(floor)
        try:
            version, sim = _Restorer(io.BytesIO(data)).load()
        except Exception as err:  # noqa: BLE001 - whatever a damaged file raises, it is not a checkpoint
            raise ValueError(f"not a simulator checkpoint: {type(err).__name__}: {err}") from None
        finally:
            _RESTORING.pop()
        if version != CHECKPOINT_VERSION or not isinstance(sim, cls):
            raise ValueError(f"checkpoint version {version!r}, this simulator reads {CHECKPOINT_VERSION}")
        sim.digouts.planner, sim.trace = planner, trace
        return sim

    def next_event_time(self) -> float:
        """Time of the next pending event (inf when none)."""
        return self.events.next_time()

    def station_states(self) -> list[StationSnapshot]:
        return self.metrics.station_states()

    def summary(self) -> dict:
        """Run totals, JSON-able (no NaN: undefined means are None); with
        ``aging``, what the aging before t = 0 did (its retrievals and planner
        calls, failures and last exception), which the totals leave out."""
        out = self.metrics.summary(self.cfg.seed, self.event_times_s)
        if self.aging is not None:
            out["aging"] = self.aging
        return out

    def floor_snapshot(self) -> dict:
        """Blocks, pods, robots and stations in cell units, for a marker view."""
        f, occ = self.floor, self.storage.occ
        pods = [f.cell_xy(b, k) for b in range(f.n_blocks) for k, p in enumerate(occ[b]) if p != FREE]
        return {
            "blocks": [(ox, oy, f.size, f.size) for ox, oy in f.block_origin],
            "pods": pods,
            "robots": [(x, y, self.fleet.pod[r] >= 0) for r, (x, y) in enumerate(self.fleet.xy)],
            "stations": [(st.x, st.y, self.stations.online[s]) for s, st in enumerate(f.stations)],
        }

    def check_invariants(self) -> None:
        """Raise AssertionError when the state is inconsistent (used by tests)."""
        f, st, fleet, stations = self.floor, self.storage, self.fleet, self.stations
        seen: dict[int, tuple[int, int]] = {}
        for b in range(f.n_blocks):
            for k, p in enumerate(st.occ[b]):
                if p != FREE:
                    assert p not in seen, f"pod {p} in two cells"
                    seen[p] = (b, k)
                    assert (st.pod_block[p], st.pod_cell[p]) == (b, k), f"pod {p} index out of date"
        carried = [p for p in fleet.pod if p >= 0 and p not in seen]
        assert len(set(carried)) == len(carried), "pod carried twice"
        assert len(seen) + len(carried) == st.n_pods, "pod count changed"
        held = [0] * len(self.lanes.segments)
        for r in range(fleet.n):
            h = fleet.hold[r]
            if type(h) is LaneSegment:
                held[h.index] += 1
                assert r in h.users, f"robot {r} holds segment {h.index} but is not in it"
        segments = self.lanes.segments
        assert [len(seg.users) for seg in segments] == held, "segment occupancy out of date"
        for seg in segments:
            # one robot per lane cell, but for robots let in by the deadlock back-off
            assert len(seg.users) - sum(fleet.forced[r] for r in seg.users) <= seg.capacity, "lane over capacity"
        assert sum(held) == self.metrics.lane_robots
        assert fleet.state_counts == [fleet.state.count(s) for s in RobotState], "state counts out of date"
        for r in range(fleet.n):
            if fleet.state[r] == RobotState.AT_STATION:
                assert type(fleet.hold[r]) is QueueSpace, f"robot {r} at a station outside its queue space"
        assert fleet.idle_count == sum(len(v) for v in fleet.idle_at.values())
        # Every robot driving to or working in a block belongs to a live plan's crew or helps a shuffle.
        crew = {r for run in self.digouts.runs.values() for r in run.crew if r is not None}
        helpers = {g.helper for g in fleet.goal if type(g) is StoreGoal and g.helper >= 0}
        for r in range(fleet.n):
            if fleet.state[r] in (RobotState.FETCH, RobotState.IN_BLOCK):
                assert r in crew or r in helpers, f"robot {r} is {fleet.state[r].name} for no plan or shuffle"
            elif fleet.state[r] == RobotState.IDLE:
                assert r in fleet.idle_at[fleet.node[r]], f"idle robot {r} not in the idle pool"
        # Each put-away on its way holds its cells; they stay free (but a shuffle's line) until it lowers its pod,
        # and no running plan uses them.
        reserved: list[set[int]] = [set() for _ in range(f.n_blocks)]
        inbound = [0] * f.n_blocks
        for g in fleet.goal:
            if type(g) is StoreGoal:
                cells = set(g.cells())
                assert cells.isdisjoint(reserved[g.block]), f"a cell of block {g.block} reserved twice"
                assert all(st.occ[g.block][k] == FREE for k in (g.shift[:1] or g.cells())), "reserved cell taken"
                assert cells.isdisjoint(st.busy[g.block]), f"a plan in block {g.block} uses a reserved cell"
                reserved[g.block] |= cells
                inbound[g.block] += 1
        assert reserved == st.reserved and inbound == st.inbound, "reservations out of date"
        # A running plan holds exactly the cells its moves use; a deferred request waits for a pod on its way in.
        runs = {run.block: run for run in self.digouts.runs.values()}
        for b in range(f.n_blocks):
            run = runs.get(b)
            want = plan_cells(run.steps) if run is not None and st.cell_conflicts else frozenset()
            assert st.busy[b] == want, f"block {b}: busy cells out of date"
            assert not st.awaiting_inbound[b] or st.inbound[b] > 0, f"block {b}: a request waits for no pod"
        for space in stations.space:
            assert len(space.users) <= space.capacity, "station queue space overfull"
        # Every request issued is pending, being dug out, on its way, or presented.
        live = stations.live_requests()
        assert len({q.id for q in live}) == len(live), "request in two places"
        assert sum(stations.outstanding) == stations.outstanding_total == len(live), "request lost"
        for s in range(len(f.stations)):
            assert stations.outstanding[s] == sum(1 for q in live if q.station == s)
        assert all(st.pod_requested[q.pod] for q in live)

    # ------------------------------------------------------------ scenario

    def _on_scenario(self, i: int, _unused: object) -> None:
        ev = self.cfg.events[i]
        stations, rng = self.stations, self._rng_scenario
        if ev.kind == "logout":
            online = [s for s, on in enumerate(stations.online) if on]
            for s in sorted(rng.sample(online, round(ev.fraction * len(online)))):
                stations.set_online(s, False)
        else:
            offline = [s for s, on in enumerate(stations.online) if not on]
            for s in sorted(rng.sample(offline, round(ev.fraction * len(offline)))):
                stations.set_online(s, True)


__all__ = ["STATE_NAMES", "NearestBlockPutAway", "Planner", "PutAwayPolicy", "ScenarioEvent", "SimConfig", "Simulation",
           "StationSnapshot", "WindowReport", "rq4_events"]


CHECKPOINT_VERSION = 3
"""Bumped whenever the simulator's state changes shape."""


def _detached_planner(request: DigoutRequest) -> Plan:
    """The planner of a simulation being checkpointed: ``restore`` puts the real one back."""
    raise RuntimeError("a checkpointed simulation has no planner until restored")


_RESTORING: list[Floor] = []
"""The floor a checkpoint being restored runs on (the floor is not pickled)."""


def _restored_floor() -> Floor:
    if not _RESTORING:
        raise pickle.UnpicklingError("a floor outside Simulation.restore")
    return _RESTORING[-1]


class _Restorer(pickle.Unpickler):
    """Loads only the simulator's own classes and the standard types it uses:
    a checkpoint names no other callable (a file that does is refused)."""

    _PACKAGES = ("fc_sim_node", "fc_digout", "numpy")
    _NAMES = {
        "builtins": {"set", "frozenset", "list", "dict", "tuple", "int", "float", "bool", "str", "bytes",
                     "bytearray", "complex", "range", "slice", "object", "getattr"},
        "collections": {"deque", "Counter", "OrderedDict", "defaultdict"},
        "functools": {"partial"},
        "random": {"Random"},
        "copyreg": {"_reconstructor"},
    }

    def find_class(self, module: str, name: str):
        if module.split(".")[0] in self._PACKAGES or name in self._NAMES.get(module, ()):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"checkpoint refers to {module}.{name}")
