"""The nodes as processes: ament index entries, parameters through the
standard services, the planner service."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fc_harness import cli

NODES = ("fc_sim_node", "planner_node", "esc_tuner_node")


@pytest.mark.parametrize("pkg", NODES)
def test_ros2_run_finds_each_node(pkg):
    """`ros2 run <pkg> <pkg>` needs the package marker, package.xml and lib/<pkg>/<pkg>."""
    prefix = Path(sys.prefix)
    assert (prefix / "share/ament_index/resource_index/packages" / pkg).is_file()
    assert (prefix / "share" / pkg / "package.xml").is_file()
    exe = prefix / "lib" / pkg / pkg
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert f"from {pkg}.node import main" in exe.read_text()


@pytest.fixture
def planner():
    proc = subprocess.Popen([sys.executable, "-m", "planner_node.node"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    yield proc
    proc.terminate()
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


@pytest.mark.ros
def test_planner_parameters_and_service(planner, capsys):
    from msgs_schema.srv import PlanDigout

    session = cli._Session()
    try:
        assert cli.param_get(session, "/planner_node", "gamma") == 0
        assert capsys.readouterr().out.strip() == "8.0"
        # An integer for a float parameter is accepted, as ros2 param set users expect.
        assert cli.param_set(session, "/planner_node", "gamma", "12") == 0
        assert cli.param_set(session, "/planner_node", "gamma", "25.0") == 1
        err = capsys.readouterr().err
        assert "out of range" in err and "gamma" in err
        assert cli.param_set(session, "/planner_node", "alpha", ".nan") == 1
        err = capsys.readouterr().err
        assert "alpha" in err and "nan" in err
        assert cli.param_get(session, "/planner_node", "gamma") == 0
        assert capsys.readouterr().out.strip() == "12.0"

        # 3x3 block, target in the middle, one free corner: the plan uses the new gamma.
        req = PlanDigout.Request(rows=3, cols=3, occupancy=[0, 1, 2, 3, 4, 5, 6, 7, -1], target_pod=4)
        res = session.call(PlanDigout, "/plan_digout", req)
        assert res.status == PlanDigout.Response.STATUS_OK, res.reason
        assert res.gamma == 12.0
        assert res.cost == pytest.approx(res.alpha * res.n_slide + res.beta * res.n_lift + res.gamma * res.n_dig)
        assert res.lower_bound == res.cost  # optimal: proven so
        # A search the budget stops answers its best plan and a proven bound below it.
        assert cli.param_set(session, "/planner_node", "max_expansions", "100") == 0
        dense = PlanDigout.Request(rows=8, cols=8, occupancy=[-1, *range(1, 63), -1], target_pod=36)
        cut = session.call(PlanDigout, "/plan_digout", dense)
        assert cut.status == PlanDigout.Response.STATUS_BUDGET_EXHAUSTED, cut.reason
        assert 0 < cut.lower_bound <= cut.cost and "x optimum" in cut.reason
        # The multi-robot model, switched on at run time, finds a cheaper plan (7 -> 5).
        for name, value in (("alpha", "0.0"), ("beta", "1.0"), ("gamma", "20.0"), ("max_expansions", "2000")):
            assert cli.param_set(session, "/planner_node", name, value) == 0
        pair = PlanDigout.Request(rows=2, cols=4, occupancy=[-1, 0, 1, 2, 3, 4, -1, 5], target_pod=3,
                                  boundary=[False, False, False, True, False, False, False, True])
        assert session.call(PlanDigout, "/plan_digout", pair).cost == 7.0
        assert cli.param_set(session, "/planner_node", "max_lifted", "2") == 0
        assert session.call(PlanDigout, "/plan_digout", pair).cost == 5.0
        assert cli.param_set(session, "/planner_node", "max_lifted", "0") == 1
        assert "max_lifted" in capsys.readouterr().err
        assert cli.topic_list(session, with_types=True) == 0
        assert "/parameter_events [rcl_interfaces/msg/ParameterEvent]" in capsys.readouterr().out
        bad = session.call(PlanDigout, "/plan_digout", PlanDigout.Request(rows=3, cols=3, occupancy=[0], target_pod=0))
        assert bad.status == PlanDigout.Response.STATUS_BAD_REQUEST and bad.reason and math.isnan(bad.lower_bound)
    finally:
        session.close()
    assert planner.poll() is None, "the planner must survive bad requests"


@pytest.mark.ros
@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_node_stops_cleanly_on_signal(signal_name):
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "planner_node.node"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    session = cli._Session()
    try:
        assert cli.param_get(session, "/planner_node", "alpha") == 0  # up and serving
    finally:
        session.close()
    t0 = time.monotonic()
    proc.send_signal(getattr(signal, signal_name))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "Traceback" not in out
    print(f"{signal_name}: stopped in {time.monotonic() - t0:.2f} s")


@pytest.mark.ros
def test_bad_startup_parameter_is_refused():
    proc = subprocess.run([sys.executable, "-m", "planner_node.node", "--ros-args", "-p", "gamma:=99.0"],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert "planner_node:" in proc.stderr and "gamma" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.ros
def test_sim_refuses_unknown_map():
    proc = subprocess.run([sys.executable, "-m", "fc_sim_node.node", "--ros-args", "-p", "map:=NO_SUCH_MAP"],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.startswith("fc_sim_node:") and "Traceback" not in proc.stderr


def _standalone_sim(*params):
    cmd = [sys.executable, "-m", "fc_sim_node.node", "--ros-args", "-p", "robots:=60", "-p", "real_time_factor:=0.0",
           "-p", "aging_s:=0.0"]
    for p in params:
        cmd += ["-p", p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.ros
@pytest.mark.parametrize("require_full_run", [False, True])
def test_a_standalone_simulator_stopped_by_ctrl_c_publishes_what_it_ran(planner, rclpy_context, require_full_run):
    """Ctrl-C: a standalone node exits 0 with its summary published (as any ROS node);
    only where a harness asked for the full run (fc-run) is the stop an error, exit 3."""
    import json
    import signal
    import time

    import rclpy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from fc_digout.client import CLIENT_NODE
    from fc_ros.qos import LATCHED_QOS

    node = rclpy.create_node("sim_watcher", context=rclpy_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    clock, summaries = [0], []
    node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__(0, m.clock.sec), 10)
    node.create_subscription(String, "/sim_summary", lambda m: summaries.append(json.loads(m.data)), LATCHED_QOS)
    sim = _standalone_sim(f"require_full_run:={str(require_full_run).lower()}")
    try:
        deadline = time.monotonic() + 60
        while clock[0] < 1800:  # under way: half an hour of sim time
            assert time.monotonic() < deadline and sim.poll() is None, "the simulator did not get under way"
            executor.spin_once(timeout_sec=0.05)
        # `ros2 node list` leaves out hidden nodes (a leading underscore): the simulator is one node.
        names = node.get_node_names
        while not {"fc_sim_node", CLIENT_NODE, "planner_node"} <= set(names()):  # discovery may lag a little
            assert time.monotonic() < deadline, f"the simulator's nodes not discovered: {names()}"
            executor.spin_once(timeout_sec=0.05)
        assert {n for n in names() if not n.startswith("_")} == {"fc_sim_node", "planner_node", "sim_watcher"}
        sim.send_signal(signal.SIGINT)
        out, _ = sim.communicate(timeout=60)
        deadline = time.monotonic() + 10
        while not summaries and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
        executor.shutdown()
        node.destroy_node()
    assert "Traceback" not in out
    assert sim.returncode == (3 if require_full_run else 0), out
    assert summaries, "the summary of what ran was published"
    stopped = summaries[-1]
    assert stopped["incomplete"].startswith("stopped by SIGINT at t=")
    assert "the run is incomplete" in stopped["incomplete"]
    assert stopped["completed"] > 0 and stopped["sim_s"] >= 1800
