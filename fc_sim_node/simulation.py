"""Discrete-event model of a robotic fulfillment-center floor: the façade.

Pure Python, no ROS. One ``Simulation`` runs one floor with a fleet of
robots; the planner is a plain callable ``DigoutRequest -> Plan``. The
model is in sub-models, one file each (docs/simulator.md describes them):

- ``events``: the event loop: the queue, the kinds of event and their handlers;
- ``config``: ``SimConfig`` and the typed ``ScenarioEvent``;
- ``kinematics``: robot motion times;
- ``fleet``: robots' states, goals and the idle pool;
- ``resource``: capacity plus FIFO, for lane segments and queue spaces;
- ``lanes``: lane segments, crossings, routing, congestion;
- ``stations``: requests, queue space, picks, logout;
- ``storage``: pods in blocks, popularity, the put-away policy and trips;
- ``digout``: the plan checker, the dispatcher and plan execution;
- ``metrics``: integrals, windows and the run summary;
- ``checkpoint``: the whole state as bytes and in files;
- ``invariants``: what must hold between events (for tests).

Determinism: one ``random.Random`` per stream (pods, picks, scenario), all
seeded from ``SimConfig.seed``; the event heap is keyed ``(time, seq)``.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from typing import Any

from fc_digout.plan import FREE
from fc_sim_node.config import RQ4_WINDOW_S, ScenarioEvent, SimConfig, rq4_events
from fc_sim_node.digout import Digouts, Planner
from fc_sim_node.events import EventKind, EventQueue, Trace
from fc_sim_node.fleet import STATE_NAMES, Fleet
from fc_sim_node.floor import Floor
from fc_sim_node.kinematics import run_kinematics
from fc_sim_node.lanes import Lanes
from fc_sim_node.metrics import Metrics, StationSnapshot, WindowReport
from fc_sim_node.stations import Stations
from fc_sim_node.storage import PUTAWAY_POLICIES, NearestBlockPutAway, PutAwayPolicy, Storage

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
    requests as that work left them. :func:`fc_sim_node.checkpoint.dumps`
    keeps such a start for another process. ``trace``, when given, is called with every event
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
        on, kind = self.events.on, EventKind
        on(kind.SEG_END, self.lanes.on_seg_end)
        on(kind.STEP, self.digouts.on_step)
        on(kind.AT_STATION, self.stations.on_at_station)
        on(kind.PICK_DONE, self.stations.on_pick_done)
        on(kind.STORED, self.storage.on_stored)
        on(kind.WAIT_TIMEOUT, self.lanes.on_wait_timeout)
        on(kind.WINDOW, self.metrics.on_window)
        on(kind.SCENARIO, self._on_scenario)
        on(kind.RETRY, self.digouts.on_retry)
        on(kind.WAKE, self.lanes.on_wake)
        on(kind.HEAD, self.lanes.on_head)
        assert not self.events.unhandled(), f"no handler for {self.events.unhandled()}"
        self.aging: dict[str, Any] | None = None   # what the aging did, for the summary (None: not aged)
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

    def set_parameter(self, name: str, value: float) -> None:
        """Set tunable ``name`` (fc_tunables, owner fc_sim_node) from now
        on: the in-process setter and the node's. KeyError for a name the
        simulator does not own; the setter's ValueError for a bad value."""
        self._tunable(name)[1](value)

    def parameter(self, name: str) -> float:
        """The value of tunable ``name`` in force; KeyError as :meth:`set_parameter`."""
        return self._tunable(name)[0]()

    def _tunable(self, name: str) -> tuple[Callable[[], float], Callable[[float], None]]:
        """The getter and setter of each tunable the simulator owns: a new one is a case here."""
        owned = {"rho": (lambda: self.rho, self.set_rho)}
        if name not in owned:
            raise KeyError(f"the simulator owns no tunable parameter {name!r}; it owns {', '.join(owned)}")
        return owned[name]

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
        """Process every event with time <= t_s (the dispatcher runs after
        each that leaves requests to dispatch, and first if requests were
        issued before any: at start, on set_rho or a login); return the
        windows closed."""
        self.metrics.events += self.events.run_until(t_s, self.digouts, self.trace)
        return self.metrics.take_closed()

    def next_event_time(self) -> float:
        """Time of the next pending event (inf when none)."""
        return self.events.next_time()

    def station_states(self) -> list[StationSnapshot]:
        return self.metrics.station_states()

    def summary(self) -> dict[str, Any]:
        """Run totals, JSON-able (no NaN: undefined means are None); with
        ``aging``, what the aging before t = 0 did (its retrievals and planner
        calls, failures and last exception), which the totals leave out."""
        out = self.metrics.summary(self.cfg.seed, self.event_times_s)
        if self.aging is not None:
            out["aging"] = self.aging
        return out

    def floor_snapshot(self) -> dict[str, Any]:
        """Blocks, pods, robots and stations in cell units, for a marker view."""
        f, occ = self.floor, self.storage.occ
        pods = [f.cell_xy(b, k) for b in range(f.n_blocks) for k, p in enumerate(occ[b]) if p != FREE]
        return {
            "blocks": [(ox, oy, f.size, f.size) for ox, oy in f.block_origin],
            "pods": pods,
            "robots": [(x, y, self.fleet.pod[r] >= 0) for r, (x, y) in enumerate(self.fleet.xy)],
            "stations": [(st.x, st.y, self.stations.online[s]) for s, st in enumerate(f.stations)],
        }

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
