"""The installed package used from outside the checkout: the console scripts and
the ament launchers ``ros2 run`` starts, run from a temporary directory with no
PYTHONPATH, on the test session's DDS domain."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import yaml

import fc_sim_node

PREFIX = Path(sys.prefix)
SITE = Path(sysconfig.get_paths()["purelib"])
NODES = ("fc_sim_node", "planner_node", "esc_tuner_node")


@pytest.fixture(scope="module")
def outside(tmp_path_factory) -> Path:
    """A working directory outside the checkout."""
    return tmp_path_factory.mktemp("outside")


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _run(cmd: list, cwd: Path, timeout_s: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=timeout_s, **kwargs)


def test_session_imports_the_installed_package():
    """Under `make test` the suite tests what is installed, not the checkout."""
    if os.environ.get("PYTHONPATH"):
        pytest.skip("PYTHONPATH is set: testing the tree it names on purpose")
    assert Path(fc_sim_node.__file__).is_relative_to(SITE), (
        f"{fc_sim_node.__file__} is not the installed package: run `make test` or `python -P -m pytest`")


def test_installed_package_is_found_from_anywhere(outside):
    code = "import fc_sim_node.floor as f; print(f.__file__); print(f.load_floor('MAP1').source)"
    proc = _run([sys.executable, "-c", code], outside)
    assert proc.returncode == 0, proc.stderr
    module, source = proc.stdout.split()
    assert Path(module).is_relative_to(SITE)
    assert source == str(SITE / "fc_sim_node" / "maps" / "MAP1.yaml")


def test_maps_are_in_the_ament_share_directory():
    shipped = SITE / "fc_sim_node" / "maps"
    share = PREFIX / "share" / "fc_sim_node" / "maps"
    names = sorted(p.name for p in shipped.glob("*.yaml"))
    assert {"MAP1.yaml", "MAP2.yaml", "MAP1_N1.yaml"} <= set(names)
    assert sorted(p.name for p in share.glob("*.yaml")) == names
    for name in names:
        assert (share / name).read_bytes() == (shipped / name).read_bytes(), name


def _executables(kind: str) -> dict[str, Path]:
    if kind == "console script":
        return {pkg: PREFIX / "bin" / pkg for pkg in NODES}
    return {pkg: PREFIX / "lib" / pkg / pkg for pkg in NODES}  # what `ros2 run <pkg> <pkg>` runs


@pytest.mark.ros
@pytest.mark.parametrize("kind", ["console script", "ament launcher"])
def test_nodes_run_a_lockstep_graph_from_anywhere(kind, outside):
    """Planner, passive tuner and simulator (MAP1) run 300 sim s in lockstep to the end."""
    exe = _executables(kind)
    for path in exe.values():
        assert path.is_file() and os.access(path, os.X_OK), path
    started = []
    try:
        for pkg, params in (("planner_node", []), ("esc_tuner_node", ["active:=false"])):
            started.append(subprocess.Popen(
                [str(exe[pkg]), "--ros-args", *(a for p in params for a in ("-p", p))], cwd=outside, env=_env(),
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        sim = _run([exe["fc_sim_node"], "--ros-args", "-p", "duration_s:=300.0", "-p", "real_time_factor:=0.0",
                    "-p", "lockstep:=true", "-p", "sync_period_s:=300.0", "-p", "wait_for_subscribers:=1"], outside)
    finally:
        for proc in started:
            proc.send_signal(signal.SIGINT)
        outputs = [proc.communicate(timeout=30)[0] for proc in started]
    out = sim.stdout + sim.stderr
    assert sim.returncode == 0, out
    assert "run finished at t=300 s" in out
    for proc, text in zip(started, outputs):
        assert proc.returncode == 0 and "Traceback" not in text, text


@pytest.fixture(scope="module")
def fc_run(outside) -> Path:
    """A short fc-run graph, started from outside the checkout."""
    proc = _run([PREFIX / "bin" / "fc-run", "--out", "run", "--hours", "0.1"], outside, timeout_s=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return outside / "run"


@pytest.mark.ros
def test_fc_run_leaves_summary_and_bag(fc_run):
    summary = json.loads((fc_run / "summary.json").read_text())
    assert len(summary["windows"]) == 6  # 60-s windows over 0.1 h
    assert list((fc_run / "bag").glob("*.mcap"))
    meta = yaml.safe_load((fc_run / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/throughput"]["message_count"] == 6
    # The recorder subscribes before the simulator exists, yet records the clock publisher's QoS.
    clock_qos = topics["/clock"]["topic_metadata"]["offered_qos_profiles"]
    assert [p["reliability"] for p in clock_qos] == ["reliable"]


@pytest.mark.ros
def test_fc_bag_info_reads_the_run(fc_run, outside):
    proc = _run([PREFIX / "bin" / "fc-bag", "info", fc_run / "bag"], outside)
    assert proc.returncode == 0, proc.stderr
    assert "/throughput" in proc.stdout and "msgs_schema/msg/Throughput" in proc.stdout


def test_fc_plan_plans_a_block_from_stdin(outside):
    proc = _run([PREFIX / "bin" / "fc-plan", "-", "--gamma", "2"], outside, input="boundary: S\n###\n#T#\n#.#\n")
    assert proc.returncode == 0, proc.stderr
    plan = json.loads(proc.stdout)
    assert plan["status"] == "OK" and plan["counts"]["slide"] >= 1
