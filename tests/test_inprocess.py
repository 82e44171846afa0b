"""The in-process mode: the tuner node's update rules without ROS, and no ROS loaded at all.

Its identity with the graph on a whole run is in tests/test_graph.py.
"""

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

from fc_harness.inprocess import RunSpec, run

REPO = Path(__file__).resolve().parents[1]
ROS_FREE = ("fc_harness.inprocess", "fc_harness.experiments", "fc_harness.sweeps", "fc_harness.summary",
            "esc_tuner_node.analysis", "esc_tuner_node.esc", "esc_tuner_node.throughput",
            "fc_sim_node.simulation", "planner_node.search")


def test_ros_free_modules_and_an_in_process_run_load_no_ros():
    code = textwrap.dedent(f"""
        import importlib, json, sys
        for name in {ROS_FREE!r}:
            importlib.import_module(name)
        from fc_harness.inprocess import RunSpec, run
        summary = run(RunSpec(hours=0.1))
        ros = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "rpyutils", "msgs_schema")
                     or m.startswith("rosidl") or m.endswith((".msg", ".srv")))
        print(json.dumps({{"windows": len(summary["windows"]), "ros": ros}}))
    """)
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == {"windows": 6, "ros": []}


def test_a_last_interval_shorter_than_dt_gets_no_update():
    summary = run(RunSpec(hours=0.1))  # 360 s: the graph's tuner updates at 300 s only
    assert [w["t_end"] for w in summary["windows"]] == [60.0 * i for i in range(1, 7)]
    assert [u["t"] for u in summary["esc_updates"]] == [300.0]


def test_intervals_the_windows_do_not_tile_hold():
    # 60-s windows never cover a 90-s interval exactly: every update holds, nothing is applied.
    summary = run(RunSpec(hours=0.1, esc={"dt_s": 90.0, "warmup_s": 0.0}))
    updates = summary["esc_updates"]
    assert [u["t"] for u in updates] == [90.0, 180.0, 270.0, 360.0]
    assert all(u["throughput"] is None and not u["parameters"]["rho"]["set_ok"] for u in updates)
    assert {w["rho"] for w in summary["windows"]} == {2.0}
    assert not math.isclose(updates[0]["parameters"]["rho"]["applied_raw"], 2.0)  # the dither moved on, unapplied
