"""Untrusted input: what the nodes refuse, and that a refusal changes nothing.

One group per fault: a /throughput window ending after sim time, a window
overlapping one already taken, a count beyond what the stations can pick, a
long gap in the windows, a bad ESC state or state_file, a law step that would
overflow, unknown or unparsable ``-p`` arguments, a map too large to build.
The tuner process tests use test_esc_node's stand-in floor (a node owning
``gamma``, a /throughput publisher) and tuner command line.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time

import pytest
from helpers.tuner_node import Floor, drain, tuner_process

from esc_tuner_node.esc import EscSettings, ExtremumSeeker, TunedParameter
from esc_tuner_node.intake import RATE_MARGIN, STALE_WARNED_EVERY, RefusalLog, Refused, WindowIntake
from esc_tuner_node.lockstep import MAX_HELD_REPLAY
from fc_sim_node.floor import MAX_BLOCKS, MAX_FLOOR_CELLS, FloorError, build_floor, load_floor

pytestmark = pytest.mark.faults


def row(t_start, t_end, completed=80):
    return {"t_start": float(t_start), "t_end": float(t_end), "completed": completed}


# --- windows: the intake (no ROS) -------------------------------------------

def test_a_window_ending_after_sim_time_waits_for_it_and_one_far_ahead_is_refused():
    intake = WindowIntake(since_s=0.0, horizon_s=300.0)
    for far in (60.0 + 1653 * 300.0, 5e9):  # the 1653 and 16.7 M updates the tuner used to replay
        taken, refused = intake.offer(row(far - 60.0, far), now_s=60.0)
        assert taken == [] and len(refused) == 1 and not refused[0].stale
        assert "after sim time t=60 s" in refused[0].reason
    # Just ahead (its /clock message not in yet): it waits, and is taken once sim time reaches it.
    assert intake.offer(row(0, 60), now_s=59.0) == ([], [])
    assert intake.release(59.5) == ([], [])
    assert intake.release(60.0) == ([row(0, 60)], [])
    # Before the first /clock (a tuner respawned while the simulator holds at a sync point) windows
    # that follow the last one taken by at most horizon_s are taken; one further ahead waits for sim
    # time, and is refused once sim time is known.
    intake = WindowIntake(since_s=600.0, horizon_s=300.0)
    assert intake.offer(row(1e6 - 60, 1e6), None) == ([], [])
    for t in (660.0, 720.0, 780.0, 840.0, 900.0, 960.0):  # the history replayed, up to the sync point and on
        assert intake.offer(row(t - 60, t), None) == ([row(t - 60, t)], [])
    taken, refused = intake.release(960.0)
    assert taken == [] and [r.window for r in refused] == [row(1e6 - 60, 1e6)]


def test_waiting_windows_are_bounded():
    intake = WindowIntake(since_s=0.0, horizon_s=1e9, max_waiting=3)
    for i in range(3):
        assert intake.offer(row(60 * i, 60 * (i + 1)), now_s=0.0) == ([], [])
    taken, refused = intake.offer(row(180, 240), now_s=0.0)
    assert taken == [] and "3 windows already wait" in refused[0].reason
    taken, refused = intake.offer(row(240, 300), now_s=1e4)  # due at once: taken, with the waiting ones
    assert [w["t_end"] for w in taken] == [60.0, 120.0, 180.0, 300.0] and refused == []


def test_a_window_overlapping_one_already_taken_is_refused():
    intake = WindowIntake(since_s=0.0, horizon_s=300.0)
    assert intake.offer(row(0, 60), 1e4) == ([row(0, 60)], [])
    for bad in (row(30, 90), row(0, 120), row(-10, 70)):
        taken, refused = intake.offer(bad, 1e4)
        assert taken == [] and "overlaps what was measured up to t=60 s" in refused[0].reason
    taken, refused = intake.offer(row(10, 50, 5), 1e4)
    assert taken == [] and refused[0].stale
    assert intake.offer(row(60, 120), 1e4) == ([row(60, 120)], [])  # the next one in line is taken


def test_a_window_beyond_what_the_stations_can_pick_is_refused():
    capacity = load_floor("MAP1").pick_capacity
    assert capacity == 16 * 3600.0 / 12.0
    intake = WindowIntake(since_s=0.0, horizon_s=300.0, pick_capacity=capacity)
    taken, refused = intake.offer(row(0, 60, 4_000_000_000), 1e4)
    assert taken == [] and "pick capacity of 4800 per hour" in refused[0].reason
    # A window right at the margin passes; one more retrieval is refused.
    at_margin = int(RATE_MARGIN * capacity * 60 / 3600)
    assert intake.offer(row(0, 60, at_margin), 1e4)[0] == [row(0, 60, at_margin)]
    assert intake.offer(row(60, 120, at_margin + 1), 1e4)[0] == []
    # A short window is judged over 60 s: one lucky second is not refused.
    assert intake.offer(row(60, 61, 5), 1e4)[0] == [row(60, 61, 5)]
    assert WindowIntake(0.0, 300.0).offer(row(0, 60, 4_000_000_000), 1e4)[0], "pick_capacity 0: no check"


def test_each_refusal_is_told_but_stale_windows_only_now_and_then():
    log = RefusalLog()
    stale = Refused(row(0, 60), "ends by t=60 s, already measured", stale=True)
    assert log.warnings([stale, Refused(row(30, 90), "overlaps"), stale]) == [
        "ignoring stale throughput windows (1 so far)", "ignoring a throughput window: overlaps"]
    said = log.warnings([stale] * (STALE_WARNED_EVERY - 2))
    assert said == [f"ignoring stale throughput windows ({STALE_WARNED_EVERY} so far)"]


# --- the ESC state (no ROS) ---------------------------------------------------

def _state() -> dict:
    s = ExtremumSeeker([TunedParameter("planner_node", "gamma", 0.0, 20.0, 8.0, 0.0007)],
                       EscSettings(warmup_s=0.0, nominal_windows=1))
    s.update(300.0, 100.0)
    s.update(600.0, 104.0)
    return json.loads(json.dumps(s.to_dict()))


def _set(d: dict, path: str, value):
    *keys, last = path.split(".")
    for k in keys:
        d = d[int(k)] if isinstance(d, list) else d[k]
    if isinstance(d, list):
        d[int(last)] = value
    else:
        d[last] = value


@pytest.mark.parametrize("path, value, field", [
    ("state.y_nom", 0.0, "state.y_nom"),                 # was: ZeroDivisionError in the next update
    ("state.y_nom", -104.0, "state.y_nom"),              # was: the law's sign silently flipped
    ("state.theta_hat.0", math.nan, "state.theta_hat[0]"),  # was: NaN, then 0 after the next step
    ("state.theta_hat.0", 5.0, "state.theta_hat[0]"),    # was: accepted
    ("state.theta_hat.0", "0.4", "state.theta_hat[0]"),
    ("state.envelope.0", 0.0, "state.envelope[0]"),
    ("state.xi_lp.0", math.inf, "state.xi_lp[0]"),
    ("state.y_prev", -1.0, "state.y_prev"),
    ("state.y_samples", [300.0], "state.y_samples"),      # y_nom is known already
    ("state.y_samples", "300", "state.y_samples"),
    ("state.y_samples", [-1.0], "state.y_samples must be > 0"),
    ("settings.nominal_windows", 0, "settings.nominal_windows"),
    ("settings.nominal_windows", 2.5, "settings.nominal_windows"),
    ("state.t_k_s", True, "state.t_k_s"),
    ("state.theta_hat", [0.4, 0.5], "state.theta_hat"),
    ("params.0.lower", "0", "params[0].lower"),
    ("params.0.integer", 1, "params[0].integer"),
    ("params.0.initial", 30.0, "params[0]"),
    ("settings.gain", None, "settings.gain"),
    ("settings.nominal_throughput", 0.0, "settings.nominal_throughput"),
    ("settings.extra", 1.0, "settings.extra"),
    ("version", 2, "version"),
])
def test_from_dict_refuses_a_bad_field_naming_it(path, value, field):
    d = _state()
    _set(d, path, value)
    with pytest.raises(ValueError, match=rf"^malformed ESC state: {re.escape(field)}"):
        ExtremumSeeker.from_dict(d)


def test_from_dict_refuses_a_state_for_other_parameters_and_takes_a_good_one_as_it_was():
    d = _state()
    with pytest.raises(ValueError, match=r"params: the state tunes \['gamma'\], not \['gamma', 'rho'\]"):
        ExtremumSeeker.from_dict(d, ["gamma", "rho"])
    with pytest.raises(ValueError, match="the state must be an object"):
        ExtremumSeeker.from_dict([d])
    assert ExtremumSeeker.from_dict(d, ["gamma"]).to_dict() == d


# --- overflow in the law (no ROS) ---------------------------------------------

@pytest.mark.parametrize("nominal, ys", [
    (1e-310, [6000.0]),              # y / y_nom overflows at once
    (1e-300, [0.0, 1.7e8, 1.7e8]),   # finite y_n each time, then the high-pass overflows
])
def test_a_step_that_would_overflow_is_refused_and_changes_nothing(nominal, ys):
    s = ExtremumSeeker([TunedParameter("planner_node", "gamma", 0.0, 20.0, 8.0, 0.0007)],
                       EscSettings(warmup_s=0.0, nominal_throughput=nominal))
    t = 0.0
    with pytest.raises(ValueError, match="overflows"):  # was: NaN, projected to 0
        for y in ys:
            before = s.to_dict()
            t += 300.0
            s.update(t, y)
    assert s.to_dict() == before  # never NaN, never projected to 0 or 1
    assert all(math.isfinite(v) for v in s.to_dict()["state"]["theta_hat"])
    s.hold(t)  # the caller closes the interval instead
    assert s.t_s == t and s.to_dict()["state"]["theta_hat"] == before["state"]["theta_hat"]


# --- maps (no ROS) ---------------------------------------------------------------

def _grid_map(rows, cols, size=5, lane=2):
    pitch = size + lane
    return {"floor": {"width_cells": lane + cols * pitch + lane, "height_cells": lane + 1 + rows * pitch + lane},
            "blocks": {"size_cells": size, "rows": rows, "cols": cols, "origin_cells": [lane, lane + 1],
                       "lane_cells": lane, "storage_density": 0.8},
            "stations": {"list": [{"position": [lane + 1, 0]}]}}


def test_a_2000_by_2000_block_grid_is_refused_before_anything_is_built():
    t0 = time.monotonic()
    with pytest.raises(FloorError, match=r"<map>: floor: 14004 x 14005 = 196126020 cells, more than the 1000000"):
        build_floor(_grid_map(2000, 2000))
    assert time.monotonic() - t0 < 1.0


def test_floor_and_block_grid_limits_are_named_and_admit_the_shipped_maps():
    with pytest.raises(FloorError, match=rf"blocks: 65 x 64 = 4160 blocks, more than the {MAX_BLOCKS} .*MAX_BLOCKS"):
        build_floor(_grid_map(65, 64, size=2, lane=1))  # 45,000 cells: inside the floor limit
    doc = _grid_map(2, 2)
    doc["floor"]["width_cells"] = MAX_FLOOR_CELLS // doc["floor"]["height_cells"] + 1
    with pytest.raises(FloorError, match="MAX_FLOOR_CELLS"):
        build_floor(doc)
    for name in ("MAP1", "MAP2", "MAP1_N1"):
        f = load_floor(name)
        assert f.width * f.height * 30 <= MAX_FLOOR_CELLS and f.n_blocks * 6 <= MAX_BLOCKS


# --- the tuner as a process ---------------------------------------------------

class SimFloor(Floor):
    """The stand-in floor with a /clock of its own, so the tuner runs on sim time."""

    def __init__(self, ctx):
        super().__init__(ctx)
        from rcl_interfaces.srv import ListParameters
        from rosgraph_msgs.msg import Clock

        self.Clock = Clock
        self.clock_pub = self.node.create_publisher(Clock, "/clock", 10)
        self.list_params = self.node.create_client(ListParameters, "/esc_tuner_node/list_parameters")

    def clock(self, t_s):
        from fc_ros.time import to_msg

        self.clock_pub.publish(self.Clock(clock=to_msg(t_s)))

    def answers_parameter_services(self, timeout_s):
        from rcl_interfaces.srv import ListParameters

        future = self.list_params.call_async(ListParameters.Request())
        deadline = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return future.done()


@pytest.fixture
def sim_floor(rclpy_context):
    f = SimFloor(rclpy_context)
    yield f
    f.executor.shutdown()
    f.node.destroy_node()


def _ready(floor):
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1
                     and floor.clock_pub.get_subscription_count() >= 1)


@pytest.mark.ros
def test_tuner_refuses_windows_after_sim_time_overlapping_or_impossible(sim_floor, start_tuner, tmp_path):
    state_file = tmp_path / "esc.json"
    tuner = start_tuner(state_file, {"use_sim_time": "true", "pick_capacity": "4800.0"})
    _ready(sim_floor)
    sim_floor.clock(60.0)
    first = sim_floor.step(60.0, 80)
    assert first.update_index == 1 and first.parameters[0].set_ok
    sim_floor.window(60.0 + 1653 * 60.0, 80)     # 1653 updates ahead of sim time
    sim_floor.window(1e9, 80)                     # 16.7 M updates ahead
    sim_floor.window(90.0, 80)                    # [30, 90] overlaps [0, 60]
    sim_floor.clock(120.0)
    sim_floor.window(120.0, 4_000_000_000)        # [60, 120]: 4e9 retrievals
    assert sim_floor.answers_parameter_services(3.0), "the tuner must keep serving its parameter services"
    second = sim_floor.step(120.0, 81)            # the real [60, 120]
    assert [s.header.stamp.sec for s in sim_floor.states] == [60, 120]
    assert second.update_index == 2 and second.throughput == pytest.approx(81 * 60.0)
    sim_floor.spin_until(lambda: json.loads(state_file.read_text())["state"]["t_k_s"] == 120.0)  # saved after
    assert json.loads(state_file.read_text())["state"]["y_nom"] == pytest.approx(80 * 60.0)
    out = drain(tuner)
    assert out.count("after sim time") == 2 and "overlaps" in out and "pick capacity" in out


@pytest.mark.ros
def test_a_long_gap_in_the_windows_is_skipped_in_one_hold(sim_floor, start_tuner, tmp_path):
    tuner = start_tuner(tmp_path / "esc.json", {"use_sim_time": "true"})
    _ready(sim_floor)
    t_end = 100_020.0  # 1666 intervals of 60 s with no window before this one
    sim_floor.clock(t_end)
    sim_floor.window(t_end, 80)
    sim_floor.spin_until(lambda: sim_floor.states and sim_floor.states[-1].header.stamp.sec == int(t_end))
    last = sim_floor.states[-1]
    assert last.update_index == 1667 and last.parameters[0].set_ok
    out = drain(tuner)
    assert "1666 updates skipped in one hold" in out and out.count("held") <= MAX_HELD_REPLAY


@pytest.mark.ros
def test_an_overflowing_step_holds_and_saves_nothing(sim_floor, start_tuner, tmp_path):
    state_file = tmp_path / "esc.json"
    tuner = start_tuner(state_file, {"nominal_throughput": "1e-300"})  # rcl reads no subnormal number
    sim_floor.spin_until(lambda: sim_floor.gamma() == 8.0 and sim_floor.pub.get_subscription_count() >= 1)
    held = sim_floor.step(60.0, 4_000_000)  # 2.4e8 per hour: 2.4e308 normalised
    p = held.parameters[0]
    assert not p.set_ok and "law step refused" in p.reason and "overflows" in p.reason
    assert p.theta_hat == pytest.approx(0.4) and sim_floor.gamma() == 8.0
    assert not state_file.exists()
    assert "held: law step at t=0 s overflows" in drain(tuner)


def _nominal_zero(d):
    d["state"]["y_nom"] = 0.0


@pytest.mark.ros
@pytest.mark.parametrize("spoil, why", [
    (_nominal_zero, "malformed ESC state: state.y_nom (the nominal throughput) must be > 0, got 0.0"),
    (lambda d: d.update(sent=[3]), "sent must be a list of strings (serialized /esc/state messages, base64)"),
    (lambda d: d.update(sent=["AAEAAP8="]), "saved message 0 does not decode as EscState"),
], ids=["law state", "sent not strings", "sent not a message"])
def test_tuner_refuses_to_start_on_a_bad_state_file(tmp_path, spoil, why):
    state_file = tmp_path / "esc.json"
    d = _state()
    d["params"][0]["node"] = "stand_in"
    spoil(d)
    state_file.write_text(json.dumps(d))
    proc = tuner_process(state_file, {"set_timeout_s": "1.0"})
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"esc_tuner_node: cannot resume from {state_file}: {why}"), out


# --- -p arguments -------------------------------------------------------------

def _start(module, *ros_args):
    """Run a node's main to its end (or 60 s) and return (exit code, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", module, "--ros-args", *ros_args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"{module} started despite {ros_args}")
    return proc.returncode, err


@pytest.mark.ros
@pytest.mark.parametrize("module, arg, message", [
    ("planner_node.node", "gama:=12.0", "planner_node: unknown parameter gama (did you mean gamma?)"),
    ("fc_sim_node.node", "robot:=50", "fc_sim_node: unknown parameter robot (did you mean robots?)"),
    ("esc_tuner_node.node", "gamma.uper:=5.0",
     "esc_tuner_node: unknown parameter gamma.uper (did you mean gamma.upper or gamma.lower or gamma.node?)"),
])
def test_an_unknown_parameter_is_a_startup_error_naming_close_matches(module, arg, message):
    code, err = _start(module, "-p", arg, "-p", "set_timeout_s:=1.0" if "tuner" in module else "use_sim_time:=false")
    assert code == 2 and err.strip().splitlines() == [message]


@pytest.mark.ros
def test_an_unknown_name_with_no_close_match_lists_the_declared_ones_and_bad_syntax_is_one_line():
    code, err = _start("planner_node.node", "-p", "nosuch:=1")
    assert code == 2 and err.strip() == (
        "planner_node: unknown parameter nosuch; planner_node declares alpha, beta, gamma, max_expansions, max_lifted, "
        "service_name, start_type_description_service, time_budget_ms, use_sim_time")
    code, err = _start("planner_node.node", "-p", "gamma:=[1,")
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == ("planner_node: failed to initialize rcl: Couldn't parse parameter "
                                            "override rule: '-p gamma:=[1,'. Error: Error parsing an event")


@pytest.mark.ros
def test_a_tuner_frozen_while_a_set_is_answered_takes_the_answer(sim_floor, start_tuner, tmp_path):
    """Time the tuner itself was stopped does not count against the node it asked."""
    import os
    import signal

    from rcl_interfaces.msg import SetParametersResult

    tuner = start_tuner(tmp_path / "esc.json", {"set_timeout_s": "3.0"})
    sim_floor.spin_until(lambda: sim_floor.gamma() == 8.0 and sim_floor.pub.get_subscription_count() >= 1)
    stopped: list[float] = []

    def stop_the_tuner(_params):  # the tuner's set has come: stop it before it gets the answer
        if not stopped:
            os.kill(tuner.pid, signal.SIGSTOP)
            stopped.append(time.monotonic())
        return SetParametersResult(successful=True)

    sim_floor.node.add_on_set_parameters_callback(stop_the_tuner)
    sim_floor.window(60.0, 80)
    sim_floor.spin_until(lambda: stopped)  # stand_in answers while the tuner is stopped
    while time.monotonic() < stopped[0] + 3.5:  # stopped beyond set_timeout_s since the set was sent
        sim_floor.executor.spin_once(timeout_sec=0.05)
    os.kill(tuner.pid, signal.SIGCONT)
    sim_floor.spin_until(lambda: sim_floor.states and sim_floor.states[-1].header.stamp.sec == 60)
    state = sim_floor.states[-1].parameters[0]
    assert state.set_ok, state.reason
    assert sim_floor.gamma() == pytest.approx(state.applied_raw)
