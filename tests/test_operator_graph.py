"""An operator in the loop of the whole graph (fc-run): a `ros2 param set`
on a tuned parameter holds the tuner (``manual_override`` hold, the
default) until it is handed back through ``/esc_tuner_node/resume``."""

from __future__ import annotations

import os
import time

import pytest
from helpers.fc_run import Run

from fc_harness import cli

pytestmark = pytest.mark.ros


def _gamma(session) -> float:
    from rcl_interfaces.srv import GetParameters

    res = session.call(GetParameters, "/planner_node/get_parameters", GetParameters.Request(names=["gamma"]))
    return res.values[0].double_value


def test_an_operators_set_holds_the_tuner_in_the_graph_until_resumed(tmp_path):
    from std_srvs.srv import Trigger

    run = Run(tmp_path / "run", "--hours", "3", "--domain-id", os.environ["ROS_DOMAIN_ID"])
    run.wait_until_under_way(900.0)
    session = cli._Session()
    try:
        assert cli.param_set(session, "/planner_node", "gamma", "4.25") == 0
        run.wait_for_log("esc_tuner_node", "/planner_node gamma set to 4.25 by someone else: holding")
        t_held = run._tuner_t_s()
        run.wait_until_under_way(t_held + 900.0)  # three updates later
        assert _gamma(session) == 4.25, "held: the operator's value stays"
        answer = session.call(Trigger, "/esc_tuner_node/resume", Trigger.Request())
        assert answer.success, answer.message
        t_resumed = run._tuner_t_s()
        run.wait_until_under_way(t_resumed + 600.0)
        deadline = time.monotonic() + 10
        while _gamma(session) == 4.25:
            assert time.monotonic() < deadline, "the tuner never set gamma again after resume"
            time.sleep(0.1)
    finally:
        session.close()
    code, _, err = run.finish()
    assert code == 0, err
    log = (run.out / "logs" / "esc_tuner_node.log").read_text()
    assert "resumed: the next update sets the tuner's values again" in log
