"""Golden traces: the simulator's full ordered event log on tiny floors.

Each case runs a small floor with the test-local greedy planner and compares
every event processed (time, kind, arguments), the windows and the summary
with ``data/sim_golden.json.gz``. Four cases run the default model; the
``edge_`` cases run them with the storage model before put-away by physics
(``putaway="edge"``, ``block_conflicts="block"``, ``initial_floor="random"``,
no aging),
and the ``legacy_`` cases with ``unladen_in_lanes`` and ``shuffle_helpers``
off as well. Their event logs equal those recorded before each set of
options existed, but for one change since: the first requests are
dispatched at t = 0, not at the first event. A refactoring must leave them
all equal; a deliberate model change rewrites the file
(``python tests/test_sim_golden.py --write``) and says why in its commit.
"""

from __future__ import annotations

import dataclasses
import functools
import gzip
import json
import pathlib
import sys

import pytest
from helpers.planners import failing_planner, greedy_plan
from helpers.sim import CASES

from fc_digout.plan import CostWeights
from fc_sim_node.floor import build_floor
from fc_sim_node.simulation import SimConfig, Simulation

GOLDEN = pathlib.Path(__file__).with_name("data") / "sim_golden.json.gz"





def run_case(name: str) -> dict:
    doc, fields, gamma, rho_at, end = CASES[name]
    trace: list = []
    planner = failing_planner() if gamma is None else functools.partial(greedy_plan,
                                                                         weights=CostWeights(gamma=gamma))
    sim = Simulation(build_floor(doc, "small.yaml"), SimConfig(**fields), planner,
                     trace=lambda t, kind, a, b: trace.append([t, kind.name.lower(), a, b]))
    windows = []
    for t_set, rho in sorted(rho_at.items()):
        windows += sim.run_until(t_set)
        sim.set_rho(rho)
    windows += sim.run_until(end)
    summary = sim.summary()
    summary.pop("planner_ms")  # wall time
    # JSON round trip: tuples become lists, as in the file.
    return json.loads(json.dumps({"trace": trace, "summary": summary,
                                  "windows": [dataclasses.asdict(w) for w in windows]}))


@pytest.fixture(scope="module")
def golden() -> dict:
    with gzip.open(GOLDEN, "rt", encoding="utf-8") as fh:
        return json.load(fh)


@pytest.mark.parametrize("name", sorted(CASES))
def test_event_log_windows_and_summary_match_the_golden_run(name, golden):
    got, want = run_case(name), golden[name]
    first = next((i for i, (g, w) in enumerate(zip(got["trace"], want["trace"])) if g != w),
                 min(len(got["trace"]), len(want["trace"])))
    assert len(got["trace"]) == len(want["trace"]) and first == len(want["trace"]), \
        f"event {first} differs: got {got['trace'][first:first + 3]}, want {want['trace'][first:first + 3]}"
    assert got["windows"] == want["windows"]
    assert got["summary"] == want["summary"]


def test_golden_cases_exercise_every_kind_of_event(golden):
    kinds = {e[1] for case in golden.values() for e in case["trace"]}
    assert kinds == {"seg_end", "step", "at_station", "pick_done", "stored", "wait_timeout", "window",
                     "scenario", "retry", "wake", "head"}
    assert golden["edge_dense_shuffled_putaway"]["summary"]["shuffled_putaways"] > 0
    assert golden["congested_deadlock_backoff"]["summary"]["deadlock_recoveries"] > 0
    assert golden["failing_planner"]["summary"]["planner_failures"].keys() >= {"EXCEPTION", "INVALID_PLAN", "NO_PLAN"}


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    with gzip.open(GOLDEN, "wt", encoding="utf-8") as fh:
        json.dump({name: run_case(name) for name in sorted(CASES)}, fh)
    print(f"wrote {GOLDEN}")
