"""The multi-robot model (``max_lifted >= 2``) against one pod in the air:
plan cost and planning time on the floor's block states, and throughput.

    python bench/bench_multilift.py [--maps MAP1,MAP2] [--samples 200] [--dense 6:5:40]
                                    [--gammas 0.5,3,5.5] [--lifted 2,3] [--beta 1]
                                    [--floor MAP1:300:4,MAP2:1600:2] [--seeds 2]

Blocks: for each map, its simulator (default fleet, rho 2, gamma 3, seed 1)
runs in process until ``--samples`` digout requests are kept (every 5th
after 10 sim minutes, ``fc_harness.tuning_ranges.record``); each is planned
with ``max_lifted`` 1 and each ``--lifted`` value, at each gamma (alpha 1,
beta ``--beta``, default 1 as on the floor; default budgets). One JSON line per (map, gamma, max_lifted):
``beats`` (requests the model plans strictly cheaper), ``saving_mean_pct``
(mean cost saving over all requests) and ``saving_max_pct``, the statuses,
``robots_max`` (most pods lifted at once in a plan), and the planning
times of both calls (``one_*_ms``, ``multi_*_ms``: median, p99; the multi
call includes the one-lifted search it starts from).

``--dense side:free:n`` adds ``n`` random square blocks with ``free``
free cells and the target at a random depth
(``planner_node.spectrum.dense_blocks``, seed 1): harder than the maps'.

Floor: for each ``map:robots:hours`` case and seed, a fixed-policy run
(rho 2, gamma 3) with ``max_lifted`` 1 and with the first ``--lifted``
value, both in this process, one after the other; one JSON line per pair
with the throughput after warm-up of each, their ratio, and wall times.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from fc_digout.plan import CostWeights, PlanStatus
from fc_harness.inprocess import RunSpec, run
from fc_harness.tuning_ranges import OperatingPoint, record
from fc_sim_node.floor import load_floor
from planner_node.search import plan_digout
from planner_node.spectrum import dense_blocks

GAMMA = 3.0  # mid of MAP1's and MAP2's gamma range [0.5, 5.5]


def _quantile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def _timed(request, weights, max_lifted):
    t0 = time.perf_counter()
    plan = plan_digout(request, weights, max_lifted=max_lifted)
    return plan, (time.perf_counter() - t0) * 1e3


def block_case(name: str, requests, gamma: float, max_lifted: int, beta: float = 1.0) -> dict:
    weights = CostWeights(1.0, beta, gamma)
    one_ms, multi_ms, savings, statuses, robots = [], [], [], {}, []
    for request in requests:
        one, t_one = _timed(request, weights, 1)
        multi, t_multi = _timed(request, weights, max_lifted)
        if PlanStatus.BAD_REQUEST in (one.status, multi.status):
            raise SystemExit(f"bench_multilift: a recorded request was refused: {one.reason or multi.reason}")
        one_ms.append(t_one)
        multi_ms.append(t_multi)
        savings.append(100.0 * (one.cost - multi.cost) / one.cost if one.cost > 0 else 0.0)
        statuses[multi.status.name] = statuses.get(multi.status.name, 0) + 1
        robots.append(multi.most_lifted())
    return {
        "blocks": name, "beta": beta, "gamma": gamma, "max_lifted": max_lifted, "n": len(requests),
        "beats": sum(s > 1e-9 for s in savings), "saving_mean_pct": round(statistics.fmean(savings), 3),
        "saving_max_pct": round(max(savings), 2), "statuses": statuses, "robots_max": max(robots),
        "one_median_ms": round(statistics.median(one_ms), 3), "one_p99_ms": round(_quantile(one_ms, 0.99), 2),
        "multi_median_ms": round(statistics.median(multi_ms), 3),
        "multi_p99_ms": round(_quantile(multi_ms, 0.99), 2),
    }


def floor_case(case: str, seed: int, max_lifted: int) -> dict:
    name, robots, hours = case.split(":")
    row: dict = {"floor": name, "robots": int(robots), "hours": float(hours), "seed": seed, "gamma": GAMMA,
                 "max_lifted": max_lifted}
    for k in (1, max_lifted):
        spec = RunSpec(map=name, robots=int(robots), hours=float(hours), seed=seed, rho0=2.0, gamma0=GAMMA,
                       policy="fixed", planner={"max_lifted": k})
        t0 = time.perf_counter()
        totals = run(spec)["totals"]
        row[f"rate_{k}"] = totals["rate_per_hour_after_warmup"]
        row[f"wall_{k}_s"] = round(time.perf_counter() - t0, 1)
    row["rate_ratio"] = round(row[f"rate_{max_lifted}"] / row["rate_1"], 4)
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--maps", default="MAP1,MAP2")
    ap.add_argument("--dense", default="6:5:40", help="side:free cells:n random dense blocks ('' for none)")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--gammas", default="0.5,3,5.5")
    ap.add_argument("--lifted", default="2,3", help="max_lifted values compared with 1")
    ap.add_argument("--floor", default="MAP1:300:4,MAP2:1600:2", help="map:robots:hours,... ('' for none)")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--beta", type=float, default=1.0, help="lift weight of the block cases (alpha is 1)")
    args = ap.parse_args(argv)
    lifted = [int(k) for k in args.lifted.split(",")]
    for name in filter(None, args.maps.split(",")):
        floor = load_floor(name)
        requests, _ = record(floor, floor.default_robots, OperatingPoint(rho=2.0, gamma=GAMMA, seed=1),
                             samples=args.samples)
        for gamma in (float(g) for g in args.gammas.split(",")):
            for k in lifted:
                print(json.dumps(block_case(name, requests, gamma, k, args.beta)), flush=True)
    if args.dense:
        side, free, n = (int(x) for x in args.dense.split(":"))
        requests = dense_blocks(n, side, free, seed=1)
        for gamma in (float(g) for g in args.gammas.split(",")):
            for k in lifted:
                print(json.dumps(block_case(f"dense {side}x{side}, {free} free", requests, gamma, k, args.beta)),
                      flush=True)
    for case in filter(None, args.floor.split(",")):
        for seed in range(1, args.seeds + 1):
            print(json.dumps(floor_case(case, seed, lifted[0])), flush=True)


if __name__ == "__main__":
    main()
