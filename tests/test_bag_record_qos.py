"""The recorder's channels carry the QoS of the publishers, also for a topic it
subscribed to before any publisher existed (as fc-run's recorder does)."""

import signal
import time

import pytest
from helpers.bag_nodes import log_times, spawn_module, wait_for
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from fc_bag import metadata as md
from fc_bag.reader import Bag

pytestmark = pytest.mark.ros


def _bag_topics(bag_dir):
    meta = md.read_metadata_yaml(bag_dir)
    return {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]} if meta else {}


def test_clock_subscribed_before_its_publisher_is_recorded_with_its_qos(tmp_path, rclpy_context):
    from builtin_interfaces.msg import Time
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    bag_dir = tmp_path / "bag"
    node = Node("qos_test_clock", context=rclpy_context)
    process = spawn_module("fc_bag.recorder", "--out", bag_dir, "--topics", "/clock:rosgraph_msgs/msg/Clock")
    try:
        wait_for(lambda: node.count_subscribers("/clock") >= 1, process, "recorder never subscribed")
        wait_for(lambda: bag_dir.joinpath(md.METADATA_FILE).is_file(), process, "no metadata.yaml")
        assert "/clock" not in _bag_topics(bag_dir)  # no publisher yet: not in the bag yet
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        publisher = node.create_publisher(Clock, "/clock", qos)
        # The publisher is seen before any message is sent: the topic enters the bag with its QoS.
        wait_for(lambda: "/clock" in _bag_topics(bag_dir), process, "/clock never entered the bag")
        assert _bag_topics(bag_dir)["/clock"]["message_count"] == 0
        wait_for(lambda: publisher.get_subscription_count() >= 1, process, "recorder never matched")
        for i in range(1, 6):
            publisher.publish(Clock(clock=Time(sec=i)))
            time.sleep(0.02)
        wait_for(lambda: len(log_times(bag_dir, "/clock")) == 5, process, "not every /clock recorded")
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
        node.destroy_node()
    assert process.returncode == 0, err
    clock = _bag_topics(bag_dir)["/clock"]
    assert clock["message_count"] == 5
    offered = clock["topic_metadata"]["offered_qos_profiles"]
    assert [(p["reliability"], p["durability"]) for p in offered] == [("reliable", "transient_local")]
    assert md.load_qos_profiles(Bag(bag_dir).info.topics["/clock"].offered_qos_profiles) == offered
