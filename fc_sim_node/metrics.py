"""What the simulator measures: time integrals, throughput windows, run totals.

Integrals (robots in lanes, stations online, requests outstanding) are
advanced whenever their integrand is about to change, so means over any
span are exact. A window ``[t_start, t_end)`` closes every ``window_s``.

Two counters feed the regime report (:mod:`fc_sim_node.regime`) and no
event: the dispatch wait (request issue to its plan start or direct lift,
summed over the requests dispatched) and the crossing wait (robot-seconds
robots spend queued at a lane segment's mouth, from ``request_segment``
queueing them to their entry by a wake or the deadlock back-off, an
integral like the lanes', and the number of such waits begun). They are
kept as run totals (``regime_totals``) and per open window
(``regime_window``); neither is in ``WindowReport`` or the summary.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from mypy_extensions import mypyc_attr

from fc_sim_node.events import EventKind
from fc_sim_node.fleet import STATE_NAMES

if TYPE_CHECKING:
    from fc_sim_node.events import EventQueue
    from fc_sim_node.fleet import Fleet
    from fc_sim_node.floor import Floor
    from fc_sim_node.request import Request
    from fc_sim_node.resource import QueueSpace


class StationsPeer(Protocol):
    """What the metrics read of the stations (fc_sim_node.stations)."""

    online: list[bool]
    outstanding: list[int]
    outstanding_total: int
    served: list[int]
    space: list[QueueSpace]
    busy_s: list[float]
    busy_since: list[float | None]
    rho: float
    pending: list[Request]

    @property
    def queue_limit(self) -> int: ...

    def busy_so_far_s(self, s: int, now: float) -> float: ...


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass
class WindowReport:
    """Measurements over ``[t_start, t_end)``; maps onto msgs_schema/Throughput."""

    t_start: float
    t_end: float
    completed: int
    rate_per_hour: float
    station_ids: list[str]
    station_completed: list[int]
    rho: float
    queue_limit: int
    mean_retrieval_time_s: float
    digs_per_retrieval: float
    slides_per_retrieval: float
    station_utilisation: float
    lane_occupancy: float
    robot_state_names: list[str]
    robot_state_counts: list[int]


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass
class StationSnapshot:
    """One station now; maps onto msgs_schema/StationState."""

    id: str
    online: bool
    queue_limit: int
    requests_queued: int
    robots_waiting: int
    served: int
    utilisation: float


@dataclass(frozen=True)
class RegimeCounters:
    """The regime report's counters over a span (a run so far, or the open
    window so far); integrals up to now, read without advancing them."""

    t_start: float
    t_end: float
    dispatch_wait_s: float      # summed over the requests dispatched in the span
    dispatches: int
    crossing_wait_s: float      # robot-seconds queued at lane segment mouths in the span
    crossing_waits: int         # waits begun in the span
    robots_waiting_at_crossings: int  # queued at a segment mouth now


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
@dataclass
class _Tally:
    """Sums over the open window."""

    n_stations: int
    completed: int = 0
    retrieval_s: float = 0.0
    digs: int = 0
    slides: int = 0
    busy_s: float = 0.0          # station picking time
    lane_area: float = 0.0       # robot-seconds in lanes
    online_area: float = 0.0     # station-seconds online
    station_completed: list[int] = field(default_factory=list)
    dispatch_wait_s: float = 0.0  # issue to plan start / direct lift, summed over requests dispatched
    dispatches: int = 0
    crossing_wait_area: float = 0.0  # robot-seconds queued at lane segment mouths
    crossing_waits: int = 0          # such waits begun

    def __post_init__(self) -> None:
        self.station_completed = [0] * self.n_stations


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Metrics:
    """Counters, integrals and windows of one run."""

    def __init__(self, floor: Floor, events: EventQueue, fleet: Fleet, window_s: float):
        self.floor, self._events, self._fleet = floor, events, fleet
        self.window_s = window_s
        self.events = 0
        self.completed = 0
        self.sum_retrieval_s = 0.0
        self.sum_dig = self.sum_slide = 0
        self.planner_calls = 0
        self.direct_lifts = 0  # targets on a boundary cell, lifted without asking the planner
        self.planner_ms = 0.0
        self.planner_failures: collections.Counter[str] = collections.Counter()
        self.last_planner_exception = ""
        self.deadlock_recoveries = 0
        self.cancelled = self.retargeted = self.redirected = 0
        self.plans_started = 0
        self.plans_deferred = 0  # plans that needed a cell reserved for a pod on its way in (cell conflicts)
        self.digs = self.slides = 0
        self.shuffled_putaways = self.putaway_slides = self.shuffles_no_idle_helper = 0
        self.lane_robots = 0
        self.lane_area = 0.0
        self._lane_last = 0.0
        self.online_area = 0.0
        self._online_last = 0.0
        self.outstanding_area = 0.0
        self.dispatch_wait_s = 0.0
        self.dispatches = 0
        self.crossing_waiting = 0       # robots queued at a lane segment mouth now
        self.crossing_wait_area = 0.0   # robot-seconds of such waits
        self.crossing_waits = 0         # waits begun
        self._crossing_last = 0.0
        self.window_start = 0.0
        self.window = _Tally(len(floor.stations))
        self.closed: list[WindowReport] = []  # windows closed since the caller last took them

    def connect(self, stations: StationsPeer) -> None:
        self._stations = stations

    def restart(self) -> None:
        """The run's measurements begin now, at time 0 (the clock was just
        rebased): every counter, integral and total starts from zero, the
        levels they integrate (robots in lanes, robots queued at crossings)
        are kept, and the first window closes at ``window_s``."""
        lane_robots, crossing_waiting, stations = self.lane_robots, self.crossing_waiting, self._stations
        self.__init__(self.floor, self._events, self._fleet, self.window_s)  # type: ignore[misc]
        self.lane_robots, self.crossing_waiting = lane_robots, crossing_waiting
        self.connect(stations)
        self._events.drop(EventKind.WINDOW)
        self._events.push(self.window_s, EventKind.WINDOW)

    # ------------------------------------------------------------ integrals

    def lane_change(self, delta: int) -> None:
        """Robots in lanes change by ``delta`` now."""
        now = self._events.now
        dt = now - self._lane_last
        self.lane_area += self.lane_robots * dt
        self.window.lane_area += self.lane_robots * dt
        self._lane_last = now
        self.lane_robots += delta

    def online_change(self) -> None:
        """Stations online or requests outstanding are about to change now."""
        now = self._events.now
        dt = now - self._online_last
        n = sum(self._stations.online)
        self.online_area += n * dt
        self.window.online_area += n * dt
        self.outstanding_area += self._stations.outstanding_total * dt
        self._online_last = now

    def crossing_change(self, delta: int) -> None:
        """Robots queued at lane segment mouths change by ``delta`` now (+1 counts a wait begun)."""
        now = self._events.now
        dt = now - self._crossing_last
        self.crossing_wait_area += self.crossing_waiting * dt
        self.window.crossing_wait_area += self.crossing_waiting * dt
        self._crossing_last = now
        self.crossing_waiting += delta
        if delta > 0:
            self.crossing_waits += delta
            self.window.crossing_waits += delta

    def flush(self) -> None:
        self.lane_change(0)
        self.online_change()
        self.crossing_change(0)

    def dispatched(self, req: Request) -> None:
        """``req`` left the dispatcher's queue now: its plan started (or its direct lift)."""
        wait_s = self._events.now - req.t_issued
        self.dispatch_wait_s += wait_s
        self.dispatches += 1
        self.window.dispatch_wait_s += wait_s
        self.window.dispatches += 1

    def retrieval_done(self, s: int, pick_start: float, req: Request) -> None:
        """Station ``s`` finished the pick of ``req`` (begun at ``pick_start``)."""
        assert req.t_presented is not None
        now = self._events.now
        w = self.window
        w.busy_s += now - max(pick_start, self.window_start)
        w.station_completed[s] += 1
        self.completed += 1
        wait_s = req.t_presented - req.t_issued
        w.completed += 1
        w.retrieval_s += wait_s
        w.digs += req.n_dig
        w.slides += req.n_slide
        self.sum_retrieval_s += wait_s
        self.sum_dig += req.n_dig
        self.sum_slide += req.n_slide

    # ------------------------------------------------------------ reports

    def on_window(self, _a: object, _b: object) -> None:
        """The WINDOW event: close the open window (:meth:`take_closed` hands it out)."""
        self.closed.append(self.close_window())

    def take_closed(self) -> list[WindowReport]:
        """The windows closed since the last call, oldest first."""
        closed, self.closed = self.closed, []
        return closed

    def close_window(self) -> WindowReport:
        """Close the open window now, open the next, and schedule its end."""
        self.flush()
        st = self._stations
        t0, t1 = self.window_start, self._events.now
        span = t1 - t0
        w = self.window
        for since in st.busy_since:
            if since is not None:
                w.busy_s += t1 - max(since, t0)
        done = w.completed
        nan = math.nan
        report = WindowReport(
            t_start=t0, t_end=t1, completed=done, rate_per_hour=done * 3600.0 / span,
            station_ids=[s.id for s in self.floor.stations],
            station_completed=list(w.station_completed), rho=st.rho, queue_limit=st.queue_limit,
            mean_retrieval_time_s=w.retrieval_s / done if done else nan,
            digs_per_retrieval=w.digs / done if done else nan,
            slides_per_retrieval=w.slides / done if done else nan,
            station_utilisation=min(1.0, w.busy_s / w.online_area) if w.online_area else 0.0,
            lane_occupancy=w.lane_area / (self.floor.lane_capacity * span),
            robot_state_names=list(STATE_NAMES), robot_state_counts=list(self._fleet.state_counts),
        )
        self.window = _Tally(len(self.floor.stations))
        self.window_start = t1
        self._events.push(t1 + self.window_s, EventKind.WINDOW)
        return report

    def _crossing_open_s(self) -> float:
        """Robot-seconds queued at segment mouths since the last change, not yet in the areas."""
        return self.crossing_waiting * (self._events.now - self._crossing_last)

    def regime_totals(self) -> RegimeCounters:
        """The regime counters of the run so far (nothing is advanced)."""
        return RegimeCounters(0.0, self._events.now, self.dispatch_wait_s, self.dispatches,
                              self.crossing_wait_area + self._crossing_open_s(), self.crossing_waits,
                              self.crossing_waiting)

    def areas_now(self) -> tuple[float, float, float]:
        """Robot-seconds in lanes, station-seconds online and request-seconds
        outstanding of the run so far, up to now (nothing is advanced)."""
        now = self._events.now
        lane = self.lane_area + self.lane_robots * (now - self._lane_last)
        dt = now - self._online_last
        online = self.online_area + sum(self._stations.online) * dt
        return lane, online, self.outstanding_area + self._stations.outstanding_total * dt

    def regime_window(self) -> RegimeCounters:
        """The regime counters of the open window so far (reset when it closes)."""
        w = self.window
        return RegimeCounters(self.window_start, self._events.now, w.dispatch_wait_s, w.dispatches,
                              w.crossing_wait_area + self._crossing_open_s(), w.crossing_waits,
                              self.crossing_waiting)

    def station_states(self) -> list[StationSnapshot]:
        st, now = self._stations, self._events.now
        out = []
        for s, station in enumerate(self.floor.stations):
            busy = st.busy_so_far_s(s, now)
            out.append(StationSnapshot(station.id, st.online[s], st.queue_limit, st.outstanding[s],
                                       len(st.space[s].users) + len(st.space[s].waiters), st.served[s],
                                       min(1.0, busy / now) if now > 0 else 0.0))
        return out

    def summary(self, seed: int, event_times_s: list[float]) -> dict[str, Any]:
        """Run totals, JSON-able (no NaN: undefined means are None)."""
        self.flush()
        st, fleet, f = self._stations, self._fleet, self.floor
        t = self._events.now
        done = self.completed
        busy = sum(st.busy_s, 0.0) + sum((t - b for b in st.busy_since if b is not None), 0.0)
        shares = fleet.state_shares(t)
        return {
            "map": f.name, "robots": fleet.n, "seed": seed, "sim_s": t,
            "rho": st.rho, "queue_limit": st.queue_limit,
            "completed": done, "rate_per_hour": done * 3600.0 / t if t > 0 else 0.0,
            "mean_retrieval_time_s": self.sum_retrieval_s / done if done else None,
            "digs_per_retrieval": self.sum_dig / done if done else None,
            "slides_per_retrieval": self.sum_slide / done if done else None,
            "station_utilisation": busy / self.online_area if self.online_area > 0 else 0.0,
            "lane_occupancy": self.lane_area / (f.lane_capacity * t) if t > 0 else 0.0,
            "mean_requests_outstanding": self.outstanding_area / t if t > 0 else 0.0,
            "robot_state_share": dict(zip(STATE_NAMES, shares)),
            "plans_started": self.plans_started, "plans_deferred": self.plans_deferred,
            "digs": self.digs, "slides": self.slides,
            "planner_calls": self.planner_calls, "direct_lifts": self.direct_lifts, "planner_ms": self.planner_ms,
            "planner_failures": dict(sorted(self.planner_failures.items())),
            "last_planner_exception": self.last_planner_exception,
            "requests_pending": len(st.pending), "requests_cancelled": self.cancelled,
            "requests_retargeted": self.retargeted, "requests_redirected": self.redirected,
            "deadlock_recoveries": self.deadlock_recoveries, "shuffled_putaways": self.shuffled_putaways,
            "putaway_slides": self.putaway_slides, "shuffles_no_idle_helper": self.shuffles_no_idle_helper,
            "events": self.events,
            "event_times_s": list(event_times_s),
            "station_served": {s.id: st.served[i] for i, s in enumerate(f.stations)},
        }
