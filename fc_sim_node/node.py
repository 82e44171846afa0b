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
"""

from __future__ import annotations

import json
import math
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from fc_digout.plan import DigoutRequest, Plan
from fc_ros.launch import StartupError, run_node
from fc_ros.params import ParamSpec, declare, values
from fc_ros.qos import LATCHED_QOS, THROUGHPUT_QOS
from fc_ros.time import to_msg, to_s
from fc_sim_node.floor import FloorError, load_floor
from fc_sim_node.floor_view import floor_markers
from fc_sim_node.simulation import ScenarioEvent, SimConfig, Simulation, WindowReport
from msgs_schema.msg import EscState, StationState, StationStatus, Throughput
from msgs_schema.srv import PlanDigout
from planner_node.messages import plan_from_response, request_to_msg

PARAMS = (
    ParamSpec("map", "MAP1", "Map name (MAP1, MAP2, MAP1_N1) or path to a map YAML", read_only=True),
    ParamSpec("robots", 300, "Number of robots", 1, 100_000, read_only=True),
    ParamSpec("seed", 1, "Random seed of the run", 0, 2**31 - 1, read_only=True),
    ParamSpec("duration_s", 28_800.0, "Sim seconds to run; 0 runs until stopped", 0.0, 1e8, read_only=True),
    ParamSpec("rho", 2.0, "Queue scale: each station queues up to round(rho * nominal) requests", 0.1, 10.0),
    ParamSpec("real_time_factor", 1.0, "Sim seconds per wall second; 0 runs as fast as possible", 0.0, 1e6),
    ParamSpec("lockstep", False, "Hold sim time at each sync point until /esc/state for it arrives", read_only=True),
    ParamSpec("sync_period_s", 300.0, "Sim seconds between lockstep sync points", 1.0, 86_400.0, read_only=True),
    ParamSpec("sync_timeout_s", 60.0, "Wall seconds to wait at a sync point before stopping with an error",
              0.1, 86_400.0),
    ParamSpec("window_s", 60.0, "Sim seconds per throughput window", 1.0, 3600.0, read_only=True),
    ParamSpec("clock_period_s", 1.0, "Sim seconds between /clock messages", 0.01, 3600.0, read_only=True),
    ParamSpec("planner_service", "/plan_digout", "PlanDigout service to ask for digouts", read_only=True),
    ParamSpec("planner_timeout_s", 30.0, "Wall seconds to wait for the planner service", 0.1, 3600.0),
    ParamSpec("wait_for_subscribers", 0, "Start once /throughput has this many subscribers", 0, 100, read_only=True),
    ParamSpec("logout_fraction", 0.0, "Fraction of stations that log off (RQ4); 0 = none", 0.0, 1.0, read_only=True),
    ParamSpec("logout_time_s", -1.0, "When they log off; < 0 draws it uniformly in 150-250 min", -1.0, 1e8,
              read_only=True),
    ParamSpec("login_time_s", -1.0, "When they log back on; < 0 never", -1.0, 1e8, read_only=True),
    ParamSpec("floor_view_period_s", 0.0, "Sim seconds between /floor_markers messages; 0 = off",
              0.0, 86_400.0, read_only=True),
    ParamSpec("unladen_in_lanes", True, "Model: unladen robots drive between blocks through the lanes",
              read_only=True),
    ParamSpec("shuffle_helpers", True, "Model: a helper robot does a shuffled put-away's shifts", read_only=True),
    ParamSpec("zipf_s", 0.5, "Model: skew of pod demand (Zipf exponent over pod popularity)", 0.0, 5.0,
              read_only=True),
)


class RunError(Exception):
    """The run cannot go on (planner gone, tuner silent in lockstep)."""


def throughput_msg(r: WindowReport) -> Throughput:
    return Throughput(
        window_start=to_msg(r.t_start),
        window_end=to_msg(r.t_end),
        completed=r.completed,
        rate_per_hour=float(r.rate_per_hour),
        station_ids=list(r.station_ids),
        station_completed=[int(c) for c in r.station_completed],
        rho=float(r.rho),
        queue_limit=int(r.queue_limit),
        mean_retrieval_time_s=float(r.mean_retrieval_time_s),
        digs_per_retrieval=float(r.digs_per_retrieval),
        slides_per_retrieval=float(r.slides_per_retrieval),
        station_utilisation=float(r.station_utilisation),
        lane_occupancy=float(r.lane_occupancy),
        robot_state_names=list(r.robot_state_names),
        robot_state_counts=[int(c) for c in r.robot_state_counts],
    )


def scenario_events(p: dict) -> list[ScenarioEvent]:
    """Station logout/login events from the node's parameters."""
    if p["logout_fraction"] <= 0.0:
        return []
    t_out = p["logout_time_s"]
    events = [ScenarioEvent("logout", p["logout_fraction"], t_out if t_out >= 0 else None)]
    if p["login_time_s"] >= 0:
        events.append(ScenarioEvent("login", 1.0, p["login_time_s"]))
    return events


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
        config = SimConfig(robots=p["robots"], seed=p["seed"], rho=p["rho"], window_s=p["window_s"],
                           events=scenario_events(p), unladen_in_lanes=p["unladen_in_lanes"],
                           shuffle_helpers=p["shuffle_helpers"], zipf_s=p["zipf_s"])
        self.sim = Simulation(floor, config, self._plan)
        self._p = p
        self.add_post_set_parameters_callback(self._on_params_set)

        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)
        # Plans are awaited on a node of their own: its wait set holds one client, not
        # this node's services and topics, which makes each round trip cheaper.
        self._plan_node = rclpy.create_node("fc_sim_node_planner_client", context=self.context,
                                            start_parameter_services=False, enable_rosout=False)
        self._plan_executor = SingleThreadedExecutor(context=self.context)
        self._plan_executor.add_node(self._plan_node)
        self._planner = self._plan_node.create_client(PlanDigout, p["planner_service"])
        self._clock_pub = self.create_publisher(Clock, "/clock", 10)
        self._throughput_pub = self.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        self._status_pub = self.create_publisher(StationStatus, "/station_status", 10)
        self._summary_pub = self.create_publisher(String, "/sim_summary", LATCHED_QOS)
        self._floor_pub = self.create_publisher(MarkerArray, "/floor_markers", 1)
        self._esc_stamp_s = -math.inf
        self.create_subscription(EscState, "/esc/state", self._on_esc_state, LATCHED_QOS)
        self._pace_anchor = None

    def destroy_node(self) -> None:
        self._plan_executor.shutdown()
        self._plan_node.destroy_node()
        super().destroy_node()

    # --- parameters and inputs -------------------------------------------------
    def _on_params_set(self, params) -> None:
        for param in params:
            if param.name == "rho":
                self.sim.set_rho(param.value)
            elif param.name == "real_time_factor":
                self._pace_anchor = None  # re-anchor pacing at the new rate
        self._p = values(self, PARAMS)

    def _on_esc_state(self, msg: EscState) -> None:
        self._esc_stamp_s = max(self._esc_stamp_s, to_s(msg.header.stamp))

    # --- planner over ROS ----------------------------------------------------
    def _plan(self, request: DigoutRequest) -> Plan:
        future = self._planner.call_async(request_to_msg(request))
        self._spin_until(future.done, self._p["planner_timeout_s"],
                         f"planner service {self._p['planner_service']} did not answer", self._plan_executor)
        return plan_from_response(future.result())

    def _spin_until(self, condition, timeout_s: float, what: str, executor=None) -> None:
        """Serve callbacks (this node's, or ``executor``'s) until ``condition()``; RunError after ``timeout_s``."""
        executor = executor or self._executor
        deadline = time.monotonic() + timeout_s
        while not condition():
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline:
                raise RunError(f"{what} within {timeout_s:g} s")

    # --- the run loop ------------------------------------------------------
    def _wait_for_start(self) -> None:
        if not self._planner.wait_for_service(timeout_sec=self._p["planner_timeout_s"]):
            raise RunError(f"planner service {self._p['planner_service']} not available")
        need = self._p["wait_for_subscribers"]
        self._spin_until(lambda: self._throughput_pub.get_subscription_count() >= need,
                         self._p["planner_timeout_s"], f"{need} subscribers on /throughput did not appear")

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
            self._executor.spin_once(timeout_sec=min(left, 0.05))

    def _publish_windows(self, reports: list[WindowReport]) -> None:
        for report in reports:
            self._throughput_pub.publish(throughput_msg(report))
        if reports:
            self._publish_status(reports[-1].t_end)

    def _publish_status(self, t_s: float) -> None:
        msg = StationStatus()
        msg.header.stamp = to_msg(t_s)
        msg.stations = [
            StationState(id=s.id, online=s.online, queue_limit=s.queue_limit, requests_queued=s.requests_queued,
                         robots_waiting=s.robots_waiting, served=s.served, utilisation=float(s.utilisation))
            for s in self.sim.station_states()
        ]
        self._status_pub.publish(msg)

    def _publish_floor(self, t_s: float) -> None:
        """The floor as markers, positions in metres."""
        m = self.sim.floor.cell_m
        snap = self.sim.floor_snapshot()
        scaled = {
            "blocks": [(x * m, y * m, w * m, h * m) for x, y, w, h in snap["blocks"]],
            "pods": [(x * m, y * m) for x, y in snap["pods"]],
            "robots": [(x * m, y * m, laden) for x, y, laden in snap["robots"]],
            "stations": [(x * m, y * m, online) for x, y, online in snap["stations"]],
        }
        self._floor_pub.publish(floor_markers(scaled, to_msg(t_s)))

    def run(self) -> None:
        """Run to ``duration_s`` (or until shut down), then publish the summary."""
        p = self._p
        self._wait_for_start()
        end_s = p["duration_s"] if p["duration_s"] > 0 else math.inf
        clock_period, sync_period = p["clock_period_s"], p["sync_period_s"]
        next_clock, next_sync = clock_period, sync_period
        view_period = p["floor_view_period_s"]
        next_view = 0.0 if view_period > 0 else math.inf
        self._clock_pub.publish(Clock(clock=to_msg(0.0)))
        next_spin_wall = 0.0
        while self.context.ok() and self.sim.now < end_s:
            target = min(next_clock, end_s)
            if p["lockstep"]:
                target = min(target, next_sync)
            self._pace(target)
            self._publish_windows(self.sim.run_until(target))
            self._clock_pub.publish(Clock(clock=to_msg(target)))
            if target >= next_view - 1e-9:
                self._publish_floor(target)
                next_view += view_period
            if target >= next_clock - 1e-9:
                next_clock += clock_period
            if p["lockstep"] and target >= next_sync - 1e-9:
                self._spin_until(lambda t=next_sync: self._esc_stamp_s >= t - 1e-6, self._p["sync_timeout_s"],
                                 f"no /esc/state for sync point t={next_sync:g} s")
                next_sync += sync_period
            if time.monotonic() >= next_spin_wall:  # serve parameter sets between ticks, 50 times a second
                self._executor.spin_once(timeout_sec=0.0)
                next_spin_wall = time.monotonic() + 0.02
        self._summary_pub.publish(String(data=json.dumps(self.sim.summary(), default=str)))
        done = self.sim.summary().get("completed")
        self.get_logger().info(f"run finished at t={self.sim.now:g} s: {done} retrievals")
        # Give subscribers (recorder, harness) a moment to take the last messages.
        linger_end = time.monotonic() + 1.0
        while time.monotonic() < linger_end and self.context.ok():
            self._executor.spin_once(timeout_sec=0.05)


def _spin(node: SimNode) -> None:
    try:
        node.run()
    except RunError as err:
        node.get_logger().error(str(err))
        raise SystemExit(3) from err


def main(args=None) -> int:
    return run_node("fc_sim_node", SimNode, spin=_spin, args=args)


if __name__ == "__main__":
    sys.exit(main())
