"""Planner latency and plan-quality bench: one JSON line per (gamma) case on random dense blocks.

    python bench/bench_planner.py [--n 200] [--rows 8 --cols 8 --density 0.9] [--seed 1]
                                  [--time-budget S] [--max-expansions N] [--latency-ms 40] [--ros]
                                  [--before OLD_SEARCH_PY] [--optimum-expansions N]
                                  [--maps MAP1,MAP2 [--map-samples 200]]

Each line: gamma, n plans, median/p90/p99/max planning ms, median/max nodes
expanded, nodes expanded per second of planning (``expansions_per_s``),
statuses, and for the plans a budget stopped (``stopped``) the mean and max
of their proven bound ``cost / lower bound`` (``bound_ratio_*``).
Targets on one core: median <= 2 ms, p99 <= 50 ms (``meets_targets``); the
service adds <= 1 ms at the median.

Every case runs under two budget profiles, in the same run: ``"profile":
"default"`` with ``--max-expansions`` / ``--time-budget`` (plan_digout's
defaults unless given: the expansion budget binds, so plans do not depend
on the machine), then ``"profile": "latency"``, the same expansion budget
with a time budget of ``--latency-ms`` (40; 0 skips it), the setting for a
live floor that must be answered within 50 ms (plans the time budget stops
depend on the machine load).

``--optimum-expansions N`` also plans every request some version stopped
early again with N expansions (and no time limit to speak of) and adds
``over_optimum_mean`` / ``over_optimum_max``: cost over the optimum of the
stopped plans, ``over_optimum_n``: how many of them cost more than it
(``optimum_unknown`` counts those whose optimum N expansions did not
prove). ``--before PATH`` loads an older ``search.py`` and prints its lines
too (``"version": "before"``), planned in the same run, just before the
current version's (``"version": "after"``).

``--ros`` starts ``python -m planner_node.node`` (same budgets, its own DDS
domain, loopback discovery), sends the same requests to ``/plan_digout`` and
times each call round trip; each line then also has ``inproc_median_ms``
(the same requests planned in process in this run, just before),
``overhead_median_ms`` (service median minus in-process median),
``node_planning_median_ms`` (the planning time the node reports) and
``paired_overhead_median_ms`` (median of round trip minus the node's own
planning time, request by request). Exit code 1 when the node does not
come up.

``--maps`` also benches block states the maps produce: for each map, its
simulator (default fleet, rho 2, the mid gamma, seed ``--seed``) runs in
process until ``--map-samples`` digout requests are kept (every 5th after
10 sim minutes, ``fc_harness.tuning_ranges.record``), and the same cases
run on them; their lines carry ``"blocks": MAP`` and the block sizes
instead of ``rows``/``cols``/``density``."""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import random
import subprocess
import sys
import time
from collections import Counter
from dataclasses import replace

from fc_digout.plan import FREE, CostWeights, DigoutRequest, Plan, PlanStatus
from planner_node.search import MAX_EXPANSIONS, TIME_BUDGET_S, plan_digout, plan_with_bound

GAMMAS = {"low": 0.5, "mid": 4.0, "high": 20.0}
TARGETS_MS = {"median_ms": 2.0, "p99_ms": 50.0}
LATENCY_MS = 40.0
SERVICE = "/plan_digout"


def random_requests(n: int, rows: int, cols: int, density: float, seed: int) -> list[DigoutRequest]:
    """``n`` blocks with every edge cell a boundary cell, ``round(density *
    cells)`` pods (ids 0..), and a target whose depth (distance to the edge)
    is drawn uniformly from the depths the block has."""
    rng = random.Random(seed)
    cells = rows * cols
    depth = [min(r, c, rows - 1 - r, cols - 1 - c) for r in range(rows) for c in range(cols)]
    by_depth: dict[int, list[int]] = {}
    for cell, d in enumerate(depth):
        by_depth.setdefault(d, []).append(cell)
    n_pods = max(1, round(density * cells))
    requests = []
    for _ in range(n):
        target = rng.choice(by_depth[rng.choice(sorted(by_depth))])
        others = rng.sample([c for c in range(cells) if c != target], n_pods - 1)
        occupancy = [FREE] * cells
        for pod, cell in enumerate([target] + others):
            occupancy[cell] = pod
        requests.append(DigoutRequest(rows, cols, tuple(occupancy), 0))
    return requests


def _quantile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank quantile of a sorted list."""
    return sorted_values[max(1, math.ceil(len(sorted_values) * q)) - 1]


def summarise(times_ms: list[float], nodes: list[int]) -> dict:
    """Median, p90, p99 and max of planning times (ms), median and max of
    nodes expanded, and the number of plans."""
    t, k = sorted(times_ms), sorted(nodes)
    return {
        "n": len(t),
        "median_ms": round(_quantile(t, 0.5), 3),
        "p90_ms": round(_quantile(t, 0.9), 3),
        "p99_ms": round(_quantile(t, 0.99), 3),
        "max_ms": round(t[-1], 3),
        "median_nodes": _quantile(k, 0.5),
        "max_nodes": k[-1],
        "expansions_per_s": round(sum(k) / max(sum(t), 1e-9) * 1e3),
    }


def run_case(requests: list[DigoutRequest], weights: CostWeights, planner=plan_with_bound,
             **budgets) -> tuple[dict, list[tuple[Plan, float]]]:
    """Plan every request in process with ``planner`` (``plan_with_bound``'s
    signature; ``budgets`` go to it); wall time per call as seen by the
    caller. The summary and each ``(plan, lower bound)``."""
    times, nodes, statuses, results = [], [], Counter(), []
    for request in requests:
        started = time.perf_counter()
        plan, lower = planner(request, weights, **budgets)
        times.append((time.perf_counter() - started) * 1e3)
        nodes.append(plan.nodes_expanded)
        statuses[plan.status.name] += 1
        results.append((plan, lower))
    return {**summarise(times, nodes), "statuses": dict(statuses)}, results


def load_planner(path: str):
    """``plan_with_bound``-like planner from an older ``search.py`` at
    ``path``: its own ``plan_with_bound`` if it has one, else its
    ``plan_digout`` with a NaN bound."""
    spec = importlib.util.spec_from_file_location("bench_search_before", path)
    if spec is None or spec.loader is None:
        raise RuntimeError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    if hasattr(module, "plan_with_bound"):
        return module.plan_with_bound
    return lambda request, weights, **budgets: (module.plan_digout(request, weights, **budgets), math.nan)


def optima(requests: list[DigoutRequest], weights: CostWeights, indices: set[int],
           max_expansions: int) -> dict[int, float | None]:
    """Optimum cost of the requests at ``indices`` (None when
    ``max_expansions`` expansions do not prove it)."""
    out: dict[int, float | None] = {}
    for i in sorted(indices):
        plan = plan_digout(requests[i], weights, max_expansions=max_expansions, time_budget_s=1e6)
        out[i] = plan.cost if plan.status == PlanStatus.OK else None
    return out


def quality(results: list[tuple[Plan, float]], optimum: dict[int, float | None]) -> dict:
    """Plan quality of the stopped plans: how many, their proven bound
    ratios (cost / lower bound), and cost over the optimum where known."""
    stopped = [i for i, (plan, _) in enumerate(results) if plan.status != PlanStatus.OK]
    line: dict = {"stopped": len(stopped)}
    bounds = [results[i][0].cost / results[i][1] for i in stopped if results[i][1] > 0]
    if bounds:
        line.update(bound_ratio_mean=round(sum(bounds) / len(bounds), 3), bound_ratio_max=round(max(bounds), 3))
    over = [results[i][0].cost / optimum[i] for i in stopped if optimum.get(i)]
    if over:
        line.update(over_optimum_mean=round(sum(over) / len(over), 3), over_optimum_max=round(max(over), 3),
                    over_optimum_n=sum(1 for ratio in over if ratio > 1 + 1e-9))
    if optimum:
        line["optimum_unknown"] = sum(1 for i in stopped if i in optimum and optimum[i] is None)
    return line


class RosPlanner:
    """A planner node in a subprocess and a client to it (context manager).

    Starts ``python -m planner_node.node`` with the given budgets as ROS
    parameters, in a random ROS domain (1..200) with loopback discovery so it
    never meets other runs (both variables are also set in this process, for
    the client), and waits up to ``timeout_s`` for the service. Raises
    RuntimeError when the service does not appear or the node dies during a
    call; the node process is stopped (SIGTERM, then SIGKILL) on exit.
    """

    def __init__(self, max_expansions: int, time_budget_s: float, timeout_s: float = 20.0):
        self._args = ["--ros-args", "-p", f"max_expansions:={max_expansions}",
                      "-p", f"time_budget_ms:={time_budget_s * 1e3!r}"]
        self._timeout_s = timeout_s

    def __enter__(self) -> RosPlanner:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from msgs_schema.srv import PlanDigout

        env = {**os.environ, "ROS_DOMAIN_ID": str(random.SystemRandom().randint(1, 200)),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
        self._proc = subprocess.Popen([sys.executable, "-P", "-m", "planner_node.node", *self._args],
                                      env=env, stdout=subprocess.DEVNULL)
        self._context = Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node("bench_planner_client", context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._client = self._node.create_client(PlanDigout, SERVICE)
        deadline = time.monotonic() + self._timeout_s
        while not self._client.wait_for_service(timeout_sec=0.1):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__(None, None, None)
                raise RuntimeError(f"planner node did not offer {SERVICE} "
                                   f"(exit code {self._proc.poll()})")
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.try_shutdown(context=self._context)
        self._proc.terminate()
        try:
            self._proc.wait(10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()

    def plan(self, request: DigoutRequest):
        """Call the service once; the Plan and the round-trip wall time (ms)."""
        from fc_digout.messages import plan_from_response, request_to_msg

        msg = request_to_msg(request)
        started = time.perf_counter()
        fut = self._client.call_async(msg)
        while not fut.done():
            self._executor.spin_once(timeout_sec=0.01)
            if self._proc.poll() is not None:
                raise RuntimeError(f"planner node exited (code {self._proc.returncode}) during a call")
        elapsed_ms = (time.perf_counter() - started) * 1e3
        return plan_from_response(fut.result()), elapsed_ms


def run_case_ros(planner: RosPlanner, requests: list[DigoutRequest]) -> dict:
    """Like :func:`run_case`, through the service (request weights set), plus
    ``node_planning_median_ms`` (the planning time the node reports) and
    ``paired_overhead_median_ms``: the median over requests of the round trip
    minus the node's planning time for that request."""
    times, nodes, statuses, planning, overheads = [], [], Counter(), [], []
    for request in requests:
        plan, elapsed_ms = planner.plan(request)
        times.append(elapsed_ms)
        planning.append(plan.planning_time_ms)
        overheads.append(elapsed_ms - plan.planning_time_ms)
        nodes.append(plan.nodes_expanded)
        statuses[plan.status.name] += 1
    return {**summarise(times, nodes), "statuses": dict(statuses),
            "node_planning_median_ms": round(_quantile(sorted(planning), 0.5), 3),
            "paired_overhead_median_ms": round(_quantile(sorted(overheads), 0.5), 3)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200, help="plans per case")
    parser.add_argument("--rows", type=int, default=8)
    parser.add_argument("--cols", type=int, default=8)
    parser.add_argument("--density", type=float, default=0.9)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--time-budget", type=float, default=TIME_BUDGET_S,
                        help="seconds per plan")
    parser.add_argument("--max-expansions", type=int, default=MAX_EXPANSIONS)
    parser.add_argument("--latency-ms", type=float, default=LATENCY_MS,
                        help="time budget of the latency profile, ms (0: default profile only)")
    parser.add_argument("--ros", action="store_true", help="also plan through the ROS service")
    parser.add_argument("--before", metavar="SEARCH_PY", help="an older search.py to compare, same run")
    parser.add_argument("--optimum-expansions", type=int, default=0,
                        help="expansions to find the optimum of the stopped plans (0: skip)")
    parser.add_argument("--maps", default="", help="also bench block states of these maps, e.g. MAP1,MAP2")
    parser.add_argument("--map-samples", type=int, default=200, help="block states kept per map")
    args = parser.parse_args(argv)
    sets = [({"rows": args.rows, "cols": args.cols, "density": args.density},
             random_requests(args.n, args.rows, args.cols, args.density, args.seed))]
    sets += [map_requests(name, args.map_samples, args.seed) for name in args.maps.split(",") if name]
    budgets = {"default": {"time_budget_s": args.time_budget, "max_expansions": args.max_expansions}}
    if args.latency_ms > 0:
        budgets["latency"] = {"time_budget_s": args.latency_ms / 1e3, "max_expansions": args.max_expansions}
    versions = {"after": plan_with_bound}
    if args.before:
        versions = {"before": load_planner(args.before), **versions}
    if not args.ros:
        _run(args, sets, budgets, versions, None)
        return 0
    try:
        with RosPlanner(args.max_expansions, args.time_budget) as ros:
            _run(args, sets, budgets, versions, ros)
    except RuntimeError as err:
        print(f"bench_planner: {err}", file=sys.stderr)
        return 1
    return 0


def map_requests(name: str, samples: int, seed: int) -> tuple[dict, list[DigoutRequest]]:
    """``samples`` digout requests recorded on map ``name`` (see the module
    docstring) and the fields that describe them in the JSON lines."""
    from fc_harness.tuning_ranges import OperatingPoint, record
    from fc_sim_node.floor import load_floor

    floor = load_floor(name)
    requests, _ = record(floor, floor.default_robots, OperatingPoint(rho=2.0, gamma=GAMMAS["mid"], seed=seed),
                         samples=samples)
    sizes = sorted({f"{r.rows}x{r.cols}" for r in requests})
    return {"blocks": name, "sizes": sizes}, requests


def meets_targets(summary: dict) -> bool:
    """Whether a case's median and p99 are within :data:`TARGETS_MS`."""
    return all(summary[key] <= limit for key, limit in TARGETS_MS.items())


def _run(args, sets: list[tuple[dict, list[DigoutRequest]]], budgets: dict[str, dict], versions: dict,
         ros: RosPlanner | None) -> None:
    """Print one JSON line per request set, gamma case, profile and version:
    in process, then (with ``ros``, current version, default profile only)
    through the service, with the in-process median of the same run;
    quality figures as the module docstring says."""
    for fields, requests in sets:
        for label, gamma in GAMMAS.items():
            weights = CostWeights(1.0, 1.0, gamma)
            runs = {(profile, name): run_case(requests, weights, planner, **budget)
                    for profile, budget in budgets.items() for name, planner in versions.items()}
            stopped = {i for _, results in runs.values() for i, (plan, _) in enumerate(results)
                       if plan.status != PlanStatus.OK}
            optimum = optima(requests, weights, stopped, args.optimum_expansions) if args.optimum_expansions else {}
            head = {"case": label, "gamma": gamma}
            for (profile, name), (summary, results) in runs.items():
                line = {**head, "profile": profile, "version": name, **fields, **budgets[profile], **summary,
                        "meets_targets": meets_targets(summary), **quality(results, optimum)}
                print(json.dumps(line), flush=True)
            if ros is not None:
                line = {**head, "profile": "default", "version": "after", **fields, **budgets["default"],
                        "mode": "ros", **run_case_ros(ros, [replace(r, weights=weights) for r in requests]),
                        "inproc_median_ms": runs["default", "after"][0]["median_ms"]}
                line["overhead_median_ms"] = round(line["median_ms"] - line["inproc_median_ms"], 3)
                line["meets_targets"] = meets_targets(line)
                print(json.dumps(line), flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
