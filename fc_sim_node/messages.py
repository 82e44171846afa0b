"""The simulator's ROS messages: a throughput window, the stations' status, the floor view, a diagnostic."""

from __future__ import annotations

from collections.abc import Iterable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from visualization_msgs.msg import MarkerArray

from fc_ros.time import to_msg
from fc_sim_node.floor_view import floor_markers
from fc_sim_node.metrics import StationSnapshot
from fc_sim_node.simulation import Simulation, WindowReport
from msgs_schema.msg import StationState, StationStatus, Throughput


def throughput_msg(r: WindowReport, run_id: str = "") -> Throughput:
    return Throughput(
        run_id=run_id,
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


def station_status_msg(t_s: float, stations: Iterable[StationSnapshot]) -> StationStatus:
    msg = StationStatus()
    msg.header.stamp = to_msg(t_s)
    msg.stations = [
        StationState(id=s.id, online=s.online, queue_limit=s.queue_limit, requests_queued=s.requests_queued,
                     robots_waiting=s.robots_waiting, served=s.served, utilisation=float(s.utilisation))
        for s in stations
    ]
    return msg


def floor_msg(t_s: float, sim: Simulation) -> MarkerArray:
    """The floor as markers, positions in metres."""
    m = sim.floor.cell_m
    snap = sim.floor_snapshot()
    scaled = {
        "blocks": [(x * m, y * m, w * m, h * m) for x, y, w, h in snap["blocks"]],
        "pods": [(x * m, y * m) for x, y in snap["pods"]],
        "robots": [(x * m, y * m, laden) for x, y, laden in snap["robots"]],
        "stations": [(x * m, y * m, online) for x, y, online in snap["stations"]],
    }
    return floor_markers(scaled, to_msg(t_s))


def diagnostic_msg(what: str, level: bytes, message: str, t_s: float, hardware_id: str,
                   planner_timeouts: int) -> DiagnosticArray:
    """One status named ``fc_sim_node: <what>``, stamped with sim time ``t_s``."""
    msg = DiagnosticArray()
    msg.header.stamp = to_msg(t_s)
    msg.status = [DiagnosticStatus(level=level, name=f"fc_sim_node: {what}", message=message,
                                   hardware_id=hardware_id,
                                   values=[KeyValue(key="sim_time_s", value=f"{t_s:g}"),
                                           KeyValue(key="planner_timeouts", value=str(planner_timeouts))])]
    return msg
