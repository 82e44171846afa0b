"""Recorder and player as separate processes on an isolated ROS graph.

Measurements (SIGKILL loss, replay speed) are printed: run with ``-s`` to see them.
"""

import re
import signal
import time

import pytest
from helpers.bag_nodes import log_times, spawn_module, wait_for
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from fc_bag import metadata as md
from fc_bag.reader import Bag
from fc_bag.recover import recover
from fc_bag.writer import BagWriter

pytestmark = pytest.mark.ros
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RATE_HZ = 200.0


def _wait_for_subscriber(publisher, process):
    wait_for(lambda: publisher.get_subscription_count() >= 1, process, "recorder never subscribed")




def _publish_series(publisher, count, rate_hz=RATE_HZ):
    """Publish Throughput(completed=i) at rate_hz; returns the wall time of each publish."""
    from msgs_schema.msg import Throughput

    times = []
    start = time.monotonic()
    for i in range(count):
        time.sleep(max(0.0, start + i / rate_hz - time.monotonic()))
        publisher.publish(Throughput(completed=i, rate_per_hour=float(i) * 1.5))
        times.append(time.monotonic())
    return times


@pytest.fixture
def throughput_publisher(rclpy_context):
    from rclpy.node import Node

    from msgs_schema.msg import Throughput

    node = Node("bag_test_pub", context=rclpy_context)
    yield node.create_publisher(Throughput, "/throughput", RELIABLE)
    node.destroy_node()


def _recorder(bag_dir):
    return spawn_module("fc_bag.recorder", "--out", bag_dir, "--topics",
                  "/throughput:msgs_schema/msg/Throughput")


def test_sigkill_loses_at_most_about_one_flush_period(tmp_path, throughput_publisher):
    from msgs_schema.msg import Throughput

    bag_dir = tmp_path / "killed"
    process = _recorder(bag_dir)
    try:
        _wait_for_subscriber(throughput_publisher, process)
        times = _publish_series(throughput_publisher, int(4.0 * RATE_HZ))
        kill_time = time.monotonic()
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
    assert not Bag(bag_dir).info.complete
    assert md.read_metadata_yaml(bag_dir)["topics_with_message_count"][0]["topic_metadata"][
        "name"] == "/throughput"
    report = recover(bag_dir)
    assert not report.was_complete and report.kept_total > 0
    kept = [deserialize_message(m.data, Throughput).completed for m in Bag(bag_dir).messages()]
    assert kept == list(range(len(kept)))  # a gap-free prefix of what was published
    assert report.kept == {"/throughput": len(kept)}
    lost_msgs = len(times) - len(kept)
    lost_s = kill_time - times[len(kept) - 1]
    print(f"\nSIGKILL after {len(times)} msgs at {RATE_HZ:.0f} Hz: kept {len(kept)}, "
          f"lost {lost_msgs} msgs = {lost_s:.3f} s before the kill")
    # flush period (1 s) + flush-timer period, with slack for a loaded machine;
    # a recorder that did not flush while running would lose all 4 s
    assert lost_s < 2.5


def test_sigterm_closes_bag_with_every_message(tmp_path, throughput_publisher):
    bag_dir = tmp_path / "termed"
    process = _recorder(bag_dir)
    try:
        _wait_for_subscriber(throughput_publisher, process)
        _publish_series(throughput_publisher, 300)
        wait_for(lambda: len(log_times(bag_dir, "/throughput")) == 300, process, "not every message recorded")
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert err == "" and out.strip() == f"recorded 300 messages to {bag_dir}"
    info = Bag(bag_dir).info
    assert info.complete and info.message_count == 300
    meta = md.read_metadata_yaml(bag_dir)
    assert meta["message_count"] == 300
    assert meta["topics_with_message_count"][0]["message_count"] == 300


def _replay_bag(path, count):
    from rcl_interfaces.msg import ParameterEvent
    from rosgraph_msgs.msg import Clock

    from msgs_schema.msg import Throughput

    qos = md.dump_qos_profiles([md.qos_profile(depth=10)])
    with BagWriter(path) as writer:
        writer.add_topic("/throughput", "msgs_schema/msg/Throughput", qos)
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", qos)
        writer.add_topic("/parameter_events", "rcl_interfaces/msg/ParameterEvent", qos)
        for i in range(count):
            t_ns = 5 * 10**9 + i * 10**7  # 100 Hz of log time
            msg = Throughput(completed=i, rate_per_hour=100.0 + 0.25 * i)
            msg.window_end.sec = 60 * i
            writer.write("/throughput", serialize_message(msg), t_ns)
            stale = Clock()
            stale.clock.sec = 10**6  # a recorded clock that must not come back
            writer.write("/clock", serialize_message(stale), t_ns)
            writer.write("/parameter_events", serialize_message(ParameterEvent(node="/x")), t_ns)
    return [deserialize_message(m.data, Throughput) for m in Bag(path).messages(["/throughput"])]


def _collect_replay(rclpy_context, bag_dir, *args, expected):
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from msgs_schema.msg import Throughput

    node = Node("bag_test_sub", context=rclpy_context)
    got, clocks, events = [], [], []
    node.create_subscription(Throughput, "/throughput", got.append, RELIABLE)
    node.create_subscription(Clock, "/clock", clocks.append, RELIABLE)
    node.create_subscription(ParameterEvent, "/parameter_events",
                             lambda m: events.append(m) if m.node == "/x" else None, RELIABLE)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    process = spawn_module("fc_bag.player", bag_dir, "--wait-for-subscribers-s", "20",
                     "--delay-s", "0.5", *args)
    end_ns = Bag(bag_dir).info.end_ns  # the clock is published at each message's log time before it

    def complete():
        return len(got) >= expected and clocks and clocks[-1].clock.sec * 10**9 + clocks[-1].clock.nanosec == end_ns

    try:
        deadline = time.monotonic() + 30
        while not complete() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            if process.poll() is not None:
                deadline = min(deadline, time.monotonic() + 3.0)  # grace for late deliveries
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
        executor.shutdown()
        node.destroy_node()
    assert process.returncode == 0, err
    return got, clocks, events, out


def test_replay_reproduces_throughput_series_as_fast_as_possible(tmp_path, rclpy_context):
    bag_dir = tmp_path / "series"
    original = _replay_bag(bag_dir, 500)
    got, clocks, events, out = _collect_replay(rclpy_context, bag_dir, "--rate", "0",
                                               expected=len(original))
    assert [(m.completed, m.rate_per_hour, m.window_end.sec) for m in got] == [
        (m.completed, m.rate_per_hour, m.window_end.sec) for m in original]
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
    assert stamps and stamps == sorted(stamps) and stamps[-1] == 5 * 10**9 + 499 * 10**7
    assert all(c.clock.sec < 10**6 for c in clocks)  # the bag's own /clock is not replayed
    assert events == []  # nor its /parameter_events
    match = re.fullmatch(r"played 500 messages in ([0-9.]+) s \(([0-9]+) msgs/s\)\n", out)
    assert match, out
    print(f"\nreplay --rate 0: 500 msgs in {match.group(1)} s ({match.group(2)} msgs/s)")


def test_replay_rate_scales_wall_time(tmp_path, rclpy_context):
    bag_dir = tmp_path / "paced"
    original = _replay_bag(bag_dir, 101)  # 1.0 s of log time
    got, clocks, _, out = _collect_replay(rclpy_context, bag_dir, "--rate", "4",
                                          "--topics", "/throughput", expected=len(original))
    assert [m.completed for m in got] == list(range(101))
    wall_s = float(re.match(r"played 101 messages in ([0-9.]+) s", out).group(1))
    # Paced (never faster than 1 s / 4), and faster than real time by a margin
    # that survives a loaded machine.
    assert 0.24 <= wall_s < 1.0
    assert len(clocks) >= 101  # one per message time, plus ticks while waiting


def _set_recorder_clock(clock_pub, bag_dir, process, sec):
    """Publish /clock = ``sec`` until the recorder logs a /clock message at ``sec``: its clock
    reads ``sec`` from then on, as long as no other time is published."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    def reached():
        clock_pub.publish(Clock(clock=Time(sec=sec)))
        return sec * 10**9 in log_times(bag_dir, "/clock")

    wait_for(reached, process, f"the recorder's clock never read {sec} s")


def test_record_all_in_sim_time(tmp_path, rclpy_context, throughput_publisher):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from msgs_schema.msg import Throughput

    node = Node("bag_test_clock", context=rclpy_context)
    clock_pub = node.create_publisher(Clock, "/clock", 10)
    bag_dir = tmp_path / "all"
    process = spawn_module("fc_bag.recorder", "--out", bag_dir, "--all", "--use-sim-time", "--flush-period-s", "0.1")
    seconds = (1001, 1002, 1003)
    try:
        _wait_for_subscriber(throughput_publisher, process)
        for i, sec in enumerate(seconds, start=1):
            _set_recorder_clock(clock_pub, bag_dir, process, sec)
            throughput_publisher.publish(Throughput(completed=i))
            wait_for(lambda i=i: len(log_times(bag_dir, "/throughput")) == i, process, f"message {i} not recorded")
        process.send_signal(signal.SIGINT)
        process.communicate(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
        node.destroy_node()
    assert process.returncode == 0
    bag = Bag(bag_dir)
    assert {"/clock", "/throughput"} <= set(bag.info.topics)
    assert bag.info.topics["/throughput"].message_count == len(seconds)
    assert log_times(bag_dir, "/throughput") == [sec * 10**9 for sec in seconds]  # log time = sim time
    qos = md.load_qos_profiles(bag.info.topics["/throughput"].offered_qos_profiles)
    assert qos and qos[0]["reliability"] == "reliable"


def test_the_recorder_reports_on_diagnostics_when_it_has_matched_every_publisher(tmp_path, rclpy_context):
    """Its status names its process and file, and says ready once the topic published is matched
    (the not-ready side: tests/test_recorder_handshake.py)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from msgs_schema.msg import Throughput

    node = Node("bag_status_test", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    seen = []
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: seen.extend(s for s in m.status if s.name == "fc_bag_recorder"), 10)
    proc = _recorder(tmp_path / "bag")
    try:
        def values():
            executor.spin_once(timeout_sec=0.05)
            return {kv.key: kv.value for kv in seen[-1].values} if seen else {}

        wait_for(lambda: values().get("ready") == "true", proc, "no status from the recorder")
        publisher = node.create_publisher(Throughput, "/throughput", RELIABLE)
        wait_for(lambda: values().get("topics") == "/throughput" and values()["ready"] == "true", proc,
                  "the recorder never reported /throughput matched")
        assert values()["file"] == str(tmp_path / "bag" / "bag_0.mcap") and values()["pid"] == str(proc.pid)
        assert publisher.get_subscription_count() == 1
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
        executor.shutdown()
        node.destroy_node()
