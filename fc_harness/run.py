"""``fc-run``: run the whole graph once, launch-free, and keep the evidence.

Starts the recorder, ``planner_node``, ``fc_sim_node`` and ``esc_tuner_node``
as separate processes on a DDS domain of their own, runs the simulator for
the requested sim hours (lockstep, as fast as possible, unless ``--rtf`` is
given), shows progress, then writes into ``--out``:

- ``bag/``: rosbag2 directory (``metadata.yaml`` + ``.mcap``) of every topic;
- ``summary.json``: config, throughput per window, parameter trajectories, totals;
- ``throughput.png``, ``parameters.png``;
- ``logs/<node>.log``.

Exits 0 when the simulator ran to the end; 1 with a message naming the node
when a node dies or stops early, or when the run was incomplete for another
reason (``summary.json`` then holds ``config.incomplete``); 2 on bad
arguments; 128 + N when stopped by signal N (SIGINT, SIGTERM, SIGHUP: every
node is stopped first, and partial results are kept).
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import os
import shutil
import signal
import sys
import time
import uuid
from importlib import resources
from pathlib import Path

from esc_tuner_node.tuned import DEFAULT_TUNED
from fc_bag.reader import BagError
from fc_harness.graph import PROFILE_ENVS, TRANSPORT_ENV, Graph, NodeDied, NodeProcess, Respawn, isolated_env
from fc_harness.weights import WEIGHTS, WEIGHTS_HELP
from fc_ros.time import to_s
from fc_sim_node.config import SimConfig
from fc_sim_node.floor import FloorError
from fc_tunables import TUNABLES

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


RESPAWNABLE = ("recorder", "planner_node", "fc_sim_node", "esc_tuner_node")
"""The graph's processes, by the names ``--respawn`` takes."""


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
    ap.add_argument("--tuned", default=",".join(DEFAULT_TUNED),
                    help=f"comma-separated parameters the tuner moves, of {', '.join(TUNABLES)}")
    ap.add_argument("--weights", choices=WEIGHTS, default=WEIGHTS[0],
                    help=WEIGHTS_HELP + "; set as planner_node's alpha and beta at start. The map's gamma range "
                         "is measured at count weights: with seconds give --gamma and --esc gamma.lower/upper "
                         "in seconds")
    ap.add_argument("--rtf", type=float, default=0.0,
                    help="real-time factor; 0 = as fast as possible, in lockstep with the tuner")
    ap.add_argument("--logout-fraction", type=float, default=0.0, help="RQ4: fraction of stations logging off")
    ap.add_argument("--logout-time-s", type=float, default=-1.0, help="RQ4: when; < 0 draws 150-250 min")
    ap.add_argument("--floor-view-s", type=float, default=120.0,
                    help="sim seconds between /floor_markers (Foxglove floor view); 0 = off")
    ap.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                    help="serve the live graph to Foxglove on ws://127.0.0.1:PORT (--foxglove alone: port 8765); "
                         "its layout is fc_foxglove/layout.json. At the default --rtf 0 a short run may end "
                         "before Foxglove connects: give --rtf (e.g. 60) to watch it")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: random 1-200)")
    ap.add_argument("--esc", action="append", default=[], metavar="NAME=VALUE",
                    help="extra esc_tuner_node parameter, e.g. --esc gain=0.001 (repeatable)")
    ap.add_argument("--sim", action="append", default=[], metavar="NAME=VALUE",
                    help="extra fc_sim_node parameter, e.g. --sim planner_outage_s=60 (repeatable). Before the "
                         "graph starts fc-run ages the floor for aging_s (default 14400 s, 4 sim h: seconds on "
                         "MAP1, about 40 s on MAP2/1600) at the run's settings; --sim aging_s=0 skips it")
    ap.add_argument("--respawn", nargs="?", const=",".join(RESPAWNABLE), default="", metavar="NODES",
                    help="restart these nodes when they die (comma-separated; alone: all of "
                         f"{', '.join(RESPAWNABLE)}); the simulator then checkpoints at each sync point")
    ap.add_argument("--respawn-delay-s", type=float, default=1.0, help="wait before a respawn")
    ap.add_argument("--respawn-max", type=int, default=3, help="respawns per node")
    ap.add_argument("--timeout-s", type=float, default=3600.0, help="wall-time limit of the run")
    args = ap.parse_args(argv)
    if args.hours <= 0 or args.robots <= 0:
        ap.error("--hours and --robots must be positive")
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    if args.foxglove is not None and not 1 <= args.foxglove <= 65535:
        ap.error("--foxglove: the port must be in 1..65535")
    args.respawn = [n for n in args.respawn.split(",") if n]
    if unknown := sorted(set(args.respawn) - set(RESPAWNABLE)):
        ap.error(f"--respawn: no node {', '.join(unknown)} (nodes: {', '.join(RESPAWNABLE)})")
    if args.respawn_delay_s < 0 or args.respawn_max < 1:
        ap.error("--respawn-delay-s must be >= 0 and --respawn-max >= 1")
    return args


def node_overrides(flag: str, node: str, pairs: list[str], specs) -> dict:
    """``NAME=VALUE`` pairs given to ``flag`` as parameters of ``node``, whose
    declarations are ``specs`` (ParamSpec). ValueError for a name the node
    does not declare (naming close matches), a value of the wrong type, or one
    its declaration refuses (a range, a list of choices): the node would
    ignore the first and refuse the others at start-up."""
    by_name = {s.name: s for s in specs}
    out = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep:
            raise ValueError(f"{flag} takes NAME=VALUE, got {pair!r}")
        spec = by_name.get(name)
        if spec is None:
            close = difflib.get_close_matches(name, by_name, n=3)
            raise ValueError(f"{flag} {name}: {node} has no such parameter"
                             + (f" (did you mean {', '.join(close)}?)" if close else ""))
        out[name] = _typed(f"{flag} {name}={text}", text, spec.default)
        problem = spec.check(out[name])
        if problem:
            raise ValueError(f"{flag} {name}={text}: {problem}")
    return out


def _typed(what: str, text: str, default):
    """``text`` (JSON, or a bare string) as a value of ``default``'s type; an
    int is accepted for a float. ValueError naming ``what`` otherwise."""
    if isinstance(default, str):
        return text
    try:
        value = json.loads(text)
    except ValueError:
        value = text
    kind = type(default)
    if kind is float and type(value) is int:
        return float(value)
    if type(value) is not kind:
        raise ValueError(f"{what}: expected {kind.__name__} (like {json.dumps(default)})")
    return value


def map_facts(map_name: str) -> tuple[dict[str, tuple[float, float]], float]:
    """What the tuner needs of ``map_name``: the tuning ranges of the built-in
    parameters (the map's ``tuning:`` section where given, the global defaults
    otherwise) and the stations' pick capacity per hour (windows beyond it are
    refused). A map that does not load gives the defaults and 0 (no check):
    the simulator then refuses it, naming the field."""
    from esc_tuner_node.tuned import builtin_ranges
    from fc_sim_node.floor import FloorError, load_floor

    try:
        floor = load_floor(map_name)
    except FloorError:
        return builtin_ranges(), 0.0
    return builtin_ranges(floor.tuning_ranges), float(floor.pick_capacity)


def planner_params(args: argparse.Namespace, gamma0: float) -> dict[str, float]:
    """The planner node's start-up parameters: alpha and beta of ``--weights``
    (fc_harness.weights: 1 and 1, or the robot-seconds of one SLIDE and one
    LIFT on the map's cells with the simulator's default kinematics, which
    fc_sim_node takes no parameter to change) and the initial gamma. Raises
    ValueError for a map that does not load (seconds need its cell size) or a
    value outside the planner's range (it would refuse it at start-up)."""
    from fc_harness.weights import plan_weights
    from fc_sim_node.floor import load_floor
    from planner_node.node import PARAMS as PLANNER_PARAMS

    floor = None
    if args.weights != "count":
        try:
            floor = load_floor(args.map)
        except FloorError as err:
            raise ValueError(f"--weights {args.weights}: {err}") from None
    params = plan_weights(args.weights, floor, SimConfig(robots=args.robots))
    params["gamma"] = float(gamma0)
    for spec in PLANNER_PARAMS:
        if spec.name in params and (problem := spec.check(params[spec.name])):
            raise ValueError(f"planner_node (--weights {args.weights}): {problem}")
    return params


def build_graph(args: argparse.Namespace, out: Path) -> tuple[Graph, dict]:
    """The graph's nodes and the run's config. The tuner gets the map's tuning
    ranges as ``<name>.lower``/``.upper`` (``--esc`` overrides them), the
    planner alpha and beta of ``--weights`` (:func:`planner_params`). Raises
    ValueError when an initial value lies outside its tuned range, for a
    bad ``--esc``/``--sim`` name or value, or a planner weight out of range."""
    from esc_tuner_node.params import PARAMS as ESC_PARAMS
    from esc_tuner_node.params import tuned_specs
    from esc_tuner_node.tuned import builtin_parameters, default_initial
    from fc_sim_node.params import PARAMS as SIM_PARAMS

    tuned = [t for t in args.tuned.split(",") if t]
    ranges, capacity = map_facts(args.map)
    gamma0 = default_initial("gamma", ranges) if args.gamma is None else args.gamma
    run_id = uuid.uuid4().hex[:12]  # on every window and ESC state: another run's messages are ignored
    esc_params = {"active": args.policy == "esc", "tuned": tuned, "state_file": str(out / "esc_state.json"),
                  "use_sim_time": True, "pick_capacity": capacity, "seed": args.seed, "run_id": run_id,
                  # /esc/state's readers: the simulator, this process, the recorder (and the bridge)
                  "wait_for_subscribers": 3 + (args.foxglove is not None)}
    planner = planner_params(args, gamma0)
    initial = {"gamma": gamma0, "rho": args.rho, "alpha": planner["alpha"]}
    for name in tuned:
        if name in TUNABLES:
            esc_params[f"{name}.lower"], esc_params[f"{name}.upper"] = ranges[name]
        if name in initial:
            esc_params[f"{name}.initial"] = float(initial[name])
    esc_specs = [*ESC_PARAMS, *(s for n in tuned for s in tuned_specs(n, len(tuned)))]
    esc_params.update(node_overrides("--esc", "esc_tuner_node", args.esc, esc_specs))
    builtin = [n for n in tuned if n in TUNABLES]
    try:  # what the tuner will check at start-up, said before anything starts
        builtin_parameters(builtin, {n: esc_params.get(f"{n}.initial") for n in builtin},
                           {n: (esc_params[f"{n}.lower"], esc_params[f"{n}.upper"]) for n in builtin})
    except ValueError as err:
        raise ValueError(f"{args.map}: {err}") from None
    range_given = {"gamma.lower", "gamma.upper"} <= {p.partition("=")[0] for p in args.esc}
    if args.weights != "count" and (args.gamma is None or ("gamma" in tuned and not range_given)):
        print(f"fc-run: warning: --weights {args.weights}: gamma's initial value {gamma0:g} and range "
              f"[{ranges['gamma'][0]:g}, {ranges['gamma'][1]:g}] are the map's, measured at count weights; give "
              "them in seconds: --gamma, --esc gamma.lower=... --esc gamma.upper=... "
              "(docs/esc.md \"Weights in operational units\")", file=sys.stderr)
    sim_params = {
        "run_id": run_id, "map": args.map, "robots": args.robots, "seed": args.seed, "duration_s": args.hours * 3600.0,
        "rho": args.rho, "real_time_factor": args.rtf, "lockstep": args.rtf == 0.0, "require_full_run": True,
        "sync_period_s": float(esc_params.get("dt_s", 300.0)), "wait_for_subscribers": 3,
        "logout_fraction": args.logout_fraction, "logout_time_s": args.logout_time_s,
        "floor_view_period_s": args.floor_view_s,
    }
    if "fc_sim_node" in args.respawn:
        sim_params["checkpoint_file"] = str(out / "sim_checkpoint.bin")
    overrides = node_overrides("--sim", "fc_sim_node", args.sim, SIM_PARAMS)
    if "aged_floor_file" in overrides:
        raise ValueError("--sim aged_floor_file: fc-run ages the floor and writes it itself (<out>/aged_floor.ckpt); "
                         "--sim aging_s=0 starts without one")
    sim_params.update(overrides)
    # The floor works aging_s at the run's settings before t = 0 (SimConfig's default, as in process);
    # fc-run ages it ahead, so the simulator answers its services from the start.
    if sim_params.setdefault("aging_s", SimConfig.aging_s) > 0:
        sim_params["aged_floor_file"] = str(out / "aged_floor.ckpt")   # written by write_aged_floor
    nodes = [
        NodeProcess("recorder", "fc_bag.recorder",
                    extra_args=("--out", str(out / "bag"), "--use-sim-time", "--topics",
                                *(f"{name}:{t}" for name, t in TOPICS.items()),
                                # ready (the respawn handshake) only once these publishers are matched
                                "--require", "/throughput", "/esc/state"),
                    respawn_args=("--append",)),
        NodeProcess("planner_node", "planner_node.node", planner),
        NodeProcess("fc_sim_node", "fc_sim_node.node", sim_params),
        NodeProcess("esc_tuner_node", "esc_tuner_node.node", esc_params),
    ]
    if args.foxglove is not None:
        nodes.append(NodeProcess("fc_foxglove", "fc_foxglove.node", {"port": args.foxglove}))
    config = {"run_id": run_id, "policy": args.policy, "map": args.map, "robots": args.robots, "hours": args.hours,
              "seed": args.seed, "rho0": args.rho, "gamma0": gamma0, "tuned": tuned, "rtf": args.rtf,
              "weights": args.weights, "plan_weights": {k: planner[k] for k in ("alpha", "beta")},
              "logout_fraction": args.logout_fraction, "esc": esc_params, "sim": sim_params,
              "warmup_s": float(esc_params.get("warmup_s", 600.0)), "respawn": args.respawn}
    respawn = {name: Respawn(args.respawn_delay_s, args.respawn_max) for name in args.respawn}
    return Graph(nodes, isolated_env(args.domain_id), out / "logs", respawn), config


class Progress:
    """Listens to /throughput and /esc/state and prints a line now and then."""

    def __init__(self, node, total_s: float, run_id: str = ""):
        from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
        from fc_ros.run_id import RunFilter
        from msgs_schema.msg import EscState, Throughput

        self._run = RunFilter(run_id)  # another run's messages are not this run's progress
        self.total_s = total_s
        self.t_s = 0.0
        self.rate = float("nan")
        self.params: dict[str, float] = {}
        self._applied: dict[str, dict[str, float]] = {}  # node name -> {parameter: value the tuner applied}
        self._printed_wall_s = 0.0
        self._printed_t_s = -1.0
        node.create_subscription(Throughput, "/throughput", self._on_window, THROUGHPUT_QOS)
        node.create_subscription(EscState, "/esc/state", self._on_state, LATCHED_QOS)

    def _on_window(self, msg) -> None:
        if not self._run.admits(msg.run_id):
            return
        self.t_s = to_s(msg.window_end)
        self.rate = msg.rate_per_hour

    def _on_state(self, msg) -> None:
        if not self._run.admits(msg.run_id):
            return
        self.params = {p.name: p.applied_raw for p in msg.parameters}
        for p in msg.parameters:
            if p.set_ok:
                self._applied.setdefault(p.node.lstrip("/"), {})[p.name] = p.applied_raw

    def applied_on(self, node: str) -> dict[str, float]:
        """The values the tuner last applied on ``node`` (a respawned node starts with them)."""
        return dict(self._applied.get(node, {}))

    def show(self, wall_s: float, force: bool = False) -> None:
        if self._printed_t_s == self.t_s or (not force and wall_s - self._printed_wall_s < 5.0):
            return
        self._printed_wall_s, self._printed_t_s = wall_s, self.t_s
        pct = 100.0 * self.t_s / self.total_s
        params = " ".join(f"{k}={v:.2f}" for k, v in self.params.items())
        print(f"[{pct:5.1f}%] sim {self.t_s / 3600:5.2f}/{self.total_s / 3600:.2f} h  "
              f"throughput {self.rate:7.1f}/h  {params}  wall {wall_s:5.1f} s", flush=True)


GRAPH_NODES = ("fc_bag_recorder", "planner_node", "fc_sim_node", "esc_tuner_node")
GRAPH_TOPICS = ("/throughput", "/esc/state", "/station_status")
"""The node names a run starts and topics it publishes; a domain where any of them is seen is taken."""


def graph_on_domain(domain_id: int, wait_s: float = 4.0) -> list[str]:
    """What of another run is on ``domain_id`` (loopback discovery): the nodes
    of :data:`GRAPH_NODES` and the graph's topics with a publisher, looked
    for during ``wait_s`` (topics are discovered at once, node names can take
    seconds on a loaded machine). A participant that misses the other's first
    announcements finds it at its next periodic one, every 3 s in FastDDS:
    the wait is longer than that (a 3-s wait missed a graph once under load)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("fc_run_domain_check", context=ctx, start_parameter_services=False,
                                 enable_rosout=False)
        deadline = time.monotonic() + wait_s
        while True:
            found = sorted(set(node.get_node_names()) & set(GRAPH_NODES))
            found += [t for t in GRAPH_TOPICS if node.get_publishers_info_by_topic(t)]
            if found or time.monotonic() > deadline:
                node.destroy_node()
                return found
            time.sleep(0.1)
    finally:
        rclpy.try_shutdown(context=ctx)


def claim_domain(graph: Graph, chosen: bool, tries: int = 5) -> None:
    """Make sure no other run's nodes share ``graph``'s domain: refuse
    (ValueError) when the domain was ``chosen`` by the user, else move the
    graph to another random domain, saying so."""
    for _ in range(tries):
        domain = int(graph.env["ROS_DOMAIN_ID"])
        found = graph_on_domain(domain)
        if not found:
            return
        if chosen:
            raise ValueError(f"ROS_DOMAIN_ID={domain} already runs {', '.join(found)} (another run?); "
                             "pick another --domain-id, or leave it out for a free one")
        graph.env = isolated_env()
        print(f"fc-run: ROS_DOMAIN_ID={domain} already runs {', '.join(found)}; "
              f"trying ROS_DOMAIN_ID={graph.env['ROS_DOMAIN_ID']}", file=sys.stderr, flush=True)
    raise ValueError(f"no free ROS_DOMAIN_ID found in {tries} tries")


class RecorderHandshake:
    """Holds a lockstep run while a respawned recorder subscribes, so that it
    misses no window. :meth:`hold` asks the simulator to hold (its ``hold``
    parameter) before the recorder starts again; :meth:`poll` asks again
    until the simulator has taken it, and clears it once the new recorder
    process (its pid) reports on ``/diagnostics`` (fc_bag.recorder, "Status")
    that it is ready. Meanwhile the simulator waits at its next sync point,
    within its ``sync_timeout_s``; a simulator respawned meanwhile starts held
    (:meth:`params_for`). Nothing is held in a live (non-lockstep) run."""

    SET_TIMEOUT_S = 2.0

    def __init__(self, node, executor, recorder: NodeProcess, lockstep: bool, sim_node: str = "fc_sim_node"):
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters

        self._executor = executor
        self._recorder, self._lockstep = recorder, lockstep
        self._client = node.create_client(SetParameters, f"/{sim_node}/set_parameters")
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_status, 10)
        self._ready_pids: set[int] = set()  # recorder processes that reported ready
        self.holding = False  # the run should hold; _held: the simulator has taken it
        self._held = False

    def _on_status(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == "fc_bag_recorder" and values.get("ready") == "true" and values.get("pid", "").isdigit():
                self._ready_pids.add(int(values["pid"]))

    def hold(self, name: str) -> None:
        """Before ``name`` is started again: hold the run if it is the recorder."""
        if name == "recorder" and self._lockstep:
            self.holding, self._held = True, False
            self.poll()

    def params_for(self, name: str) -> dict:
        """Parameters a respawned ``name`` starts with on top of its own: a held simulator stays held."""
        return {"hold": self.holding} if name == "fc_sim_node" else {}

    def poll(self) -> None:
        if not self.holding:
            return
        if not self._held:
            self._held = self._set(True)
        elif self._recorder.proc is not None and self._recorder.proc.pid in self._ready_pids and self._set(False):
            self.holding = False
            print("fc-run: the respawned recorder is ready; the run goes on", file=sys.stderr, flush=True)

    def _set(self, value: bool) -> bool:
        """Set the simulator's hold; False (said on stderr) when it did not take it in SET_TIMEOUT_S."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(parameters=[Parameter("hold", value=value).to_parameter_msg()])
        future = self._client.call_async(request)
        self._executor.spin_until_future_complete(future, timeout_sec=self.SET_TIMEOUT_S)
        result = future.result() if future.done() else None
        if result is None or not result.results[0].successful:
            self._client.remove_pending_request(future)
            print(f"fc-run: setting hold={value} on fc_sim_node failed"
                  f"{': ' + result.results[0].reason if result else ': no answer'}; trying again",
                  file=sys.stderr, flush=True)
            return False
        return True


def _fresh(executor, read):
    """``read`` after taking the messages already received, so that a respawned
    node starts with the tuner's latest values, not those of the last spin."""
    def fresh(name: str):
        for _ in range(50):  # each spin takes at most one callback; a few are pending at most
            executor.spin_once(timeout_sec=0.0)
        return read(name)

    return fresh


class Stopped(Exception):
    """fc-run got a stop signal (SIGINT, SIGTERM or SIGHUP)."""

    def __init__(self, signum: int):
        super().__init__(f"{signal.Signals(signum).name} received")
        self.signum = signum


def _raise_stopped(signum, _frame) -> None:
    raise Stopped(signum)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def run_graph(graph: Graph, total_s: float, timeout_s: float) -> float:
    """Start the graph, follow it until the simulator ends, stop it. Returns wall seconds.

    Raises NodeDied, TimeoutError, or Stopped on a stop signal; every node
    is stopped before any of them propagates."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    os.environ.update({k: graph.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    ctx = Context()
    # The stop signals are this module's (Stopped), not rclpy's, so that the
    # nodes are stopped in order whatever the signal.
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fc_run_progress", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    sim = next(n for n in graph.nodes if n.name == "fc_sim_node")
    progress = Progress(node, total_s, str(sim.params.get("run_id", "")))
    recorder = next(n for n in graph.nodes if n.name == "recorder")
    handshake = RecorderHandshake(node, executor, recorder, bool(sim.params.get("lockstep")))
    fresh = _fresh(executor, progress.applied_on)
    t0 = time.monotonic()
    try:
        graph.start()
        while True:
            graph.check(finished={"fc_sim_node"}, params_for=lambda name: {**fresh(name), **handshake.params_for(name)},
                        before_respawn=handshake.hold)
            if sim.returncode() == 0:
                break
            executor.spin_once(timeout_sec=0.1)
            handshake.poll()
            progress.show(time.monotonic() - t0)
            if time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f"the run took longer than {timeout_s:g} s wall time")
        progress.show(time.monotonic() - t0, force=True)
    finally:
        # A stop signal during the stop is raised after it, unless an error is on its way
        # out already (a node that died, a timeout): that one is what the user must see.
        with _signals_held(reraise=sys.exc_info()[0] is None):
            codes = graph.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    if codes.get("recorder") not in (0, None):
        raise NodeDied(graph.nodes[0])
    return time.monotonic() - t0


@contextlib.contextmanager
def _signals_held(reraise: bool = True):
    """Within: the stop signals are held off (a second Ctrl-C does not cut the
    nodes' orderly stop short); with ``reraise``, the last one is raised on
    leaving."""
    pending: list[int] = []
    saved = {s: signal.signal(s, lambda n, _f: pending.append(n)) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)
    if pending and reraise:
        raise Stopped(pending[-1])


def main(argv=None) -> int:
    saved = {s: signal.signal(s, _raise_stopped) for s in STOP_SIGNALS}
    try:
        return _main(argv)
    except Stopped as err:  # before the graph started: nothing to stop
        print(f"fc-run: stopped: {err}", file=sys.stderr)
        return 128 + err.signum
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


def write_aged_floor(config: dict) -> None:
    """Age the floor the simulator starts from, here in process (the same
    core, the A* planner at the planner node's weights and default budgets,
    so the graph's run equals the in-process mode's), and write the aged
    simulation where the simulator's ``aged_floor_file`` points, with the
    planner weights it was aged at. Does nothing without one. Raises
    FloorError for a map that does not load, OSError when the file cannot
    be written."""
    import functools

    from fc_digout.plan import CostWeights
    from fc_sim_node import checkpoint
    from fc_sim_node.floor import load_floor
    from fc_sim_node.params import PARAMS as SIM_PARAMS
    from fc_sim_node.params import aged_floor_settings, scenario_events
    from fc_sim_node.simulation import Simulation
    from planner_node.search import plan_digout

    p = {spec.name: spec.default for spec in SIM_PARAMS} | config["sim"]
    if not p["aged_floor_file"]:
        return
    weights = {**config["plan_weights"], "gamma": config["gamma0"]}
    sim = Simulation(load_floor(p["map"]), SimConfig.from_params(p, scenario_events(p)),
                     functools.partial(plan_digout, weights=CostWeights(**weights)))
    checkpoint.save(p["aged_floor_file"], sim, aged_floor_settings(p), {"aged_with_weights": weights})


def _main(argv) -> int:
    args = parse_args(argv)
    out: Path = args.out
    try:
        graph, config = build_graph(args, out)
        # this process's participants (domain check, progress) too
        os.environ.update({name: graph.env[name] for name in (*PROFILE_ENVS, TRANSPORT_ENV) if name in graph.env})
        claim_domain(graph, chosen=args.domain_id is not None)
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
    if args.foxglove is not None:
        layout = resources.files("fc_foxglove").joinpath("layout.json")
        print(f"fc-run: Foxglove: open ws://127.0.0.1:{args.foxglove} (layout: {layout})", flush=True)
    t0 = time.monotonic()
    if config["sim"].get("aged_floor_file"):
        aging_h = config["sim"]["aging_s"] / 3600.0
        print(f"fc-run: aging the floor for {aging_h:g} sim h at the run's settings "
              f"(--sim aging_s=0 to start from the laid-out floor)", flush=True)
        try:
            write_aged_floor(config)
        except (FloorError, ValueError) as err:  # the map or a setting: nothing has started
            print(f"fc-run: error: {err}", file=sys.stderr)
            return 2
        except OSError as err:
            print(f"fc-run: error: {err}", file=sys.stderr)
            return 1
    try:
        wall_s = run_graph(graph, args.hours * 3600.0, args.timeout_s)
    except (NodeDied, TimeoutError, Stopped) as err:
        reason = str(err).splitlines()[0]
        print(f"fc-run: error: {err}" if isinstance(err, NodeDied) else f"fc-run: stopped: {reason}",
              file=sys.stderr)
        config.update(wall_s=time.monotonic() - t0, incomplete=reason)
        with _signals_held(reraise=False):
            _keep_partial(out, config)
        return 128 + err.signum if isinstance(err, Stopped) else 1
    config["wall_s"] = wall_s
    try:
        summary, plots = write_results(out, config)
    except (OSError, BagError) as err:  # a full disk, a corrupt bag: the message names it
        print(f"fc-run: error: {err}", file=sys.stderr)
        return 1
    for problem in summary["bag"].get("problems", []):
        print(f"fc-run: warning: bag: {problem}", file=sys.stderr)
    if not summary["sim"] or summary["totals"]["sim_hours"] < args.hours - 1e-9:
        reason = f"the simulator ended at {summary['totals']['sim_hours']:g} of {args.hours:g} sim h"
        print(f"fc-run: error: run incomplete: {reason}", file=sys.stderr)
        config["incomplete"] = reason
        _keep_partial(out, config)
        return 1
    t = summary["totals"]
    rate = t["rate_per_hour_after_warmup"]
    print(f"fc-run: done in {wall_s:.1f} s wall: {t['completed']} retrievals in {t['sim_hours']:.2f} sim h"
          + (f", {rate:.1f}/h after warm-up" if rate is not None else ""), flush=True)
    print(f"fc-run: wrote {out / 'bag'}, {out / 'summary.json'}, " + ", ".join(str(p) for p in plots))
    return 0


def _keep_partial(out: Path, config: dict) -> None:
    """The summary and plots of a run that did not finish, marked ``incomplete``."""
    try:
        write_results(out, config)
        print(f"fc-run: partial results of the run so far in {out}", file=sys.stderr)
    except Exception as exc:  # noqa: BLE001 - the run already failed; say why nothing was kept
        print(f"fc-run: no partial results: {exc}", file=sys.stderr)


def write_results(out: Path, config: dict) -> tuple[dict, list[Path]]:
    """summary.json and the plots, from the run's bag."""
    from fc_harness.plots import plot_run
    from fc_harness.summary import build_summary, write_summary

    config["ranges"] = _ranges(config)
    summary = build_summary(out / "bag", config)
    write_summary(summary, out / "summary.json")
    return summary, plot_run(summary, out)


def _ranges(config: dict) -> dict[str, list[float]]:
    """[lower, upper] of each tuned parameter, as the tuner was configured (its
    start-up values, else its own defaults: esc_tuner_node.params.tuned_specs)."""
    from esc_tuner_node.params import tuned_specs

    esc, tuned = config["esc"], config["tuned"]
    default = {s.name: s.default for name in tuned for s in tuned_specs(name, len(tuned))}
    return {name: [esc.get(f"{name}.{end}", default[f"{name}.{end}"]) for end in ("lower", "upper")]
            for name in tuned}


if __name__ == "__main__":
    sys.exit(main())
