"""The pieces of a recorder respawn without the graph: the recorder's readiness,
fc-run's hold of the simulator, and the stop of a stopped node."""

from __future__ import annotations

import os
import signal
import time
from types import SimpleNamespace

import pytest
from rclpy.executors import SingleThreadedExecutor

pytestmark = pytest.mark.ros


def _spin_until(executor, cond, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        executor.spin_once(timeout_sec=0.05)


def test_the_recorder_waits_for_a_published_topic_until_it_has_matched_it(tmp_path, rclpy_context):
    from rclpy.node import Node

    from fc_bag.recorder import Recorder
    from fc_bag.writer import BagWriter
    from fc_ros.qos import THROUGHPUT_QOS
    from msgs_schema.msg import Throughput

    publisher_node = Node("handshake_pub", context=rclpy_context)
    recorder_node = Node("handshake_recorder", context=rclpy_context)
    with BagWriter(tmp_path / "bag") as writer:
        recorder = Recorder(recorder_node, writer, {"/throughput": "msgs_schema/msg/Throughput"})
        assert recorder.waiting() == []  # nothing published yet: nothing to wait for
        publisher_node.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        deadline = time.monotonic() + 10.0
        while not recorder_node.get_publishers_info_by_topic("/throughput"):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert recorder.waiting() == ["/throughput"]  # published, not subscribed yet (no spin)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(recorder_node)
        _spin_until(executor, lambda: recorder.waiting() == [])
        assert recorder.topics == ["/throughput"]
        executor.shutdown()
    recorder_node.destroy_node()
    publisher_node.destroy_node()


def test_a_required_topic_keeps_the_recorder_waiting_until_its_publisher_is_matched(tmp_path, rclpy_context):
    """Unlike a topic nobody publishes, a required one is waited for before the graph shows
    its publisher: a respawned recorder is not ready while its discovery lags."""
    from rclpy.node import Node

    from fc_bag.recorder import Recorder
    from fc_bag.writer import BagWriter
    from fc_ros.qos import ESC_STATE_QOS
    from msgs_schema.msg import EscState

    publisher_node = Node("required_pub", context=rclpy_context)
    recorder_node = Node("required_recorder", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder_node)
    with BagWriter(tmp_path / "bag") as writer:
        recorder = Recorder(recorder_node, writer, {"/esc/state": "msgs_schema/msg/EscState"},
                            required=["/esc/state"])
        assert recorder.waiting() == ["/esc/state"]  # no publisher yet, and still awaited
        for _ in range(10):
            executor.spin_once(timeout_sec=0.05)
        assert recorder.waiting() == ["/esc/state"]
        publisher_node.create_publisher(EscState, "/esc/state", ESC_STATE_QOS)
        _spin_until(executor, lambda: recorder.waiting() == [])
        assert recorder.topics == ["/esc/state"]
    executor.shutdown()
    recorder_node.destroy_node()
    publisher_node.destroy_node()


class _StandInSim:
    """A node named fc_sim_node with a run-time ``hold`` parameter, and a recorder status publisher."""

    def __init__(self, ctx):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        self.node = Node("fc_sim_node", context=ctx)
        self.node.declare_parameter("hold", False)
        self.status_pub = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def hold(self) -> bool:
        return self.node.get_parameter("hold").value

    def report(self, pid: int, ready: bool) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        status = DiagnosticStatus(name="fc_bag_recorder", values=[
            KeyValue(key="pid", value=str(pid)), KeyValue(key="ready", value="true" if ready else "false")])
        self.status_pub.publish(DiagnosticArray(status=[status]))


def test_fc_run_holds_the_simulator_until_the_new_recorder_process_is_ready(rclpy_context):
    from rclpy.node import Node

    from fc_harness.run import RecorderHandshake

    sim = _StandInSim(rclpy_context)
    node = Node("handshake_fc_run", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(sim.node)
    recorder = SimpleNamespace(proc=SimpleNamespace(pid=4242))  # the respawned recorder's process
    handshake = RecorderHandshake(node, executor, recorder, lockstep=True)
    _spin_until(executor, lambda: handshake._client.service_is_ready())
    handshake.hold("planner_node")
    assert not handshake.holding, "only a recorder respawn holds the run"
    handshake.hold("recorder")
    assert handshake.holding and sim.hold()
    assert handshake.params_for("fc_sim_node") == {"hold": True}, "a simulator respawned meanwhile starts held"
    for pid, ready in ((4241, True), (4242, False)):  # the killed recorder's last word; the new one, not ready
        sim.report(pid, ready)
        for _ in range(20):
            executor.spin_once(timeout_sec=0.02)
        handshake.poll()
        assert handshake.holding and sim.hold()
    sim.report(4242, True)
    _spin_until(executor, lambda: handshake.poll() or not handshake.holding)
    assert not sim.hold() and handshake.params_for("fc_sim_node") == {"hold": False}
    executor.shutdown()
    node.destroy_node()
    sim.node.destroy_node()


def test_a_live_run_is_never_held(rclpy_context):
    from rclpy.node import Node

    from fc_harness.run import RecorderHandshake

    node = Node("handshake_live", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    handshake = RecorderHandshake(node, executor, SimpleNamespace(proc=None), lockstep=False)
    handshake.hold("recorder")
    assert not handshake.holding and handshake.params_for("fc_sim_node") == {"hold": False}
    node.destroy_node()


def test_a_stopped_node_is_stopped_with_sigint_not_killed(tmp_path, rclpy_context):
    from rclpy.node import Node

    from fc_harness.graph import NodeProcess, isolated_env
    from msgs_schema.srv import PlanDigout

    watcher = Node("handshake_watcher", context=rclpy_context)
    planner = NodeProcess("planner_node", "planner_node.node")
    planner.start(isolated_env(int(os.environ["ROS_DOMAIN_ID"])), tmp_path)  # the watcher's domain
    # serving (its service is the last thing it makes): a running node, not one being made
    assert watcher.create_client(PlanDigout, "/plan_digout").wait_for_service(timeout_sec=30.0), \
        planner.log_path.read_text()
    watcher.destroy_node()
    planner.proc.send_signal(signal.SIGSTOP)
    code = planner.stop(timeout_s=20.0)
    # Without the SIGCONT the SIGINT waits, pending, and the stop ends in a SIGKILL (-9) after 20 s.
    assert code == 0, f"exit {code} ({planner.log_path.read_text()})"


