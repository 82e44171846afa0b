"""ROS 2 adapter for the FC simulator: the :class:`~fc_sim_node.runner.Port`
of its run (:class:`~fc_sim_node.runner.Runner`, driven by :func:`fc_sim_node.spin.spin`).

Publishes ``/clock``, ``/throughput`` (msgs_schema/Throughput, a window each
``window_s``) with ``/station_status``, ``/floor_markers``, ``/diagnostics``
(what delays or stops the run) and, when the run ends, ``/sim_summary``
(std_msgs/String, JSON); takes ``/esc/state`` and its run-time parameters
(:mod:`fc_sim_node.params`); plans each digout through the ``PlanDigout``
service. How a run goes: docs/simulator.md "The node"; what bounds each
wait and how a respawned node resumes: docs/faults.md.

Exit codes: 0 when the run reached ``duration_s`` or a signal stopped it; 2
when the node refused to start; 3 when it could not finish: the planner or
the tuner stopped answering, or, with ``require_full_run`` (fc-run sets it:
it asked for the whole run), a signal stopped it before ``duration_s``.
"""

from __future__ import annotations

import json
import math
import os
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from fc_digout.client import PlannerClient
from fc_ros.history import History
from fc_ros.launch import run_node
from fc_ros.params import declare, values
from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import to_msg, to_s
from fc_sim_node import lifecycle
from fc_sim_node.floor import load_floor
from fc_sim_node.messages import diagnostic_msg, floor_msg, station_status_msg, throughput_msg
from fc_sim_node.params import PARAMS, aged_floor_settings, run_settings, scenario_events
from fc_sim_node.runner import Runner
from fc_sim_node.simulation import SimConfig, Simulation
from fc_sim_node.spin import spin
from fc_sim_node.sync import Facts, tuner_name
from msgs_schema.msg import EscState, StationStatus, Throughput

END_ACK_S = 1.0
"""Wall seconds the simulator waits at its end for the readers of its summary to acknowledge it."""


class SimNode(Node):
    """Runs the simulation (``self.run``) and publishes what it measures."""

    def __init__(self, **kwargs):
        super().__init__("fc_sim_node", **kwargs)
        declare(self, PARAMS)
        self._p = p = values(self, PARAMS)
        floor = load_floor(p["map"])  # a FloorError is a ValueError: run_node refuses to start (exit 2)
        config = SimConfig.from_params(p, scenario_events(p))
        self._filter = RunFilter(p["run_id"], self._warn_foreign)
        self._last_esc: EscState | None = None
        self._esc_stamp_s = -math.inf
        self._resumed = False  # until the first sync point after a resume
        self._summary_readers = 0  # most /sim_summary subscribers seen at a sync point
        self._planner = PlannerClient(
            self.context, p["planner_service"], p["planner_timeout_s"], p["planner_outage_s"],
            warn=self.get_logger().warning, diagnose=lambda level, why: self._diagnose("planner", level, why),
            now_s=self._sim_now, check_stop=lambda: self.run.check_stop())
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._throughput_pub = self.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        self._sent = History(Throughput, THROUGHPUT_QOS.depth)  # its history, for the checkpoint
        self._status_pub = self.create_publisher(StationStatus, "/station_status", 10)
        self._summary_pub = self.create_publisher(String, "/sim_summary", LATCHED_QOS)
        self._floor_pub = self.create_publisher(MarkerArray, "/floor_markers", 1)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(EscState, "/esc/state", self._on_esc_state, LATCHED_QOS)
        self.add_post_set_parameters_callback(self._on_params_set)
        resuming = bool(p["checkpoint_file"]) and os.path.exists(p["checkpoint_file"])
        self.run = Runner(self, lambda: self._p, floor, config, self._planner.plan, resuming=resuming,
                          run=run_settings(p), aged=aged_floor_settings(p))

    def destroy_node(self) -> None:
        self._planner.destroy()
        super().destroy_node()

    # --- parameters and inputs -------------------------------------------------
    def _on_params_set(self, params) -> None:
        self._p = values(self, PARAMS)
        self.run.parameters_set({param.name: param.value for param in params})
        self._planner.timeout_s, self._planner.outage_s = self._p["planner_timeout_s"], self._p["planner_outage_s"]

    def _warn_foreign(self, other: str) -> None:
        why = (f"ignoring /esc/state of run {other!r}: this run is {self._filter.run_id!r} "
               "(another run's tuner on this domain?)")
        self.get_logger().warning(why)
        self._diagnose("run_id", DiagnosticStatus.WARN, why)

    def _on_esc_state(self, msg: EscState) -> None:
        if self._filter.admits(msg.run_id) and to_s(msg.header.stamp) >= self._esc_stamp_s:
            self._esc_stamp_s, self._last_esc = to_s(msg.header.stamp), msg

    def _sim_now(self) -> float:
        """Sim time; 0 while the simulation is being built (aged)."""
        return self.run.sim.now if self.run.sim is not None else 0.0

    def _diagnose(self, what: str, level: bytes, message: str) -> None:
        """One status on ``/diagnostics``, named ``fc_sim_node: <what>``, stamped with sim time."""
        self._diag_pub.publish(diagnostic_msg(what, level, message, self._sim_now(), self.get_fully_qualified_name(),
                                              self._planner.timeouts))

    # --- the run's Port (fc_sim_node.runner) -----------------------------------
    def planner_ready(self) -> bool:
        return self._planner.ready()

    def subscribers(self) -> int:
        return self._throughput_pub.get_subscription_count()

    def facts(self) -> Facts:
        return Facts(self._esc_stamp_s, self.subscribers(), self._p["hold"])

    def info(self, message: str) -> None:
        self.get_logger().info(message)

    def resumed(self, resumed: lifecycle.Resumed) -> None:
        """The windows the process this one replaces had published last, again (the
        history a respawned recorder that had not subscribed yet would have got from
        it), and the parameters as the tuner last set them on the simulation."""
        path = self._p["checkpoint_file"]
        try:
            sent = History.load(Throughput, resumed.sent, THROUGHPUT_QOS.depth)
        except ValueError as err:
            raise lifecycle.CannotStart(f"cannot resume from {path}: {err}") from err
        self._planner.timeouts = resumed.planner_timeouts
        for msg in sent:
            self._publish_window(msg)
        tuned = lifecycle.tuned_values(resumed.sim)
        self.set_parameters([Parameter(n, value=v) for n, v in tuned.items()])  # the node's: run.sim is not set yet
        self._resumed = True
        self.info(f"resumed from {path} at t={resumed.sim.now:g} s")

    def publish_clock(self, t_s: float) -> None:
        self._clock_pub.publish(Clock(clock=to_msg(t_s)))

    def _publish_window(self, msg: Throughput) -> None:
        """One window on /throughput, kept with the last ones for the checkpoint."""
        self._throughput_pub.publish(msg)
        self._sent.append(msg)

    def publish_windows(self, reports, stations) -> None:
        for report in reports:
            self._publish_window(throughput_msg(report, self._filter.run_id))
        if reports:
            self._status_pub.publish(station_status_msg(reports[-1].t_end, stations))

    def publish_view(self, t_s: float, sim: Simulation) -> None:
        self._floor_pub.publish(floor_msg(t_s, sim))

    def save_checkpoint(self, sim: Simulation, loop: dict) -> None:
        lifecycle.save(self._p["checkpoint_file"], sim, run_settings(self._p), loop, self._planner.timeouts,
                       self._sent.encoded())

    def synced(self, t_sync: float) -> None:
        self._summary_readers = max(self._summary_readers, self._summary_pub.get_subscription_count())
        if self._resumed and (msg := self._last_esc) is not None:  # what the tuner applied here for t_sync
            applied = lifecycle.applied_on(self.get_name(), to_s(msg.header.stamp), msg.parameters, t_sync)
            changed = [Parameter(n, value=v) for n, v in applied.items()
                       if self.has_parameter(n) and self.get_parameter(n).value != v]
            if changed:
                self.set_parameters(changed)
                self.info(f"took {', '.join(f'{c.name}={c.value:g}' for c in changed)} from /esc/state "
                          f"for t={t_sync:g} s")
        self._resumed = False

    def report_sync(self, message: str, error: bool) -> None:
        if not error:  # an error is logged as the run stops
            self.get_logger().warning(message)
        self._diagnose("sync", DiagnosticStatus.ERROR if error else DiagnosticStatus.WARN, message)

    def tuner(self) -> str:
        infos = self.get_publishers_info_by_topic("/esc/state")
        return tuner_name(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)

    def publish_summary(self, sim: Simulation, incomplete: str | None, run_wall_s: float) -> None:
        summary = lifecycle.summary(sim, self._filter.run_id, self._planner.timeouts, run_wall_s, incomplete,
                                    self._filter.refused)
        self._summary_pub.publish(String(data=json.dumps(summary, default=str)))
        done = summary.get("completed")
        if incomplete:
            self.get_logger().warning(f"{incomplete}; the summary of its {done} retrievals is on /sim_summary")
        else:
            self.info(f"run finished at t={sim.now:g} s: {done} retrievals")

    def summary_read(self) -> bool:
        return self._summary_pub.get_subscription_count() >= self._summary_readers and not self._p["hold"]

    def wait_acked(self) -> None:
        """The last windows went before the summary to the same readers; their acknowledgements come
        with DDS's periodic heartbeat (measured: 0.3 to over 1 s, against under 2 ms for the summary's)."""
        if not self._summary_pub.wait_for_all_acked(Duration(seconds=END_ACK_S)):
            self.get_logger().warning(f"a reader of /sim_summary did not acknowledge it within {END_ACK_S:g} s "
                                      "(a reader that died, still matched until its lease ends?)")

    def ok(self) -> bool:
        return self.context.ok()


def main(args=None) -> int:
    return run_node("fc_sim_node", SimNode, spin=lambda node: spin(node, node.run), args=args,
                    on_stop=lambda node, sig: node.run.stop(sig))


if __name__ == "__main__":
    sys.exit(main())
