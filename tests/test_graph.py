"""The whole graph end to end through the harness: three nodes and the
recorder as processes on an isolated domain, in lockstep."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from fc_harness.run import TOPICS

pytestmark = pytest.mark.ros


# The nominal throughput from the first window after warm-up, so that the law steps
# from 10 min on: with the default median of 5 windows it would step only after 35 min.
LAW = {"nominal_windows": 1}


def _run(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "fc_harness.run", "--out", str(out), "--hours", "0.5",
           *(f"--esc={k}={v}" for k, v in LAW.items()), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def esc_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("graph") / "run"
    proc = _run(out, "--seed", "3")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "%]" in proc.stdout, "progress lines are shown"
    return out


def _decoded(bag: Path) -> dict[str, list]:
    (mcap_path,) = bag.glob("*.mcap")
    out: dict[str, list] = {}
    with open(mcap_path, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            out.setdefault(channel.topic, []).append(msg)
    return out


def test_run_leaves_bag_summary_and_plots(esc_run):
    for name in ("bag/metadata.yaml", "summary.json", "throughput.png", "parameters.png"):
        assert (esc_run / name).stat().st_size > 0, name
    summary = json.loads((esc_run / "summary.json").read_text())
    assert len(summary["windows"]) == 30  # 60-s windows over 0.5 h
    assert len(summary["esc_updates"]) == 6  # one per 5 min
    assert summary["totals"]["completed"] == sum(w["completed"] for w in summary["windows"]) > 0
    assert summary["sim"]["completed"] == summary["totals"]["completed"]


def test_the_simulator_starts_from_the_floor_fc_run_aged(esc_run):
    """fc-run ages the floor in process (4 h at the run's settings) and the simulator starts from that file:
    the same aged simulation the in-process mode makes for itself (the parity test below holds the runs equal)."""
    import functools

    from fc_digout.plan import CostWeights
    from fc_sim_node import checkpoint
    from fc_sim_node.floor import load_floor
    from fc_sim_node.params import PARAMS, aged_floor_settings
    from fc_sim_node.simulation import SimConfig, Simulation
    from planner_node.search import plan_digout

    summary = json.loads((esc_run / "summary.json").read_text())
    sim = summary["config"]["sim"]
    path = esc_run / "aged_floor.ckpt"
    assert sim["aging_s"] == 14400.0 and sim["aged_floor_file"] == str(path)
    floor, gamma0 = load_floor("MAP1"), summary["config"]["gamma0"]
    planner = functools.partial(plan_digout, weights=CostWeights(gamma=gamma0))
    settings = aged_floor_settings({spec.name: spec.default for spec in PARAMS} | sim)
    aged, state = checkpoint.load(path, floor, planner, settings)
    assert aged.now == 0.0 and state["aged_with_weights"]["gamma"] == gamma0
    own = Simulation(floor, SimConfig(robots=sim["robots"], seed=3, rho=sim["rho"]), planner)
    assert aged.storage.occ == own.storage.occ and aged.fleet.state == own.fleet.state
    assert aged.run_until(600.0) == own.run_until(600.0)
    with pytest.raises(checkpoint.CheckpointError, match="seed=3, this one has 4"):
        checkpoint.load(path, floor, planner, settings | {"seed": 4})


def test_bag_decodes_independently_and_holds_every_topic(esc_run):
    decoded = _decoded(esc_run / "bag")
    for topic in TOPICS:
        if topic != "/rosout":  # nodes log rarely; present when they do
            assert decoded.get(topic), f"{topic} missing from the bag"
    summary = json.loads((esc_run / "summary.json").read_text())
    assert [m.completed for m in decoded["/throughput"]] == [w["completed"] for w in summary["windows"]]


def test_every_window_and_state_carries_the_runs_id(esc_run):
    decoded = _decoded(esc_run / "bag")
    run_id = json.loads((esc_run / "summary.json").read_text())["config"]["run_id"]
    assert len(run_id) == 12
    assert {m.run_id for topic in ("/throughput", "/esc/state") for m in decoded[topic]} == {run_id}


def test_tuner_changes_parameters_during_the_run(esc_run):
    decoded = _decoded(esc_run / "bag")
    sets = [(e.node, p.name, p.value.double_value) for e in decoded["/parameter_events"]
            for p in e.changed_parameters]
    gammas = [v for node, name, v in sets if node == "/planner_node" and name == "gamma"]
    rhos = [v for node, name, v in sets if node == "/fc_sim_node" and name == "rho"]
    assert len(set(gammas)) >= 3 and len(set(rhos)) >= 3
    applied = [s.parameters[0].applied_raw for s in decoded["/esc/state"]]
    assert gammas[-1] == pytest.approx(applied[-1])
    # The simulator reports the rho it applied in each window.
    assert len({m.rho for m in decoded["/throughput"]}) >= 3


def test_same_seed_same_run(esc_run, tmp_path):
    proc = _run(tmp_path / "again", "--seed", "3")
    assert proc.returncode == 0, proc.stderr
    first = json.loads((esc_run / "summary.json").read_text())
    second = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert first["windows"] == second["windows"]
    assert first["esc_updates"] == second["esc_updates"]


def test_fixed_policy_keeps_parameters(tmp_path):
    out = tmp_path / "fixed"
    proc = _run(out, "--policy", "fixed", "--hours", "0.25")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert {w["rho"] for w in summary["windows"]} == {2.0}
    assert all(not u["active"] for u in summary["esc_updates"])


def test_a_dying_node_is_named(tmp_path):
    # no aging: the simulator itself meets the bad map
    proc = _run(tmp_path / "bad", "--map", "NO_SUCH_MAP", "--sim", "aging_s=0")
    assert proc.returncode == 1
    assert "fc_sim_node exited with code 2" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_bad_map_is_refused_before_the_floor_is_aged(tmp_path):
    proc = _run(tmp_path / "bad", "--map", "NO_SUCH_MAP")
    assert proc.returncode == 2
    assert "fc-run: error:" in proc.stderr and "NO_SUCH_MAP" in proc.stderr and "no such map" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "bad" / "aged_floor.ckpt").exists()


def test_refuses_to_overwrite(esc_run):
    proc = _run(esc_run)
    assert proc.returncode == 2 and "--force" in proc.stderr


def test_in_process_mode_matches_the_graph(esc_run):
    from fc_harness.inprocess import RunSpec, run

    graph = json.loads((esc_run / "summary.json").read_text())
    fast = run(RunSpec(hours=0.5, seed=3, esc=LAW))
    assert fast["windows"] == graph["windows"]
    assert [u["parameters"] for u in fast["esc_updates"]] == [u["parameters"] for u in graph["esc_updates"]]


def test_fcctl_shows_a_bags_topics_and_counts(esc_run, capsys):
    from fc_harness import cli

    assert cli.main(["bag", "info", str(esc_run / "bag")]) == 0
    out = capsys.readouterr().out
    assert "/throughput" in out and "msgs_schema/msg/Throughput" in out and "30 msgs" in out


def test_a_node_killed_mid_run_is_named_and_the_run_so_far_kept(tmp_path):
    import signal
    import time

    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "fc_harness.run", "--out", str(out), "--hours", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "esc_state.json").exists():  # the tuner has made an update: the run is under way
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.2)
    pid = subprocess.run(["pgrep", "-P", str(proc.pid), "-f", "planner_node.node"], capture_output=True,
                         text=True).stdout.split()
    assert len(pid) == 1
    os.kill(int(pid[0]), signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "planner_node exited with code -9" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["incomplete"].startswith("planner_node exited")
    assert summary["windows"], "the windows before the crash are kept"


def test_live_clock_follows_the_real_time_factor(tmp_path):
    out = tmp_path / "live"
    proc = _run(out, "--rtf", "120", "--hours", "0.1", "--floor-view-s", "0")  # 360 sim s at 120x: >= 3 s wall
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["sim"]["lockstep"] is False
    assert len(summary["windows"]) == 6
    assert summary["config"]["wall_s"] >= 360.0 / 120.0
    assert summary["esc_updates"], "the tuner runs on the live clock too"


def test_another_tuner_in_the_graph_matches_the_in_process_mode(tmp_path):
    from fc_harness.inprocess import RunSpec, run

    out = tmp_path / "spsa"
    proc = _run(out, "--seed", "3", "--esc", "method=spsa", "--floor-view-s", "0")
    assert proc.returncode == 0, proc.stderr
    graph = json.loads((out / "summary.json").read_text())
    fast = run(RunSpec(hours=0.5, seed=3, method="spsa", esc=LAW))
    assert fast["windows"] == graph["windows"]
    assert [u["parameters"] for u in fast["esc_updates"]] == [u["parameters"] for u in graph["esc_updates"]]
    assert len({u["parameters"]["rho"]["applied_raw"] for u in graph["esc_updates"]}) > 1, "spsa moves rho"
