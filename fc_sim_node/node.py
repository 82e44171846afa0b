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

The run is event-driven: :func:`_spin` alternates the executor and
:meth:`SimNode.step`, which moves the run (:class:`State`) on without
waiting. Only a plan waits: the simulation asks the planner synchronously in
the middle of an event (:class:`fc_digout.client.PlannerClient`, on a node of
its own); an asynchronous simulation core is beyond this adapter.

Exit codes: 0 when the run reached ``duration_s`` or was stopped by a
signal; 2 when the node refused to start; 3 when the run could not finish:
the planner or the tuner stopped answering, or, with ``require_full_run``
(fc-run sets it: it asked for the whole run), a signal stopped it before
``duration_s``.
"""

from __future__ import annotations

import enum
import json
import math
import os
import sys
import time
from collections import deque

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from fc_bag.fsio import WriteError
from fc_digout.client import PlannerClient
from fc_digout.plan import PlannerUnavailable
from fc_ros.launch import StartupError, run_node
from fc_ros.params import declare, values
from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import to_msg, to_s
from fc_sim_node import lifecycle
from fc_sim_node.floor import FloorError, load_floor
from fc_sim_node.messages import diagnostic_msg, floor_msg, station_status_msg, throughput_msg
from fc_sim_node.pacing import Pacer
from fc_sim_node.params import PARAMS, aged_floor_settings, run_settings, scenario_events
from fc_sim_node.schedule import RunSchedule
from fc_sim_node.simulation import SimConfig, Simulation
from fc_sim_node.sync import Facts, SyncHold, SyncTimeout
from fc_tunables import TUNABLES
from msgs_schema.msg import EscState, StationStatus, Throughput

END_ACK_S = 1.0
"""Wall seconds the simulator waits at its end for the readers of its summary to acknowledge it."""
SERVE_PERIOD_S = 0.02
"""Wall seconds between the callbacks served in a fast run (parameter sets between ticks)."""
POLL_S = 0.01
"""Longest wall wait for callbacks while the run waits for something (a stop is seen this often)."""
PACE_POLL_S = 0.05
"""Longest wall wait for callbacks in live mode until the next instant is due."""


class RunError(Exception):
    """The run cannot go on (planner gone, tuner silent in lockstep)."""


class Stopped(Exception):
    """A stop signal came: the run ends where it is (:meth:`SimNode.request_stop`)."""


class State(enum.Enum):
    STARTING = "starting"  # building the simulation, waiting for the planner and /throughput's subscribers
    RUNNING = "running"
    HELD = "held"  # at a lockstep sync point
    ENDING = "ending"  # the summary out, a bounded wait for its readers
    DONE = "done"


class SimNode(Node):
    """Runs the simulation and publishes what it measures."""

    def __init__(self, **kwargs):
        super().__init__("fc_sim_node", **kwargs)
        declare(self, PARAMS)
        self._p = p = values(self, PARAMS)
        try:
            self._floor = load_floor(p["map"])
        except FloorError as err:
            raise StartupError(str(err)) from err
        self._config = SimConfig.from_params(p, scenario_events(p))
        self.sim: Simulation | None = None  # built by the first step: aging it asks the planner
        self.state, self.stop_signal, self.finished = State.STARTING, "", False  # finished: reached duration_s
        self._run = RunFilter(p["run_id"], self._warn_foreign)
        self._last_esc: EscState | None = None
        self._esc_stamp_s = -math.inf
        self._resumed = False  # until the first sync point after a resume
        self._summary_readers = 0  # most /sim_summary subscribers seen at a sync point
        self._planner = PlannerClient(
            self.context, p["planner_service"], p["planner_timeout_s"], p["planner_outage_s"],
            warn=self.get_logger().warning, diagnose=lambda level, why: self._diagnose("planner", level, why),
            now_s=lambda: self.sim.now if self.sim is not None else 0.0, check_stop=self._check_stop)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._throughput_pub = self.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        self._sent: deque[Throughput] = deque(maxlen=THROUGHPUT_QOS.depth)  # its history, for the checkpoint
        self._status_pub = self.create_publisher(StationStatus, "/station_status", 10)
        self._summary_pub = self.create_publisher(String, "/sim_summary", LATCHED_QOS)
        self._floor_pub = self.create_publisher(MarkerArray, "/floor_markers", 1)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(EscState, "/esc/state", self._on_esc_state, LATCHED_QOS)
        self._schedule: RunSchedule | None = None  # from the checkpoint when resuming, else made at the start
        self._hold: SyncHold | None = None
        self._pacer = Pacer()
        self._due: float | None = None  # live mode: the wall instant the next tick is due at
        self._serve_at = self._run_t0 = self._end_by = 0.0
        self._waits = self._start_waits()

    # --- starting --------------------------------------------------------------
    def _start_waits(self) -> lifecycle.Waits:
        """What the run waits for in turn, each within ``startup_timeout_s``: the
        planner when aging here needs it, then (the simulation built) the
        planner and ``wait_for_subscribers`` on /throughput."""
        p, waits = self._p, lifecycle.Waits(self._p["startup_timeout_s"], time.monotonic)
        service, wait, need = p["planner_service"], p["startup_timeout_s"], p["wait_for_subscribers"]
        self._resuming = bool(p["checkpoint_file"]) and os.path.exists(p["checkpoint_file"])
        ages = not self._resuming and not p["aged_floor_file"] and self._config.aging_s > 0
        if ages:
            self.get_logger().info(f"aging the floor for {self._config.aging_s:g} sim s (planner {service})")
        waits.add(lambda: not ages or self._planner.ready(), StartupError(
            f"aging the floor needs the planner, and {service} did not come within {wait:g} s "
            "(aging_s:=0 starts without it)"), then=self._build)
        waits.add(self._planner.ready, RunError(f"planner service {service} not available within {wait:g} s"))
        waits.add(lambda: self._throughput_pub.get_subscription_count() >= need,
                  RunError(f"{need} subscribers on /throughput did not appear within {wait:g} s"))
        return waits

    def _build(self) -> None:
        """The simulation, resumed from the checkpoint file, started from the aged
        floor file or laid out (and aged) here; StartupError when it cannot be."""
        p = self._p
        try:
            if self._resuming:
                self._resume()
            elif p["aged_floor_file"]:
                self.sim, aged_rho = lifecycle.from_aged_floor(p["aged_floor_file"], self._floor, self._config,
                                                               self._planner.plan, aged_floor_settings(p))
                self.get_logger().info(f"starting from the aged floor {p['aged_floor_file']} (aged "
                                       f"{self._config.aging_s:g} sim s at rho {aged_rho:g})")
            else:
                self.sim = Simulation(self._floor, self._config, self._planner.plan)
        except PlannerUnavailable as err:
            raise StartupError(f"aging the floor: {err}") from err
        except (lifecycle.CannotStart, ValueError) as err:  # ValueError: a setting the model refuses
            raise StartupError(str(err)) from err
        self.add_post_set_parameters_callback(self._on_params_set)

    def _resume(self) -> None:
        path = self._p["checkpoint_file"]
        resumed = lifecycle.resume(path, self._floor, self._planner.plan, run_settings(self._p))
        try:
            sent = [deserialize_message(m, Throughput) for m in resumed.sent]
        except Exception as err:  # noqa: BLE001 - rclpy raises its own error for bytes that do not decode
            raise StartupError(f"cannot resume from {path}: a saved window does not decode ({err})") from err
        self.sim, self._planner.timeouts = resumed.sim, resumed.planner_timeouts
        self._schedule = self._run_schedule(resumed.loop)
        # The windows the process this one replaces had published last, again: the history a
        # late joiner (a respawned recorder that had not subscribed yet) would have got from it.
        for msg in sent:
            self._publish_window(msg)
        # The parameters follow the simulation (as the tuner last set them; no callback is registered yet).
        self.set_parameters([rclpy.parameter.Parameter(name, value=self.sim.parameter(name))
                             for name, t in TUNABLES.items() if t.owner == "fc_sim_node"])
        self._resumed = True
        self.get_logger().info(f"resumed from {path} at t={self.sim.now:g} s")

    def _run_schedule(self, saved: dict | None = None) -> RunSchedule:
        p = self._p
        syncs = p["lockstep"] or bool(p["checkpoint_file"])
        return RunSchedule(p["duration_s"] if p["duration_s"] > 0 else math.inf, p["clock_period_s"],
                           p["sync_period_s"] if syncs else None, p["floor_view_period_s"] or None, saved)

    def destroy_node(self) -> None:
        self._planner.destroy()
        super().destroy_node()

    # --- parameters and inputs -------------------------------------------------
    def _on_params_set(self, params) -> None:
        assert self.sim is not None  # registered once it is built
        for param in params:
            if param.name in TUNABLES and TUNABLES[param.name].owner == "fc_sim_node":
                self.sim.set_parameter(param.name, param.value)
            elif param.name == "real_time_factor":
                self._pacer.reanchor()  # pace at the new rate from the next tick
        self._p = values(self, PARAMS)
        self._planner.timeout_s, self._planner.outage_s = self._p["planner_timeout_s"], self._p["planner_outage_s"]

    def _warn_foreign(self, other: str) -> None:
        why = (f"ignoring /esc/state of run {other!r}: this run is {self._run.run_id!r} "
               "(another run's tuner on this domain?)")
        self.get_logger().warning(why)
        self._diagnose("run_id", DiagnosticStatus.WARN, why)

    def _on_esc_state(self, msg: EscState) -> None:
        if self._run.admits(msg.run_id) and to_s(msg.header.stamp) >= self._esc_stamp_s:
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

    def _publisher_of(self, topic: str) -> str:
        """``<nodes> (<topic>)``: the nodes that publish ``topic``, as the graph lists them."""
        infos = self.get_publishers_info_by_topic(topic)
        names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos})
        return ", ".join(names) + f" ({topic})" if names else f"{topic} (no node publishes it now)"

    def _diagnose(self, what: str, level: bytes, message: str) -> None:
        """One status on ``/diagnostics``, named ``fc_sim_node: <what>``, stamped with sim time."""
        self._diag_pub.publish(diagnostic_msg(what, level, message, self.sim.now if self.sim is not None else 0.0,
                                              self.get_fully_qualified_name(), self._planner.timeouts))

    def request_stop(self, signal_name: str) -> None:
        """End the run where it is (a signal handler calls it): the next step, or a plan's wait, sees it."""
        self.stop_signal = self.stop_signal or signal_name

    def _check_stop(self) -> None:
        if self.stop_signal:
            raise Stopped(self.stop_signal)

    def incomplete(self) -> str | None:
        """Why the run has not reached ``duration_s``; None when it has, or runs until stopped."""
        assert self.sim is not None
        return lifecycle.incomplete(self.sim.now, self._p["duration_s"], self.finished, self.stop_signal)

    # --- the run ---------------------------------------------------------------
    def step(self) -> float | None:
        """Move the run on by one step of its state, without waiting: the wall
        seconds the executor may serve callbacks before the next step, None to
        step again at once. A stop signal ends the run where it is. Raises
        StartupError when it cannot start, RunError, PlannerUnavailable or
        WriteError (a checkpoint) when it cannot go on."""
        try:
            if self.state in (State.STARTING, State.RUNNING, State.HELD):
                self._check_stop()
            if self.state is State.STARTING:
                return self._start()
            if self.state is State.RUNNING:
                return self._tick()
            if self.state is State.HELD:
                return self._held()
        except Stopped:
            if self.state is State.STARTING:  # nothing ran
                self.state = State.DONE
                return None
            self._end()
        return self._ending() if self.state is State.ENDING else None

    def _start(self) -> float | None:
        if not self._waits.poll():
            return POLL_S
        self._run_t0 = time.monotonic()  # the run's own wall time, start-up and the wait for subscribers excluded
        self._schedule = self._schedule or self._run_schedule()
        assert self.sim is not None
        self._clock_pub.publish(Clock(clock=to_msg(self.sim.now)))
        self.state = State.RUNNING
        return None

    def _tick(self) -> float | None:
        """Running: to the schedule's next instant once it is due (live mode),
        publishing what falls due there; a sync point saves the checkpoint and,
        in lockstep, holds the run."""
        sim, schedule, p = self.sim, self._schedule, self._p
        assert sim is not None and schedule is not None
        if sim.now >= schedule.end_s:
            self._end()
            return None
        target = schedule.target()
        if self._due is None:
            self._due = self._pacer.due(target, p["real_time_factor"], time.monotonic(), sim.now)
        if self._due is not None and (left := self._due - time.monotonic()) > 0:
            return min(left, PACE_POLL_S)
        self._due = None
        for report in (reports := sim.run_until(target)):
            self._publish_window(throughput_msg(report, self._run.run_id))
        if reports:
            self._status_pub.publish(station_status_msg(reports[-1].t_end, sim.station_states()))
        self._clock_pub.publish(Clock(clock=to_msg(target)))
        due = schedule.reached(target)
        if due.view:
            self._floor_pub.publish(floor_msg(target, sim))
        if due.sync is not None:
            if p["checkpoint_file"]:  # before the tuner's update: a resumed run waits for it again
                lifecycle.save(p["checkpoint_file"], sim, run_settings(p), schedule.to_dict(), self._planner.timeouts,
                               [serialize_message(m) for m in self._sent])
            if p["lockstep"]:
                self._hold = SyncHold(due.sync, p["wait_for_subscribers"], p["sync_timeout_s"],
                                      p["planner_timeout_s"], time.monotonic())
                self.state = State.HELD
                return self._held()
            schedule.synced()
        return self._served()

    def _served(self) -> float | None:
        """0 (serve what is pending, parameter sets) every SERVE_PERIOD_S between ticks, else None."""
        if time.monotonic() < self._serve_at:
            return None
        self._serve_at = time.monotonic() + SERVE_PERIOD_S
        return 0.0

    def _held(self) -> float | None:
        """Held at a sync point (:class:`fc_sim_node.sync.SyncHold`): /clock
        again every CLOCK_HOLD_S, warnings, RunError after ``sync_timeout_s``."""
        hold, schedule = self._hold, self._schedule
        assert hold is not None and schedule is not None
        facts = Facts(self._esc_stamp_s, self._throughput_pub.get_subscription_count(), self._p["hold"])
        if hold.released(facts):
            self._summary_readers = max(self._summary_readers, self._summary_pub.get_subscription_count())
            if self._resumed:
                self._take_tuned_values(hold.t_sync)
                self._resumed = False
            schedule.synced()
            self.state = State.RUNNING
            return self._served()
        if time.monotonic() >= hold.next_look_s:
            self._clock_pub.publish(Clock(clock=to_msg(hold.t_sync)))
            try:
                warning = hold.look(time.monotonic(), facts, self._p["planner_timeout_s"],
                                    lambda: self._publisher_of("/esc/state"))
            except SyncTimeout as err:
                self._diagnose("sync", DiagnosticStatus.ERROR, err.why)
                raise RunError(str(err)) from err
            if warning:
                self.get_logger().warning(warning)
                self._diagnose("sync", DiagnosticStatus.WARN, warning)
        return POLL_S

    def _end(self) -> None:
        """The run is over (its end, or a stop signal): the summary (``incomplete``
        says why when it stopped early), then the ending wait (:meth:`_ending`)."""
        self.state, p, sim = State.ENDING, self._p, self.sim
        assert sim is not None
        if not self.context.ok():
            self.state = State.DONE  # shut down from outside: nothing can be published
            return
        self.finished = sim.now >= (p["duration_s"] if p["duration_s"] > 0 else math.inf)
        if self.finished and p["checkpoint_file"]:  # the run is over: a later start with this file begins a new one
            os.remove(p["checkpoint_file"])
        why = self.incomplete()
        summary = lifecycle.summary(sim, self._run.run_id, self._planner.timeouts, time.monotonic() - self._run_t0,
                                    why, self._run.refused)
        self._summary_pub.publish(String(data=json.dumps(summary, default=str)))
        if why:
            self.get_logger().warning(f"{why}; the summary of its {summary.get('completed')} retrievals is on "
                                      "/sim_summary")
        else:
            self.get_logger().info(f"run finished at t={sim.now:g} s: {summary.get('completed')} retrievals")
        self._end_by = time.monotonic() + p["startup_timeout_s"]

    def _ending(self) -> float | None:
        """The summary and the windows' history die with this process: first wait
        (bounded) for as many readers of the summary as the run had and for hold
        to clear (a recorder respawned just now may not have subscribed yet; a
        stop signal ends this wait), then until every reader of the summary has
        acknowledged it (at most END_ACK_S). The last windows were sent before it
        to the same readers; their own acknowledgements come with DDS's periodic
        heartbeat (measured: 0.3 to over 1 s, against under 2 ms for the summary's)."""
        if not (self._summary_pub.get_subscription_count() >= self._summary_readers and not self._p["hold"]) \
                and not self.stop_signal and time.monotonic() <= self._end_by:
            return POLL_S
        if not self._summary_pub.wait_for_all_acked(Duration(seconds=END_ACK_S)):
            self.get_logger().warning(f"a reader of /sim_summary did not acknowledge it within {END_ACK_S:g} s "
                                      "(a reader that died, still matched until its lease ends?)")
        self.state = State.DONE
        return None

    def _publish_window(self, msg: Throughput) -> None:
        """One window on /throughput, kept with the last ones for the checkpoint."""
        self._throughput_pub.publish(msg)
        self._sent.append(msg)


def _spin(node: SimNode) -> None:
    """Alternate the executor and ``node.step()`` until the run is done (nothing is
    served before the simulation exists: a parameter set must reach it); SystemExit(3)
    when the run could not reach its end (see the module docstring)."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.state is not State.DONE and node.context.ok():
            wait = node.step()
            if wait is not None and node.sim is None:
                time.sleep(wait)
            elif wait is not None:
                executor.spin_once(timeout_sec=wait)
    except (RunError, PlannerUnavailable, WriteError) as err:
        if node.context.ok() and not node.stop_signal:  # else a signal stopped the run while it waited
            node.get_logger().error(str(err))
            raise SystemExit(3) from err
    except (KeyboardInterrupt, ExternalShutdownException, RuntimeError):
        if node.context.ok():
            raise
    if node.sim is not None and (why := node.incomplete()) is not None and node._p["require_full_run"]:
        print(f"fc_sim_node: error: {why}", file=sys.stderr, flush=True)
        raise SystemExit(3)


def main(args=None) -> int:
    return run_node("fc_sim_node", SimNode, spin=_spin, args=args, on_stop=lambda node, sig: node.request_stop(sig))


if __name__ == "__main__":
    sys.exit(main())
