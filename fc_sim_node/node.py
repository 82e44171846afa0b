"""ROS 2 adapter for the FC simulator.

Owns sim time: publishes ``/clock`` every ``clock_period_s`` of sim time,
``/throughput`` (msgs_schema/Throughput) at the end of each window,
``/station_status`` with it, and ``/sim_summary`` (std_msgs/String, JSON) when
the run ends. Each digout is planned by the ``PlanDigout`` service.

Clock modes:

- ``real_time_factor > 0``: live, sim time paced to wall time;
- ``real_time_factor = 0``: as fast as possible.

With ``lockstep`` true, sim time stops at every ``sync_period_s`` until an
``/esc/state`` stamped at that instant arrives: the tuner has applied its
parameters, so the same seed gives the same run. ``rho`` changes at run time
and applies to the next request a station issues.

Liveness: a plan request not answered within ``planner_timeout_s`` is logged
with the name of the node serving the planner, published on ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, WARN), counted (``planner_timeouts`` in the
summary) and sent again (a respawned planner never saw the first one); after
``planner_outage_s`` without an answer the run stops. A tuner silent at a
sync point is named likewise and the run stops after ``sync_timeout_s``.
Nothing waits longer than those bounds.

Checkpoints: with ``checkpoint_file`` set, the whole simulation (RNG streams
included) is saved there at each sync point, after the tuner's state for it
(:mod:`fc_sim_node.checkpoint`); a simulator started with that file present
resumes from it, so a respawned simulator continues the run it replaces (in
lockstep, event for event). A file saved with other run settings is refused.

Stopping: Ctrl-C or SIGTERM ends the run where it is. The node publishes
the summary of what it ran (``incomplete`` in it says where it stopped),
keeps its checkpoint file (the last sync point: a restart resumes there)
and exits 0, as a ROS node does; a second signal stops it at once.

Exit codes: 0 when the run reached ``duration_s`` or was stopped by a
signal; 2 when the node refused to start; 3 when the run could not finish:
the planner or the tuner stopped answering, or, with ``require_full_run``
(fc-run sets it: it asked for the whole run), a signal stopped it before
``duration_s``.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import os
import sys
import time
from collections import deque

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from fc_bag.fsio import WriteError
from fc_digout.client import PlannerClient
from fc_digout.plan import DigoutRequest, Plan, PlannerUnavailable
from fc_ros.launch import StartupError, run_node
from fc_ros.params import declare, values
from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import to_msg, to_s
from fc_sim_node import checkpoint
from fc_sim_node.floor import FloorError, load_floor
from fc_sim_node.messages import floor_msg, station_status_msg, throughput_msg
from fc_sim_node.params import AGED_FLOOR_KEYS, PARAMS, aged_floor_settings, scenario_events
from fc_sim_node.schedule import RunSchedule
from fc_sim_node.simulation import SimConfig, Simulation, WindowReport
from fc_tunables import TUNABLES
from msgs_schema.msg import EscState, StationStatus, Throughput

CLOCK_HOLD_S = 0.5
"""Wall seconds between /clock messages while sim time holds at a sync point."""
END_ACK_S = 1.0
"""Wall seconds the simulator waits at its end for the readers of its summary to acknowledge it."""


class RunError(Exception):
    """The run cannot go on (planner gone, tuner silent in lockstep)."""


class Stopped(Exception):
    """A stop signal came: the run ends where it is (:meth:`SimNode.request_stop`)."""


class SimNode(Node):
    """Runs the simulation and publishes what it measures."""

    def __init__(self, **kwargs):
        super().__init__("fc_sim_node", **kwargs)
        declare(self, PARAMS)
        p = values(self, PARAMS)
        try:
            floor = load_floor(p["map"])
        except FloorError as err:
            raise StartupError(str(err)) from err
        config = SimConfig.from_params(p, scenario_events(p))
        self._p = p
        self._loop: dict = {}  # the run loop's next instants, from a checkpoint
        self._resumed = False  # until the first sync point after a resume
        self._summary_readers = 0  # most /sim_summary subscribers seen at a sync point
        self._run = RunFilter(p["run_id"], self._warn_foreign)
        self._last_esc: EscState | None = None
        self.stop_signal = ""  # the signal that stopped the run ('' = none)
        self.finished = False  # run() reached duration_s

        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        self._planner = PlannerClient(
            self.context, p["planner_service"], p["planner_timeout_s"], p["planner_outage_s"],
            warn=self.get_logger().warning, diagnose=lambda level, why: self._diagnose("planner", level, why),
            now_s=self._sim_now, check_stop=self._check_stop)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._throughput_pub = self.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        self._sent: deque[Throughput] = deque(maxlen=THROUGHPUT_QOS.depth)  # its history, for the checkpoint
        self._status_pub = self.create_publisher(StationStatus, "/station_status", 10)
        self._summary_pub = self.create_publisher(String, "/sim_summary", LATCHED_QOS)
        self._floor_pub = self.create_publisher(MarkerArray, "/floor_markers", 1)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # Built once the planner client exists: aging the floor (aging_s) already asks it for plans.
        self.sim = self._resume(floor) if p["checkpoint_file"] and os.path.exists(p["checkpoint_file"]) \
            else self._fresh(floor, config)
        self.add_post_set_parameters_callback(self._on_params_set)
        self._esc_stamp_s = -math.inf
        self.create_subscription(EscState, "/esc/state", self._on_esc_state, LATCHED_QOS)
        self._pace_anchor = None

    # --- checkpoints -------------------------------------------------------
    _RUN_KEYS = (*AGED_FLOOR_KEYS, "duration_s", "lockstep", "sync_period_s", "clock_period_s")
    """The settings a checkpoint must share with the run that resumes it."""

    def _resume(self, floor) -> Simulation:
        path = self._p["checkpoint_file"]
        try:
            sim, state = checkpoint.load(path, floor, self._plan, {k: self._p[k] for k in self._RUN_KEYS})
            self._loop, self._planner.timeouts = dict(state["loop"]), int(state["planner_timeouts"])
        except (OSError, checkpoint.CheckpointError, KeyError, TypeError, ValueError) as err:
            raise StartupError(f"cannot resume from {path}: {err}") from err
        try:
            sent = [deserialize_message(base64.b64decode(m), Throughput) for m in state.get("sent", [])]
        except Exception as err:  # noqa: BLE001 - rclpy raises its own error for bytes that do not decode
            raise StartupError(f"cannot resume from {path}: a saved window does not decode ({err})") from err
        # The windows the process this one replaces had published last, again: the history a
        # late joiner (a respawned recorder that had not subscribed yet) would have got from it.
        for msg in sent:
            self._publish_window(msg)
        # The parameters follow the simulation (as the tuner last set them; no callback is registered yet).
        self.set_parameters([rclpy.parameter.Parameter(name, value=sim.parameter(name))
                             for name, t in TUNABLES.items() if t.owner == "fc_sim_node"])
        self._resumed = True
        self.get_logger().info(f"resumed from {path} at t={sim.now:g} s")
        return sim

    def _save_checkpoint(self, loop: dict) -> None:
        sent = [base64.b64encode(serialize_message(m)).decode("ascii") for m in self._sent]
        checkpoint.save(self._p["checkpoint_file"], self.sim, {k: self._p[k] for k in self._RUN_KEYS},
                        {"loop": loop, "planner_timeouts": self._planner.timeouts, "sent": sent})

    def destroy_node(self) -> None:
        self._planner.destroy()
        super().destroy_node()

    # --- parameters and inputs -------------------------------------------------
    def _on_params_set(self, params) -> None:
        for param in params:
            if param.name in TUNABLES and TUNABLES[param.name].owner == "fc_sim_node":
                self.sim.set_parameter(param.name, param.value)
            elif param.name == "real_time_factor":
                self._pace_anchor = None  # re-anchor pacing at the new rate
        self._p = values(self, PARAMS)
        self._planner.timeout_s, self._planner.outage_s = self._p["planner_timeout_s"], self._p["planner_outage_s"]

    def _warn_foreign(self, other: str) -> None:
        why = (f"ignoring /esc/state of run {other!r}: this run is {self._run.run_id!r} "
               "(another run's tuner on this domain?)")
        self.get_logger().warning(why)
        self._diagnose("run_id", DiagnosticStatus.WARN, why)

    def _on_esc_state(self, msg: EscState) -> None:
        if not self._run.admits(msg.run_id):
            return
        if to_s(msg.header.stamp) >= self._esc_stamp_s:
            self._esc_stamp_s, self._last_esc = to_s(msg.header.stamp), msg

    def _take_tuned_values(self, t_sync: float) -> None:
        """After a resume: the values the tuner applied on this node for sync
        point ``t_sync``, as ``/esc/state`` says (it may have set them on the
        process this one replaces, after the checkpoint)."""
        msg = self._last_esc
        if msg is None or abs(to_s(msg.header.stamp) - t_sync) > 1e-6:
            return
        mine = [p for p in msg.parameters if p.node.lstrip("/") == self.get_name() and p.set_ok]
        changed = [rclpy.parameter.Parameter(p.name, value=p.applied_raw) for p in mine
                   if self.has_parameter(p.name) and self.get_parameter(p.name).value != p.applied_raw]
        if changed:
            self.set_parameters(changed)
            self.get_logger().info(f"took {', '.join(f'{c.name}={c.value:g}' for c in changed)} from /esc/state "
                                   f"for t={t_sync:g} s")

    # --- planner over ROS ----------------------------------------------------
    def _plan(self, request: DigoutRequest) -> Plan:
        """One plan from the service (:class:`fc_digout.client.PlannerClient`)."""
        return self._planner.plan(request)

    def _publisher_of(self, topic: str) -> str:
        """``<nodes> (<topic>)``: the nodes that publish ``topic``, as the graph lists them."""
        infos = self.get_publishers_info_by_topic(topic)
        names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos})
        return ", ".join(names) + f" ({topic})" if names else f"{topic} (no node publishes it now)"

    def _fresh(self, floor, config: SimConfig) -> Simulation:
        """A new simulation: from the aged floor file when given, else laid
        out and aged here (aging_s), with the planner's answers; StartupError
        for a file of another run, or when the planner does not come."""
        p = self._p
        if p["aged_floor_file"]:
            try:
                sim, _ = checkpoint.load(p["aged_floor_file"], floor, self._plan, aged_floor_settings(p))
            except (OSError, checkpoint.CheckpointError) as err:
                raise StartupError(f"cannot start from the aged floor: {err}") from err
            aged_rho = sim.cfg.rho
            differs = dataclasses.replace(sim.cfg, rho=config.rho).first_difference(config)
            if differs:
                raise StartupError(f"cannot start from the aged floor {p['aged_floor_file']}: aged with {differs}")
            if aged_rho != config.rho:  # a respawn after the tuner moved rho
                sim.set_rho(config.rho)
            self.get_logger().info(f"starting from the aged floor {p['aged_floor_file']} (aged {config.aging_s:g} "
                                   f"sim s at rho {aged_rho:g})")
            return sim
        if config.aging_s > 0:
            self.get_logger().info(f"aging the floor for {config.aging_s:g} sim s (planner {p['planner_service']})")
            if not self._planner.wait_for_service(p["startup_timeout_s"]):
                raise StartupError(f"aging the floor needs the planner, and {p['planner_service']} did not come "
                                   f"within {p['startup_timeout_s']:g} s (aging_s:=0 starts without it)")
        try:
            return Simulation(floor, config, self._plan)
        except PlannerUnavailable as err:
            raise StartupError(f"aging the floor: {err}") from err

    def _sim_now(self) -> float:
        """Sim time; 0 while the floor is still being aged (no simulation yet)."""
        return self.sim.now if hasattr(self, "sim") else 0.0

    def _diagnose(self, what: str, level: bytes, message: str) -> None:
        """One status on ``/diagnostics``, named ``fc_sim_node: <what>``, stamped with sim time."""
        msg = DiagnosticArray()
        msg.header.stamp = to_msg(self._sim_now())
        msg.status = [DiagnosticStatus(level=level, name=f"fc_sim_node: {what}", message=message,
                                       hardware_id=self.get_fully_qualified_name(),
                                       values=[KeyValue(key="sim_time_s", value=f"{self._sim_now():g}"),
                                               KeyValue(key="planner_timeouts", value=str(self._planner.timeouts))])]
        self._diag_pub.publish(msg)

    def _spin_until(self, condition, timeout_s: float, executor=None) -> bool:
        """Serve callbacks (this node's, or ``executor``'s) until ``condition()``
        (True) or ``timeout_s`` has passed (False)."""
        executor = executor or self._executor
        deadline = time.monotonic() + timeout_s
        while not condition():
            self._check_stop()
            if time.monotonic() > deadline:
                return False
            executor.spin_once(timeout_sec=0.01)
        return True

    def request_stop(self, signal_name: str) -> None:
        """End the run where it is (a signal handler calls it): the waits raise Stopped."""
        self.stop_signal = self.stop_signal or signal_name

    def _check_stop(self) -> None:
        if self.stop_signal:
            raise Stopped(self.stop_signal)

    def _wait_at_sync(self, t_sync: float) -> None:
        """Hold sim time at sync point ``t_sync`` until ``/esc/state`` for it
        has arrived, ``/throughput`` has its ``wait_for_subscribers`` (a
        respawned recorder or tuner is back) and the parameter ``hold`` is
        false (fc-run holds the run while a respawned recorder subscribes, so
        that it misses no window). ``/clock`` is sent again every
        ``CLOCK_HOLD_S`` meanwhile, so a node started during the hold knows
        sim time. Warns every ``planner_timeout_s`` naming who is missing;
        RunError after ``sync_timeout_s``."""
        t0, limit, need = time.monotonic(), self._p["sync_timeout_s"], self._p["wait_for_subscribers"]
        next_warn = t0 + self._p["planner_timeout_s"]

        def ready() -> bool:
            return (self._esc_stamp_s >= t_sync - 1e-6 and self._throughput_pub.get_subscription_count() >= need
                    and not self._p["hold"])

        while not self._spin_until(ready, min(CLOCK_HOLD_S, t0 + limit - time.monotonic())):
            self._clock_pub.publish(Clock(clock=to_msg(t_sync)))
            now = time.monotonic()
            if now < next_warn and now - t0 < limit:
                continue
            next_warn = now + self._p["planner_timeout_s"]
            if self._esc_stamp_s < t_sync - 1e-6:
                why = f"tuner {self._publisher_of('/esc/state')} sent no state for sync point t={t_sync:g} s"
            elif self._throughput_pub.get_subscription_count() < need:
                why = (f"/throughput has {self._throughput_pub.get_subscription_count()} of its {need} "
                       f"subscribers at sync point t={t_sync:g} s")
            else:
                why = f"parameter hold is true (fc-run waits for a respawned recorder) at sync point t={t_sync:g} s"
            if now - t0 >= limit:
                self._diagnose("sync", DiagnosticStatus.ERROR, why)
                raise RunError(f"{why} within {limit:g} s (sync_timeout_s); stopping the run")
            self.get_logger().warning(f"{why}, after {now - t0:.0f} s")
            self._diagnose("sync", DiagnosticStatus.WARN, f"{why}, after {now - t0:.0f} s")
        self._summary_readers = max(self._summary_readers, self._summary_pub.get_subscription_count())
        if self._resumed:
            self._take_tuned_values(t_sync)
            self._resumed = False

    def incomplete(self) -> str | None:
        """Why the run has not reached ``duration_s``; None when it has, or runs until stopped."""
        duration = self._p["duration_s"]
        if self.finished or duration <= 0:
            return None
        by = f" by {self.stop_signal}" if self.stop_signal else ""
        return (f"stopped{by} at t={self.sim.now:g} s, before the end of the run (duration_s {duration:g}): "
                "the run is incomplete")

    # --- the run loop ------------------------------------------------------
    def _wait_for_start(self) -> None:
        wait = self._p["startup_timeout_s"]
        # Waits serve this node's callbacks: the tuner sets rho while the planner is still starting.
        if not self._spin_until(self._planner.ready, wait):
            raise RunError(f"planner service {self._p['planner_service']} not available within {wait:g} s")
        need = self._p["wait_for_subscribers"]
        if not self._spin_until(lambda: self._throughput_pub.get_subscription_count() >= need, wait):
            raise RunError(f"{need} subscribers on /throughput did not appear within {wait:g} s")

    def _pace(self, t_s: float) -> None:
        """In live mode, wait (serving callbacks) until wall time reaches sim time t_s."""
        rtf = self._p["real_time_factor"]
        if rtf <= 0.0:
            return
        if self._pace_anchor is None:
            self._pace_anchor = (time.monotonic(), self.sim.now)
        wall0, sim0 = self._pace_anchor
        due = wall0 + (t_s - sim0) / rtf
        while (left := due - time.monotonic()) > 0 and self.context.ok():
            self._check_stop()
            self._executor.spin_once(timeout_sec=min(left, 0.05))

    def _publish_window(self, msg: Throughput) -> None:
        """One window on /throughput, kept with the last ones for the checkpoint."""
        self._throughput_pub.publish(msg)
        self._sent.append(msg)

    def _publish_windows(self, reports: list[WindowReport]) -> None:
        for report in reports:
            self._publish_window(throughput_msg(report, self._run.run_id))
        if reports:
            self._publish_status(reports[-1].t_end)

    def _publish_status(self, t_s: float) -> None:
        self._status_pub.publish(station_status_msg(t_s, self.sim.station_states()))

    def _publish_floor(self, t_s: float) -> None:
        self._floor_pub.publish(floor_msg(t_s, self.sim))

    def run(self) -> None:
        """Run to ``duration_s`` (or until a stop signal), then publish the summary."""
        p = self._p
        self._wait_for_start()
        run_t0 = time.monotonic()  # the run's own wall time, start-up and the wait for subscribers excluded
        try:
            self._run_loop()
        except Stopped:
            pass
        if not self.context.ok():
            return  # shut down from outside: nothing can be published
        self.finished = self.sim.now >= (p["duration_s"] if p["duration_s"] > 0 else math.inf)
        if self.finished and p["checkpoint_file"]:  # the run is over: a later start with this file begins a new one
            os.remove(p["checkpoint_file"])
        self._publish_summary(run_t0)

    def _run_loop(self) -> None:
        """Advance the simulation to ``duration_s`` (fc_sim_node.schedule): clock,
        windows, floor view, sync points."""
        p = self._p
        syncs = p["lockstep"] or bool(p["checkpoint_file"])
        schedule = RunSchedule(p["duration_s"] if p["duration_s"] > 0 else math.inf, p["clock_period_s"],
                               p["sync_period_s"] if syncs else None, p["floor_view_period_s"] or None, self._loop)
        self._clock_pub.publish(Clock(clock=to_msg(self.sim.now)))
        next_spin_wall = 0.0
        while self.context.ok() and self.sim.now < schedule.end_s:
            self._check_stop()
            target = schedule.target()
            self._pace(target)
            self._publish_windows(self.sim.run_until(target))
            self._clock_pub.publish(Clock(clock=to_msg(target)))
            due = schedule.reached(target)
            if due.view:
                self._publish_floor(target)
            if due.sync is not None:
                if p["checkpoint_file"]:  # before the tuner's update: a resumed run waits for it again
                    self._save_checkpoint(schedule.to_dict())
                if p["lockstep"]:
                    self._wait_at_sync(due.sync)
                schedule.synced()
            if time.monotonic() >= next_spin_wall:  # serve parameter sets between ticks, 50 times a second
                self._executor.spin_once(timeout_sec=0.0)
                next_spin_wall = time.monotonic() + 0.02

    def _publish_summary(self, run_t0: float) -> None:
        """The summary on /sim_summary (``incomplete`` says why when the run
        stopped early), then a bounded wait for its readers (below)."""
        p, why = self._p, self.incomplete()
        summary = {**self.sim.summary(), "run_id": self._run.run_id, "planner_timeouts": self._planner.timeouts,
                   "run_wall_s": time.monotonic() - run_t0,
                   **({"incomplete": why} if why else {}),
                   **({"other_runs_ignored": dict(self._run.refused)} if self._run.refused else {})}
        self._summary_pub.publish(String(data=json.dumps(summary, default=str)))
        done = summary.get("completed")
        if why:
            self.get_logger().warning(f"{why}; the summary of its {done} retrievals is on /sim_summary")
        else:
            self.get_logger().info(f"run finished at t={self.sim.now:g} s: {done} retrievals")
        # The summary and the windows' history die with this process: first wait (bounded)
        # for as many readers of the summary as the run had and for hold to clear (a recorder
        # respawned just now may not have subscribed yet), then until every reader of the
        # summary has acknowledged it (at most END_ACK_S). The last windows were sent before
        # it to the same readers; their own acknowledgements come with DDS's periodic
        # heartbeat (measured: 0.3 to over 1 s, against under 2 ms for the summary's).
        try:
            self._spin_until(lambda: self._summary_pub.get_subscription_count() >= self._summary_readers
                             and not self._p["hold"], p["startup_timeout_s"])
        except Stopped:  # a stop signal (during the run or this wait) ends the wait
            pass
        if not self._summary_pub.wait_for_all_acked(Duration(seconds=END_ACK_S)):
            self.get_logger().warning(f"a reader of /sim_summary did not acknowledge it within {END_ACK_S:g} s "
                                      "(a reader that died, still matched until its lease ends?)")


def _spin(node: SimNode) -> None:
    """Run; SystemExit(3) when the run could not reach its end (see the module docstring)."""
    try:
        node.run()
    except (RunError, PlannerUnavailable, WriteError) as err:
        if node.context.ok() and not node.stop_signal:  # else a signal stopped the run while it waited
            node.get_logger().error(str(err))
            raise SystemExit(3) from err
    except Stopped:  # before the run started: nothing ran
        pass
    except (KeyboardInterrupt, ExternalShutdownException, RuntimeError):
        if node.context.ok():
            raise
    if (why := node.incomplete()) is not None and node._p["require_full_run"]:
        print(f"fc_sim_node: error: {why}", file=sys.stderr, flush=True)
        raise SystemExit(3)


def main(args=None) -> int:
    return run_node("fc_sim_node", SimNode, spin=_spin, args=args, on_stop=lambda node, sig: node.request_stop(sig))


if __name__ == "__main__":
    sys.exit(main())
