"""Faults of the running graph (docs/faults.md): stop signals, nodes that
stop early, freeze or share a domain, bad harness arguments. Each test runs
``fc-run`` as an operator would and checks what it says and leaves."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from helpers.fc_run import Run

pytestmark = [pytest.mark.faults, pytest.mark.ros]


def _gone(run: Run, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while run.processes():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.2)
    return True


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGINT, marks=pytest.mark.slow)])  # one path: SIGTERM by default
def test_a_stop_signal_to_fc_run_stops_every_node_and_keeps_the_run_so_far(tmp_path, sig):
    run = Run(tmp_path / "run", "--hours", "4")
    run.wait_until_under_way()
    assert len(run.processes()) == 5  # fc-run and four nodes
    run.proc.send_signal(sig)
    code, _, err = run.finish(60)
    assert code == 128 + sig, err
    assert f"{sig.name} received" in err
    assert _gone(run), "no node outlives fc-run"
    assert run.summary()["config"]["incomplete"] == f"{sig.name} received"


def test_fc_run_killed_leaves_no_orphan(tmp_path):
    run = Run(tmp_path / "run", "--hours", "4")
    run.wait_until_under_way()
    run.proc.kill()
    run.finish(30)
    assert _gone(run), "the nodes end when fc-run dies, however it dies"


def test_a_simulator_stopped_before_the_end_marks_the_run_incomplete(tmp_path):
    run = Run(tmp_path / "run", "--hours", "4")
    run.wait_until_under_way()
    os.kill(run.node_pid("fc_sim_node.node"), signal.SIGTERM)
    code, out, err = run.finish(60)
    assert code == 1
    assert "done" not in out
    assert "fc_sim_node exited with code 3" in err and "the run is incomplete" in err
    assert run.summary()["config"]["incomplete"].startswith("fc_sim_node exited with code 3")
    assert _gone(run)


def test_a_planner_frozen_for_a_while_is_named_asked_again_and_the_run_unchanged(tmp_path, undisturbed):
    run = Run(tmp_path / "frozen", *RESPAWN_ARGS, "--sim", "planner_timeout_s=0.5")  # the later value counts
    run.wait_until_under_way()
    planner = run.node_pid("planner_node.node")
    os.kill(planner, signal.SIGSTOP)
    run.wait_for_log("fc_sim_node", "(2 s in all")  # asked again twice (0.5 s per try)
    os.kill(planner, signal.SIGCONT)
    code, _, err = run.finish()
    assert code == 0, err
    log = (run.out / "logs" / "fc_sim_node.log").read_text()
    assert "planner /planner_node (/plan_digout) did not answer within 0.5 s" in log
    summary = run.summary()
    assert summary["sim"]["planner_timeouts"] >= 2
    assert summary["windows"] == undisturbed["windows"], "a retried plan is the plan"
    assert summary["sim"]["planner_failures"] == undisturbed["sim"]["planner_failures"]


# nominal_windows=1: the law steps from 10 min on (the median of 5 would wait until 35 min),
# so a node killed at 15 min leaves filters and an integrator that have moved.
RESPAWN_ARGS = ("--hours", "0.5", "--seed", "3", "--floor-view-s", "0", "--sim", "planner_timeout_s=1.0",
                "--esc", "nominal_windows=1")


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory) -> dict:
    run = Run(tmp_path_factory.mktemp("undisturbed") / "run", *RESPAWN_ARGS)
    code, _, err = run.finish()
    assert code == 0, err
    summary = run.summary()
    assert len({u["parameters"]["gamma"]["theta_hat"] for u in summary["esc_updates"]}) >= 3, "the law steps"
    return summary


def _same_run(got: dict, want: dict) -> None:
    assert got["windows"] == want["windows"]
    assert got["esc_updates"] == want["esc_updates"]
    timing = ("planner_ms", "planner_timeouts", "run_wall_s")  # wall-clock figures
    assert {k: v for k, v in got["sim"].items() if k not in timing} == \
        {k: v for k, v in want["sim"].items() if k not in timing}
    assert got["totals"] == want["totals"]


@pytest.mark.parametrize("module", ["planner_node.node", "fc_sim_node.node", "esc_tuner_node.node"])
def test_respawn_gives_the_undisturbed_run_whichever_node_is_killed(tmp_path, undisturbed, module):
    run = Run(tmp_path / "run", *RESPAWN_ARGS, "--respawn")
    run.wait_until_under_way(t_s=900.0)  # after warm-up (600 s): the tuned values have moved
    os.kill(run.node_pid(module), signal.SIGKILL)
    code, _, err = run.finish()
    assert code == 0, err
    assert "respawning it" in err
    _same_run(run.summary(), undisturbed)


# Each kill waits for the tuner to have saved the update at ``t_s`` (None: right after
# the previous node's respawn, while the run is paused for it: the simulator waits for
# a restarted simulator or recorder, and for the planner's plans).
KILLS = [("planner_node.node", 600.0), ("fc_sim_node.node", 900.0), ("esc_tuner_node.node", None),
         ("fc_bag.recorder", 1200.0), ("planner_node.node", None), ("fc_sim_node.node", 1500.0),
         ("esc_tuner_node.node", None)]


def _respawned(run: Run, module: str, old: int, timeout_s: float = 60.0) -> int:
    """The pid of ``module``'s process once it is another than ``old``."""
    deadline = time.monotonic() + timeout_s
    while True:
        with contextlib.suppress(ValueError):  # none, or the old one and the new one for a moment
            if (pid := run.node_pid(module)) != old:
                return pid
        assert time.monotonic() < deadline and run.proc.poll() is None, f"{module} was not respawned"
        time.sleep(0.05)


@pytest.mark.slow  # about 2 min: CI runs the slow mark
def test_every_node_killed_in_turn_some_twice_gives_the_undisturbed_run(tmp_path, undisturbed):
    run = Run(tmp_path / "run", *RESPAWN_ARGS, "--respawn")
    for module, t_s in KILLS:
        if t_s is not None:
            run.wait_until_under_way(t_s=t_s)
        pid = run.node_pid(module)
        os.kill(pid, signal.SIGKILL)
        _respawned(run, module, pid)
    code, _, err = run.finish()
    assert code == 0, err
    assert err.count("respawning it") == len(KILLS)
    summary = run.summary()
    assert all(u["throughput"] is not None for u in summary["esc_updates"]), "every update kept its throughput"
    _same_run(summary, undisturbed)


def test_a_respawned_recorder_continues_the_bag_and_misses_nothing(tmp_path, undisturbed):
    """The recorder's respawn keeps the bag (a second file, every chunk intact); fc-run
    holds the simulator until the new recorder reports ready, so the summary built from
    the bag is the undisturbed run's."""
    from fc_bag.reader import Bag

    run = Run(tmp_path / "run", *RESPAWN_ARGS, "--respawn")
    run.wait_until_under_way(t_s=900.0)
    os.kill(run.node_pid("fc_bag.recorder"), signal.SIGKILL)
    code, _, err = run.finish()
    assert "recorder exited with code -9; respawning it" in err
    assert "the respawned recorder is ready; the run goes on" in err
    assert code == 0, err
    info = Bag(run.out / "bag").info
    assert len(info.files) == 2 and info.intact and info.complete
    _same_run(run.summary(), undisturbed)


def test_a_planner_frozen_for_good_stops_the_run_naming_it(tmp_path):
    run = Run(tmp_path / "run", "--hours", "4", "--sim", "planner_timeout_s=0.5", "--sim", "planner_outage_s=2")
    run.wait_until_under_way()
    t0 = time.monotonic()
    os.kill(run.node_pid("planner_node.node"), signal.SIGSTOP)
    code, _, err = run.finish(60)
    assert code == 1
    # for 2 s, or a little more when the checks come late on a busy machine
    assert re.search(r"planner /planner_node \(/plan_digout\) did not answer for \d+ s \(planner_outage_s 2\)", err)
    assert time.monotonic() - t0 < 30, "stopped within the outage, plus the nodes' stop"
    assert _gone(run), "a frozen node is killed when it does not stop"


def test_a_frozen_tuner_in_lockstep_is_named(tmp_path):
    run = Run(tmp_path / "run", "--hours", "4", "--sim", "sync_timeout_s=3", "--sim", "planner_timeout_s=1")
    run.wait_until_under_way()
    os.kill(run.node_pid("esc_tuner_node.node"), signal.SIGSTOP)
    code, _, err = run.finish(60)
    assert code == 1
    assert "tuner /esc_tuner_node (/esc/state) sent no state for sync point" in err
    log = (run.out / "logs" / "fc_sim_node.log").read_text()
    assert "tuner /esc_tuner_node (/esc/state) sent no state for sync point" in log, "warned before stopping"
    assert _gone(run)


def test_a_domain_running_another_graph_is_refused_or_avoided(tmp_path):
    import rclpy
    from rclpy.context import Context

    from fc_harness.graph import Graph, isolated_env
    from fc_harness.run import claim_domain, graph_on_domain
    from msgs_schema.msg import Throughput

    domain = int(os.environ["ROS_DOMAIN_ID"])
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        other = rclpy.create_node("fc_sim_node", context=ctx)  # another run's simulator
        other.create_publisher(Throughput, "/throughput", 10)
        assert "/throughput" in graph_on_domain(domain)
        proc = subprocess.run([sys.executable, "-m", "fc_harness.run", "--out", str(tmp_path / "run"),
                               "--domain-id", str(domain)], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2
        assert f"ROS_DOMAIN_ID={domain} already runs " in proc.stderr and "/throughput" in proc.stderr
        assert not (tmp_path / "run").exists(), "refused before anything started"
        graph = Graph([], isolated_env(domain), tmp_path / "logs")
        claim_domain(graph, chosen=False)
        assert graph.env["ROS_DOMAIN_ID"] != str(domain)
        other.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize(("flag", "why"), [
    ("--esc=gian=0.001", "--esc gian: esc_tuner_node has no such parameter (did you mean gain?)"),
    ("--esc=gain=abc", "--esc gain=abc: expected float"),
    ("--esc=gain", "--esc takes NAME=VALUE"),
    ("--sim=lockstepp=true", "--sim lockstepp: fc_sim_node has no such parameter (did you mean lockstep?)"),
    ("--sim=robots=1.5", "--sim robots=1.5: expected int"),
    ("--sim=putaway=bogus", "--sim putaway=bogus: putaway must be one of popularity, deepest, edge"),
    ("--sim=aging_s=2e6", "--sim aging_s=2e6: aging_s must be in [0.0, 1000000.0]"),
    ("--sim=aged_floor_file=x.ckpt", "--sim aged_floor_file: fc-run ages the floor and writes it itself"),
])
def test_bad_node_parameters_are_refused_before_anything_starts(tmp_path, flag, why):
    proc = subprocess.run([sys.executable, "-m", "fc_harness.run", "--out", str(tmp_path / "run"), flag],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert why in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()
