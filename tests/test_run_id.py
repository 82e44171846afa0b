"""Run ids: a node or a summary takes the messages of its own run only."""

import pytest

from fc_ros.run_id import RunFilter


def test_a_filter_without_a_run_id_takes_everything():
    warned = []
    run = RunFilter("", warned.append)
    assert run.admits("") and run.admits("other")
    assert run.refused == {} and warned == []


def test_a_filter_takes_its_run_and_reports_each_other_run_once():
    warned = []
    run = RunFilter("mine", warned.append)
    assert run.admits("mine") and warned == []
    assert not run.admits("theirs") and warned == ["theirs"]
    assert not run.admits("theirs") and warned == ["theirs"]  # once per foreign run
    assert not run.admits("") and warned == ["theirs", ""]  # a node started by hand, without one
    assert run.refused == {"theirs": 2, "": 1}


@pytest.mark.ros
def test_a_summary_keeps_the_windows_and_updates_of_its_run(tmp_path):
    from rclpy.serialization import serialize_message

    from fc_bag import metadata as md
    from fc_bag.writer import BagWriter
    from fc_harness.summary import build_summary
    from fc_ros.time import to_msg
    from msgs_schema.msg import EscState, Throughput

    qos = md.dump_qos_profiles([])
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/throughput", "msgs_schema/msg/Throughput", qos)
        writer.add_topic("/esc/state", "msgs_schema/msg/EscState", qos)
        for k, run_id in enumerate(["a", "b", "a", "b"]):
            t = 60.0 * (k + 1)
            w = Throughput(window_start=to_msg(t - 60.0), window_end=to_msg(t), completed=k, run_id=run_id)
            writer.write("/throughput", serialize_message(w), int(t * 1e9))
            state = EscState(update_index=k, run_id=run_id)
            state.header.stamp = to_msg(t)
            writer.write("/esc/state", serialize_message(state), int(t * 1e9))
    summary = build_summary(tmp_path / "bag", {"run_id": "a"})
    assert [w["completed"] for w in summary["windows"]] == [0, 2]
    assert [u["update_index"] for u in summary["esc_updates"]] == [0, 2]
    assert summary["bag"]["other_runs_ignored"] == {"b": 4}
    assert len(build_summary(tmp_path / "bag", {})["windows"]) == 4  # a run without an id: every window
