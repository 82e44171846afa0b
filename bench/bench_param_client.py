"""The tuner's parameter setter against rclpy's AsyncParameterClient, in one
run: the service clients each makes for the tuner's two target nodes, and the
wall time from creating them to the first set answered by both (discovery
included). One JSON line.

    python bench/bench_param_client.py [--rounds 10]

Both are made on a fresh client node in turn, against the same two target
nodes spinning in another thread of the same process (so discovery is
intra-process: across processes both wait longer, the async client for six
services per node); ``setter_over_async`` is the ratio of the median times
(below 1: the setter is answered sooner).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from esc_tuner_node.esc import ParameterState
from esc_tuner_node.setter import ParameterSetter

TARGETS = ("bench_planner", "bench_sim")


def _state(node: str) -> ParameterState:
    return ParameterState(node=node, name="x", lower=0.0, upper=1.0, omega=0.001, theta_hat=0.5, dither=0.0,
                          amplitude=0.1, applied=0.5, applied_raw=0.5, high_passed=0.0, demodulated=0.0,
                          gradient=0.0)


def _timed(ctx, make_and_send) -> tuple[float, int]:
    """Seconds to both answers, and the service clients on the client node."""
    node = rclpy.create_node(f"bench_client_{time.monotonic_ns()}", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    done = threading.Event()
    t0 = time.monotonic()
    make_and_send(node, done)
    while not done.is_set():
        executor.spin_once(timeout_sec=0.01)
    elapsed = time.monotonic() - t0
    clients = sum(len(types) for _, types in node.get_client_names_and_types_by_node(node.get_name(), "/"))
    executor.shutdown()
    node.destroy_node()
    return elapsed, clients


def _setter(node, done) -> None:
    setter = ParameterSetter(node, TARGETS, lambda: 10.0, lambda results: done.set())
    setter.send([_state(t) for t in TARGETS])


def _async(node, done) -> None:
    answered = []

    def one(_future) -> None:
        answered.append(1)
        if len(answered) == len(TARGETS):
            done.set()

    for target in TARGETS:  # as a user of AsyncParameterClient would: wait for its services, then set
        client = AsyncParameterClient(node, target)
        while not client.services_are_ready():
            time.sleep(0.01)
        client.set_parameters([Parameter("x", value=0.5)], callback=one)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=10)
    a = ap.parse_args()
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    targets = [rclpy.create_node(t, context=ctx) for t in TARGETS]
    for t in targets:
        t.declare_parameter("x", 0.0)
    serving = SingleThreadedExecutor(context=ctx)
    for t in targets:
        serving.add_node(t)
    def serve() -> None:
        with contextlib.suppress(ExternalShutdownException):
            serving.spin()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    times: dict[str, list[float]] = {"setter": [], "async": []}
    clients = {}
    for _ in range(a.rounds):  # in turn, so that load affects both alike
        for name, fn in (("setter", _setter), ("async", _async)):
            elapsed, clients[name] = _timed(ctx, fn)
            times[name].append(elapsed)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(json.dumps({"bench": "param_client", "rounds": a.rounds, "targets": len(TARGETS),
                      "service_clients_setter": clients["setter"], "service_clients_async": clients["async"],
                      "median_s_setter": round(med["setter"], 4), "median_s_async": round(med["async"], 4),
                      "setter_over_async": round(med["setter"] / med["async"], 3)}))
    rclpy.shutdown(context=ctx)  # wakes the serving thread's spin, which then returns
    thread.join(timeout=5.0)
    serving.shutdown()


if __name__ == "__main__":
    main()
