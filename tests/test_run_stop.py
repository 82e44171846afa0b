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
