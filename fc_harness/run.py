"""``fc-run``: run the whole graph once, launch-free, and keep the evidence.

Starts the recorder, ``planner_node``, ``fc_sim_node`` and ``esc_tuner_node``
as separate processes on a DDS domain of their own, runs the simulator for
the requested sim hours (lockstep, as fast as possible, unless ``--rtf`` is
given), shows progress, then writes into ``--out``:

- ``bag/``: rosbag2 directory (``metadata.yaml`` + ``.mcap``) of every topic;
- ``summary.json``: config, throughput per window, parameter trajectories, totals;
- ``throughput.png``, ``parameters.png``;
- ``logs/<node>.log``.

Exits 1 with a message naming the node when a node dies, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from fc_harness.graph import Graph, NodeDied, NodeProcess, isolated_env
from fc_ros.time import to_s

TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "/rosout": "rcl_interfaces/msg/Log",
    "/throughput": "msgs_schema/msg/Throughput",
    "/station_status": "msgs_schema/msg/StationStatus",
    "/esc/state": "msgs_schema/msg/EscState",
    "/sim_summary": "std_msgs/msg/String",
    "/floor_markers": "visualization_msgs/msg/MarkerArray",
}


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="fc-run", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/demo"), help="run directory")
    ap.add_argument("--force", action="store_true", help="replace an existing run directory")
    ap.add_argument("--policy", choices=("esc", "fixed"), default="esc")
    ap.add_argument("--map", default="MAP1", help="MAP1, MAP2, MAP1_N1 or a map YAML path")
    ap.add_argument("--robots", type=int, default=300)
    ap.add_argument("--hours", type=float, default=4.0, help="sim hours")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rho", type=float, default=2.0, help="initial queue scale")
    ap.add_argument("--gamma", type=float, default=None,
                    help="initial dig cost; default 0.4 of the map's gamma range (8 on the global [0, 20])")
    ap.add_argument("--tuned", default="gamma,rho", help="comma-separated parameters the tuner moves")
    ap.add_argument("--rtf", type=float, default=0.0,
                    help="real-time factor; 0 = as fast as possible, in lockstep with the tuner")
    ap.add_argument("--logout-fraction", type=float, default=0.0, help="RQ4: fraction of stations logging off")
    ap.add_argument("--logout-time-s", type=float, default=-1.0, help="RQ4: when; < 0 draws 150-250 min")
    ap.add_argument("--floor-view-s", type=float, default=120.0,
                    help="sim seconds between /floor_markers (Foxglove floor view); 0 = off")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: random 1-200)")
    ap.add_argument("--esc", action="append", default=[], metavar="NAME=VALUE",
                    help="extra esc_tuner_node parameter, e.g. --esc gain=0.001 (repeatable)")
    ap.add_argument("--timeout-s", type=float, default=3600.0, help="wall-time limit of the run")
    args = ap.parse_args(argv)
    if args.hours <= 0 or args.robots <= 0:
        ap.error("--hours and --robots must be positive")
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    return args


def _esc_overrides(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep:
            raise SystemExit(f"fc-run: --esc takes NAME=VALUE, got {pair!r}")
        value = json.loads(text) if text not in ("true", "false") else text == "true"
        if name.endswith((".lower", ".upper", ".initial", ".omega")) and type(value) is int:
            value = float(value)  # declared as doubles: an integer would be refused at start-up
        out[name] = value
    return out


def map_ranges(map_name: str) -> dict[str, tuple[float, float]]:
    """The tuning ranges of the built-in parameters on ``map_name``: the map's
    ``tuning:`` section where given, the global defaults otherwise (also when
    the map does not load: the simulator then refuses it, naming the field)."""
    from esc_tuner_node.tuned import builtin_ranges
    from fc_sim_node.floor import FloorError, load_floor

    try:
        return builtin_ranges(load_floor(map_name).tuning_ranges)
    except FloorError:
        return builtin_ranges()


def build_graph(args: argparse.Namespace, out: Path) -> tuple[Graph, dict]:
    """The graph's nodes and the run's config. The tuner gets the map's tuning
    ranges as ``<name>.lower``/``.upper`` (``--esc`` overrides them). Raises
    ValueError when an initial value lies outside its tuned range."""
    from esc_tuner_node.tuned import BUILTIN, builtin_parameters, default_initial

    tuned = [t for t in args.tuned.split(",") if t]
    ranges = map_ranges(args.map)
    gamma0 = default_initial("gamma", ranges) if args.gamma is None else args.gamma
    esc_params = {"active": args.policy == "esc", "tuned": tuned, "state_file": str(out / "esc_state.json"),
                  "use_sim_time": True}
    initial = {"gamma": gamma0, "rho": args.rho}
    for name in tuned:
        if name in BUILTIN:
            esc_params[f"{name}.lower"], esc_params[f"{name}.upper"] = ranges[name]
        if name in initial:
            esc_params[f"{name}.initial"] = float(initial[name])
    esc_params.update(_esc_overrides(args.esc))
    builtin = [n for n in tuned if n in BUILTIN]
    try:  # what the tuner will check at start-up, said before anything starts
        builtin_parameters(builtin, {n: esc_params.get(f"{n}.initial") for n in builtin},
                           {n: (esc_params[f"{n}.lower"], esc_params[f"{n}.upper"]) for n in builtin})
    except ValueError as err:
        raise ValueError(f"{args.map}: {err}") from None
    sim_params = {
        "map": args.map, "robots": args.robots, "seed": args.seed, "duration_s": args.hours * 3600.0,
        "rho": args.rho, "real_time_factor": args.rtf, "lockstep": args.rtf == 0.0,
        "sync_period_s": float(esc_params.get("dt_s", 300.0)), "wait_for_subscribers": 3,
        "logout_fraction": args.logout_fraction, "logout_time_s": args.logout_time_s,
        "floor_view_period_s": args.floor_view_s,
    }
    nodes = [
        NodeProcess("recorder", "fc_bag.recorder",
                    extra_args=("--out", str(out / "bag"), "--use-sim-time", "--topics",
                                *(f"{name}:{t}" for name, t in TOPICS.items()))),
        NodeProcess("planner_node", "planner_node.node", {"gamma": gamma0}),
        NodeProcess("fc_sim_node", "fc_sim_node.node", sim_params),
        NodeProcess("esc_tuner_node", "esc_tuner_node.node", esc_params),
    ]
    config = {"policy": args.policy, "map": args.map, "robots": args.robots, "hours": args.hours,
              "seed": args.seed, "rho0": args.rho, "gamma0": gamma0, "tuned": tuned, "rtf": args.rtf,
              "logout_fraction": args.logout_fraction, "esc": esc_params, "sim": sim_params,
              "warmup_s": float(esc_params.get("warmup_s", 600.0))}
    return Graph(nodes, isolated_env(args.domain_id), out / "logs"), config


class Progress:
    """Listens to /throughput and /esc/state and prints a line now and then."""

    def __init__(self, node, total_s: float):
        from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
        from msgs_schema.msg import EscState, Throughput

        self.total_s = total_s
        self.t_s = 0.0
        self.rate = float("nan")
        self.params: dict[str, float] = {}
        self._printed_wall_s = 0.0
        self._printed_t_s = -1.0
        node.create_subscription(Throughput, "/throughput", self._on_window, THROUGHPUT_QOS)
        node.create_subscription(EscState, "/esc/state", self._on_state, LATCHED_QOS)

    def _on_window(self, msg) -> None:
        self.t_s = to_s(msg.window_end)
        self.rate = msg.rate_per_hour

    def _on_state(self, msg) -> None:
        self.params = {p.name: p.applied_raw for p in msg.parameters}

    def show(self, wall_s: float, force: bool = False) -> None:
        if self._printed_t_s == self.t_s or (not force and wall_s - self._printed_wall_s < 5.0):
            return
        self._printed_wall_s, self._printed_t_s = wall_s, self.t_s
        pct = 100.0 * self.t_s / self.total_s
        params = " ".join(f"{k}={v:.2f}" for k, v in self.params.items())
        print(f"[{pct:5.1f}%] sim {self.t_s / 3600:5.2f}/{self.total_s / 3600:.2f} h  "
              f"throughput {self.rate:7.1f}/h  {params}  wall {wall_s:5.1f} s", flush=True)


def run_graph(graph: Graph, total_s: float, timeout_s: float) -> float:
    """Start the graph, follow it until the simulator ends, stop it. Returns wall seconds."""
    import os

    import rclpy
    from rclpy.context import Context

    os.environ.update({k: graph.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("fc_run_progress", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    progress = Progress(node, total_s)
    t0 = time.monotonic()
    try:
        graph.start()
        while graph.nodes[2].returncode() is None:
            graph.check()
            executor.spin_once(timeout_sec=0.1)
            progress.show(time.monotonic() - t0)
            if time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f"the run took longer than {timeout_s:g} s wall time")
        graph.check(finished={"fc_sim_node"})
        progress.show(time.monotonic() - t0, force=True)
    finally:
        codes = graph.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    if codes.get("recorder") not in (0, None):
        raise NodeDied(graph.nodes[0])
    return time.monotonic() - t0


def main(argv=None) -> int:
    args = parse_args(argv)
    out: Path = args.out
    try:
        graph, config = build_graph(args, out)
    except ValueError as err:
        print(f"fc-run: error: {err}", file=sys.stderr)
        return 2
    if out.exists() and any(out.iterdir()):
        if not args.force:
            print(f"fc-run: {out} exists and is not empty (use --force to replace it)", file=sys.stderr)
            return 2
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"fc-run: {args.policy} policy on {args.map} with {args.robots} robots for {args.hours:g} sim h "
          f"(ROS_DOMAIN_ID={graph.env['ROS_DOMAIN_ID']}); logs in {out / 'logs'}", flush=True)
    t0 = time.monotonic()
    try:
        wall_s = run_graph(graph, args.hours * 3600.0, args.timeout_s)
    except (NodeDied, TimeoutError, KeyboardInterrupt) as err:
        reason = str(err).splitlines()[0] if str(err) else "interrupted"
        print(f"fc-run: error: {err}" if isinstance(err, NodeDied) else f"fc-run: stopped: {reason}",
              file=sys.stderr)
        config.update(wall_s=time.monotonic() - t0, incomplete=reason)
        try:
            write_results(out, config)
            print(f"fc-run: partial results of the run so far in {out}", file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - the run already failed; say why nothing was kept
            print(f"fc-run: no partial results: {exc}", file=sys.stderr)
        return 1
    config["wall_s"] = wall_s
    summary, plots = write_results(out, config)
    t = summary["totals"]
    rate = t["rate_per_hour_after_warmup"]
    print(f"fc-run: done in {wall_s:.1f} s wall: {t['completed']} retrievals in {t['sim_hours']:.2f} sim h"
          + (f", {rate:.1f}/h after warm-up" if rate is not None else ""), flush=True)
    print(f"fc-run: wrote {out / 'bag'}, {out / 'summary.json'}, " + ", ".join(str(p) for p in plots))
    return 0


def write_results(out: Path, config: dict) -> tuple[dict, list[Path]]:
    """summary.json and the plots, from the run's bag."""
    from fc_harness.plots import plot_run
    from fc_harness.summary import build_summary, write_summary

    config["ranges"] = _ranges(config)
    summary = build_summary(out / "bag", config)
    write_summary(summary, out / "summary.json")
    return summary, plot_run(summary, out)


def _ranges(config: dict) -> dict[str, list[float]]:
    """[lower, upper] of each tuned parameter, as the tuner was configured."""
    from esc_tuner_node.tuned import BUILTIN

    esc = config["esc"]
    return {name: [esc.get(f"{name}.lower", BUILTIN[name].lower if name in BUILTIN else 0.0),
                   esc.get(f"{name}.upper", BUILTIN[name].upper if name in BUILTIN else 1.0)]
            for name in config["tuned"]}


if __name__ == "__main__":
    sys.exit(main())
