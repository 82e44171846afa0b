"""The regime sampler: what a running floor looks like at a sample time.

Pure Python, no ROS, and read-only: sampling a ``Simulation`` between
``run_until`` calls changes no event and no integral (nothing is advanced).
``RegimeSampler(sim).sample()`` returns a flat dict of

- the state now (at the sample time): free edge and inner cells on the
  floor (occupancy only: a free cell reserved for a pod on its way in counts
  as free, and is also counted in ``reserved_cells``), how deep the targets
  of the pending (not yet planned) requests stand (``depth``: rings from the
  block's edge, 0 on the edge), how many pending requests are blocked (their
  block has a plan running, a pod on its way in, a planner back-off, or
  their pod is off the floor's storage, e.g. carried away by a dig):
  ``pending_blocked_share`` of the pending ones, ``blocked_of_outstanding``
  of all outstanding ones (the dispatcher starts every unblocked pending
  request while a robot is idle, so with idle robots the first is 1 by
  construction); plans waiting for crew, robots per state, robots queued at
  segment mouths and stations;
- measures over the interval since the previous sample (differences of the
  run's cumulative counters, so any interval works): throughput, direct-lift
  share, digs and slides per buried-target plan and per retrieval started,
  shuffled put-aways, robot-time shares per state, lane occupancy, crossing
  waits, station utilisation, fill of the queue limit, dispatch wait;
- the cumulative counters themselves (keys ``cum_*``), from which
  :func:`interval_measures` derives the measures over any span between two
  samples (the regime report's hourly rows).

Ratios with nothing to divide (no retrieval started, no request pending)
are NaN.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from fc_digout.plan import FREE
from fc_sim_node.fleet import NOT_STORED, STATE_NAMES

if TYPE_CHECKING:
    from fc_sim_node.floor import Floor
    from fc_sim_node.simulation import Simulation
    from fc_sim_node.storage import Storage

SAMPLER_VERSION = 2
"""Bumped when a sample's keys or their meaning change (saved runs are then rerun).
2: a pod on its way in blocks a request only where the dispatcher says so
(``block_conflicts`` block, or a plan waiting for that pod's cells)."""

CUM = "cum_"
nan = math.nan


def storage_counts(storage: Storage, floor: Floor) -> dict[str, int]:
    """Free edge cells, free inner cells and reserved cells (promised to a pod on its way: its cell and walk,
    or a shuffle's line, whose pods are still in place), floor totals."""
    bnd = floor.boundary
    edge = inner = 0
    for occ in storage.occ:
        for k, p in enumerate(occ):
            if p == FREE:
                if bnd[k]:
                    edge += 1
                else:
                    inner += 1
    return {"free_edge_cells": edge, "free_inner_cells": inner,
            "reserved_cells": sum(len(res) for res in storage.reserved)}


def _div(a: float, b: float) -> float:
    return a / b if b else nan


def cumulative(sim: Simulation) -> dict[str, float]:
    """The run's cumulative counters and integrals up to now (read, not advanced)."""
    m, fleet, st, now = sim.metrics, sim.fleet, sim.stations, sim.now
    lane_area, online_area, outstanding_area = m.areas_now()
    regime = m.regime_totals()
    times = list(fleet.state_time)
    for r in range(fleet.n):
        times[fleet.state[r]] += now - fleet.since[r]
    out: dict[str, float] = {
        "t_s": now, "completed": m.completed, "retrieval_s": m.sum_retrieval_s,
        "plans_started": m.plans_started, "direct_lifts": m.direct_lifts, "planner_calls": m.planner_calls,
        "planner_failures": sum(m.planner_failures.values()), "digs": m.digs, "slides": m.slides,
        "shuffled_putaways": m.shuffled_putaways, "putaway_slides": m.putaway_slides,
        "deadlock_recoveries": m.deadlock_recoveries, "retargeted": m.retargeted,
        "lane_area": lane_area, "online_area": online_area, "outstanding_area": outstanding_area,
        "busy_s": sum(st.busy_so_far_s(s, now) for s in range(len(st.online))),
        "dispatch_wait_s": regime.dispatch_wait_s, "dispatches": regime.dispatches,
        "crossing_wait_s": regime.crossing_wait_s, "crossing_waits": regime.crossing_waits,
    }
    for name, t in zip(STATE_NAMES, times):
        out[f"state_s_{name}"] = t
    return out


def interval_measures(a: dict[str, Any], b: dict[str, Any], lane_capacity: int, queue_limit: int) -> dict[str, float]:
    """The measures over the span between two samples ``a`` and ``b`` (dicts
    holding the ``cum_*`` keys of :func:`cumulative`, e.g. two samples)."""

    def d(key: str) -> float:
        return float(b[CUM + key]) - float(a[CUM + key])

    span = d("t_s")
    plans, direct = d("plans_started"), d("direct_lifts")
    buried = plans - direct
    robot_s = sum(d(f"state_s_{name}") for name in STATE_NAMES)
    out = {
        "t0_s": float(a[CUM + "t_s"]),
        "throughput_per_h": _div(d("completed") * 3600.0, span),
        "retrieval_time_s": _div(d("retrieval_s"), d("completed")),
        "retrievals_started": plans,
        "direct_lift_share": _div(direct, plans),
        "planner_calls": d("planner_calls"),
        "planner_failures": d("planner_failures"),
        "digs_per_plan": _div(d("digs"), buried),        # per buried-target plan
        "slides_per_plan": _div(d("slides"), buried),
        "digs_per_retrieval": _div(d("digs"), plans),    # per retrieval started
        "slides_per_retrieval": _div(d("slides"), plans),
        "shuffled_putaways_per_h": _div(d("shuffled_putaways") * 3600.0, span),
        "putaway_slides_per_h": _div(d("putaway_slides") * 3600.0, span),
        "deadlock_recoveries_per_h": _div(d("deadlock_recoveries") * 3600.0, span),
        "lane_occupancy": _div(d("lane_area"), lane_capacity * span),
        "crossing_wait_robots": _div(d("crossing_wait_s"), span),   # robot-s waited per s
        "crossing_waits_per_min": _div(d("crossing_waits") * 60.0, span),
        "station_utilisation": min(1.0, _div(d("busy_s"), d("online_area"))) if d("online_area") else 0.0,
        "queue_fill": _div(d("outstanding_area"), queue_limit * d("online_area")),
        "dispatch_wait_s": _div(d("dispatch_wait_s"), d("dispatches")),
    }
    for name in STATE_NAMES:
        out[f"share_{name}"] = _div(d(f"state_s_{name}"), robot_s)
    out["idle_share"] = out["share_idle"]
    return out


def instant(sim: Simulation) -> dict[str, float]:
    """The floor now: storage, pending targets and why they wait, robots, queues."""
    f, st, stations, fleet, now = sim.floor, sim.storage, sim.stations, sim.fleet, sim.now
    out: dict[str, float] = dict(storage_counts(st, f))
    depths = [0, 0, 0]
    depth_sum = 0
    blocked = {"not_stored": 0, "locked": 0, "inbound": 0, "retry": 0}
    for req in stations.pending:
        b = st.pod_block[req.pod]
        if b == NOT_STORED:
            blocked["not_stored"] += 1
            continue
        dep = f.depth[st.pod_cell[req.pod]]
        depth_sum += dep
        depths[min(dep, 2)] += 1
        why = sim.digouts.held(req, now)   # the dispatcher's own rule
        if why is not None:
            blocked[why] += 1
    pending = len(stations.pending)
    stored = sum(depths)
    n_blocked = sum(blocked.values())
    out.update({
        "pending": pending, "pending_stored": stored,
        "target_depth_mean": _div(depth_sum, stored),
        "target_depth0_share": _div(depths[0], stored), "target_depth1_share": _div(depths[1], stored),
        "target_depth2plus_share": _div(depths[2], stored),
        "pending_blocked": n_blocked, "pending_blocked_share": _div(n_blocked, pending),
        "blocked_of_outstanding": _div(n_blocked, stations.outstanding_total),
        **{f"blocked_{k}": v for k, v in blocked.items()},
        "plans_running": len(sim.digouts.runs), "plans_waiting_for_crew": len(sim.digouts.crew_waiters),
        "idle_robots": fleet.idle_count,
        "outstanding": stations.outstanding_total, "queue_limit": stations.queue_limit,
        "stations_online": sum(stations.online),
        "robots_waiting_at_crossings": sim.metrics.crossing_waiting,
        "robots_waiting_at_stations": sum(len(space.waiters) for space in stations.space),
        "putaways_waiting_for_cell": len(st.waiting),
    })
    for name, count in zip(STATE_NAMES, fleet.state_counts):
        out[f"robots_{name}"] = count
    return out


class RegimeSampler:
    """Samples one simulation; each :meth:`sample` measures the interval since
    the previous one (the first, since the sampler was made)."""

    def __init__(self, sim: Simulation):
        self.sim = sim
        self._prev = {CUM + k: v for k, v in cumulative(sim).items()}

    def sample(self) -> dict[str, float]:
        """A flat dict: ``t_s``, ``t_h``, the state now, the interval's measures
        (from ``t0_s``), and the cumulative counters (``cum_*``)."""
        sim = self.sim
        cum = {CUM + k: v for k, v in cumulative(sim).items()}
        out: dict[str, float] = {"t_s": sim.now, "t_h": sim.now / 3600.0}
        out.update(instant(sim))
        out.update(interval_measures(self._prev, cum, sim.floor.lane_capacity, sim.stations.queue_limit))
        out.update(cum)
        self._prev = cum
        return out
