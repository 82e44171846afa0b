"""Simulator speed: one JSON line per case.

    python bench/bench_sim.py [--cases MAP1:300:8,MAP2:1600:8] [--gamma 8] [--rho 2] [--profile N] [--by-kind]

Each case ages its floor (``SimConfig.aging_s``, timed apart as
``aging_wall_s``), then runs ``hours`` of sim time with the in-process A*
planner (planner_node.search.plan_digout with its default budgets, under
which the expansion budget binds, so runs are deterministic). It prints
map, robots, sim_hours, aging_wall_s and, for the run after the aging,
wall_s, sim_s_per_wall_s, events, events_per_s, peak_mem_mb (ru_maxrss of
this process so far), planner_calls, planner_ms and completed.
``--profile N`` prints the top N functions by internal time of the last
case to stderr. ``--by-kind`` adds ``by_kind``: per event kind, its count
and the seconds its handlers took, the dispatcher's runs after events
(``dispatch``, planner calls inside it) and the planner itself
(``planner``, inside both), measured by wrapping them after the floor was
aged (the timers add about 0.3 us per event, so shares, not totals, are
the figure to read).
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import json
import pstats
import resource
import sys
import time

from fc_digout.plan import CostWeights
from fc_sim_node.events import EventKind
from fc_sim_node.floor import load_floor
from fc_sim_node.simulation import SimConfig, Simulation
from planner_node.search import plan_digout


def _timed(fn, slot: list):
    """``fn`` counting its calls and seconds into ``slot`` ([calls, seconds])."""
    clock = time.perf_counter

    def timed(*args):
        t = clock()
        try:
            return fn(*args)
        finally:
            slot[0] += 1
            slot[1] += clock() - t
    return timed


def _time_by_kind(sim: Simulation) -> dict[str, list]:
    """Wrap ``sim``'s event handlers, dispatcher and planner with timers; returns their slots."""
    slots: dict[str, list] = {k.name.lower(): [0, 0.0] for k in EventKind}
    for kind in EventKind:
        sim.events.wrap(kind, lambda handler, kind=kind: _timed(handler, slots[kind.name.lower()]))
    slots["dispatch"], slots["planner"] = [0, 0.0], [0, 0.0]
    sim.digouts = _TimedSettling(sim.digouts, slots["dispatch"])  # type: ignore[assignment]
    sim.digouts.planner = _timed(sim.digouts.planner, slots["planner"])
    return slots


class _TimedSettling:
    """The dispatcher as the event loop settles with it (``dirty``, ``dispatch``),
    its runs timed; anything else read through. (A compiled ``Digouts`` keeps
    its methods: the loop is handed this instead.)"""

    def __init__(self, digouts, slot: list):
        self.__dict__.update(_digouts=digouts, dispatch=_timed(digouts.dispatch, slot))

    @property
    def dirty(self) -> bool:
        return self._digouts.dirty

    def __getattr__(self, name):
        return getattr(self._digouts, name)

    def __setattr__(self, name, value):
        setattr(self._digouts, name, value)


def run_case(map_name: str, robots: int, hours: float, gamma: float, rho: float, seed: int = 1,
             by_kind: bool = False) -> dict:
    planner = functools.partial(plan_digout, weights=CostWeights(gamma=gamma))
    floor = load_floor(map_name)
    t0 = time.perf_counter()
    sim = Simulation(floor, SimConfig(robots=robots, seed=seed, rho=rho), planner)
    aged = time.perf_counter()
    slots = _time_by_kind(sim) if by_kind else None
    sim.run_until(hours * 3600.0)
    wall = time.perf_counter() - aged
    s = sim.summary()
    extra = {} if slots is None else {
        "by_kind": {k: {"n": n, "s": round(sec, 3)} for k, (n, sec) in slots.items() if n}}
    return {
        "map": map_name, "robots": robots, "sim_hours": hours, "aging_wall_s": round(aged - t0, 2),
        "wall_s": round(wall, 2),
        "sim_s_per_wall_s": round(hours * 3600.0 / wall, 1), "events": s["events"],
        "events_per_s": round(s["events"] / wall),
        "peak_mem_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "planner_calls": s["planner_calls"], "planner_ms": round(s["planner_ms"]), "completed": s["completed"],
        **extra,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="MAP1:300:8,MAP2:1600:8", help="map:robots:hours,...")
    ap.add_argument("--gamma", type=float, default=8.0)
    ap.add_argument("--rho", type=float, default=2.0)
    ap.add_argument("--profile", type=int, default=0, help="print the top N functions of the last case")
    ap.add_argument("--by-kind", action="store_true", help="time each event kind, the dispatcher and the planner")
    args = ap.parse_args(argv)
    cases = [c.split(":") for c in args.cases.split(",")]
    for i, (m, r, h) in enumerate(cases):
        if args.profile and i == len(cases) - 1:
            prof = cProfile.Profile()
            row = prof.runcall(run_case, m, int(r), float(h), args.gamma, args.rho, by_kind=args.by_kind)
            pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(args.profile)
        else:
            row = run_case(m, int(r), float(h), args.gamma, args.rho, by_kind=args.by_kind)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
