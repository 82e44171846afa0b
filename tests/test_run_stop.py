"""fc-run's stop, with stand-in processes: a stop signal during the orderly stop
does not hide the error that started it."""

import os
import signal
from types import SimpleNamespace

import pytest

from fc_harness import run as fc_run
from fc_harness.graph import NodeDied, isolated_env

pytestmark = pytest.mark.ros


class _DyingGraph:
    """A graph whose planner has died; a Ctrl-C arrives while the others are being stopped."""

    def __init__(self):
        self.env = isolated_env()
        self.nodes = [SimpleNamespace(name="recorder", params={}, proc=None),
                      SimpleNamespace(name="fc_sim_node", params={"lockstep": True, "run_id": "r"}, proc=None,
                                      returncode=lambda: None)]
        self.planner = SimpleNamespace(name="planner_node", returncode=lambda: -9, log_path=None,
                                       log_tail=lambda: "")

    def start(self):
        pass

    def check(self, **_):
        raise NodeDied(self.planner)

    def stop(self):
        os.kill(os.getpid(), signal.SIGINT)  # held off until the stop is done
        return {"recorder": 0}


def test_a_stop_signal_during_the_stop_leaves_the_first_error():
    with pytest.raises(NodeDied, match="planner_node exited with code -9"):
        fc_run.run_graph(_DyingGraph(), 60.0, 30.0)


def test_a_stop_signal_during_a_normal_stop_is_raised_after_it():
    graph = _DyingGraph()
    graph.check = lambda **_: None
    graph.nodes[1].returncode = lambda: 0  # the simulator has finished
    with pytest.raises(fc_run.Stopped):
        fc_run.run_graph(graph, 60.0, 30.0)


FAKE_NODE = """
import signal, sys, time
name, log, ready = sys.argv[1:4]
interrupts = []
signal.signal(signal.SIGINT, lambda *_: interrupts.append(time.monotonic()))
open(ready, "w").close()
while not interrupts:
    time.sleep(0.01)
time.sleep(0.3)  # shutting down: a second SIGINT now would be counted
with open(log, "a") as f:
    f.write(f"{name} {len(interrupts)} {interrupts[0]} {time.monotonic()}\\n")
"""


def test_the_graph_stops_every_node_with_one_sigint_and_the_first_after_the_others(tmp_path):
    import time

    from fc_harness.graph import Graph, NodeProcess

    (tmp_path / "fake_node.py").write_text(FAKE_NODE)
    log = tmp_path / "stops.txt"
    names = ["recorder", "planner_node", "fc_sim_node", "esc_tuner_node"]
    nodes = [NodeProcess(n, "fake_node", extra_args=(n, str(log), str(tmp_path / f"{n}.ready"))) for n in names]
    graph = Graph(nodes, {**os.environ, "PYTHONPATH": str(tmp_path)}, tmp_path / "logs")
    graph.start()
    deadline = time.monotonic() + 60.0
    while not all((tmp_path / f"{n}.ready").exists() for n in names):
        assert time.monotonic() < deadline, [node.log_tail() for node in nodes]
        time.sleep(0.05)
    t0 = time.monotonic()
    assert graph.stop() == dict.fromkeys(names, 0)
    stops = {name: (int(count), float(first), float(end))
             for name, count, first, end in (line.split() for line in log.read_text().splitlines())}
    assert {name: count for name, (count, _, _) in stops.items()} == dict.fromkeys(names, 1)
    others = [stops[n] for n in names[1:]]
    assert stops["recorder"][1] >= max(end for _, _, end in others)  # interrupted once the others ended
    assert max(first for _, first, _ in others) < min(end for _, _, end in others)  # the others together
    assert time.monotonic() - t0 < 0.3 * 4 + 5.0


def test_a_graph_gets_the_discovery_profile_unless_one_is_set_and_fastdds_parses_it(monkeypatch):
    import subprocess
    import sys
    from pathlib import Path

    from fc_harness.graph import DISCOVERY_PROFILE, PROFILE_ENVS

    for name in PROFILE_ENVS:
        monkeypatch.delenv(name, raising=False)
    env = isolated_env()
    assert {Path(env[name]) for name in PROFILE_ENVS} == {DISCOVERY_PROFILE} and DISCOVERY_PROFILE.is_file()
    for name in PROFILE_ENVS:  # a profile of the user's own, under either name, is kept as it is
        monkeypatch.setenv(name, "/etc/theirs.xml")
        assert {isolated_env().get(n) for n in PROFILE_ENVS} <= {"/etc/theirs.xml", None}
        monkeypatch.delenv(name)
    node = "import rclpy; rclpy.init(); rclpy.create_node('profile_check').destroy_node(); rclpy.shutdown()"
    proc = subprocess.run([sys.executable, "-c", node], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "XMLPARSER" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr


def test_a_graph_uses_udp_only_unless_the_user_chose_the_transports(monkeypatch):
    """Shared memory could leave a node respawned after a SIGKILL deaf to its peers, so a
    graph's processes run on UDPv4; a transport choice of the user's own is kept."""
    from fc_harness.graph import TRANSPORT_ENV

    monkeypatch.delenv(TRANSPORT_ENV, raising=False)
    assert isolated_env()[TRANSPORT_ENV] == "UDPv4"
    monkeypatch.setenv(TRANSPORT_ENV, "DEFAULT")
    assert isolated_env()[TRANSPORT_ENV] == "DEFAULT"
