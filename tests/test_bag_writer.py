"""BagWriter, schema and metadata: pure tests (no ROS graph; rclpy only serializes)."""

import math
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from fc_bag import metadata as md
from fc_bag import schema
from fc_bag.reader import Bag
from fc_bag.writer import BagWriter

QOS = md.dump_qos_profiles([md.qos_profile(depth=10)])


def _messages():
    from rcl_interfaces.msg import Log
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import Marker, MarkerArray

    from msgs_schema.msg import EscParameter, EscState, StationState, StationStatus, Throughput

    esc = EscState(update_index=7, active=True, throughput=123.5, throughput_normalised=1.02,
                   parameters=[EscParameter(node="fc_sim", name="rho", lower=0.5, upper=4.0,
                                            omega=0.002, theta_hat=0.31, dither=-0.1,
                                            applied=0.21, applied_raw=2.0, set_ok=False,
                                            reason="out of range"),
                               EscParameter(name="gamma", theta_hat=0.9)])
    esc.header.stamp = Time(sec=300, nanosec=5)
    esc.header.frame_id = "map"
    status = StationStatus(stations=[
        StationState(id="s1", online=True, queue_limit=4, requests_queued=3, robots_waiting=2,
                     served=99, utilisation=0.75),
        StationState(id="s2", online=False)])
    status.header.stamp = Time(sec=301)
    throughput = Throughput(
        window_start=Time(sec=0), window_end=Time(sec=60, nanosec=1), completed=12,
        rate_per_hour=720.0, station_ids=["s1", "s2"], station_completed=[5, 7], rho=1.5,
        queue_limit=3, mean_retrieval_time_s=float("nan"), digs_per_retrieval=0.5,
        slides_per_retrieval=1.25, station_utilisation=0.6, lane_occupancy=0.1,
        robot_state_names=["idle", "laden"], robot_state_counts=[3, 4])
    markers = MarkerArray(markers=[Marker(ns="pods", id=3, type=Marker.CUBE)])
    markers.markers[0].pose.position.x = 1.5
    return [
        ("/esc/state", "msgs_schema/msg/EscState", esc),
        ("/station_status", "msgs_schema/msg/StationStatus", status),
        ("/throughput", "msgs_schema/msg/Throughput", throughput),
        ("/clock", "rosgraph_msgs/msg/Clock", Clock(clock=Time(sec=42, nanosec=7))),
        ("/rosout", "rcl_interfaces/msg/Log", Log(level=20, name="n", msg="hello", line=3)),
        ("/floor_markers", "visualization_msgs/msg/MarkerArray", markers),
    ]


def _is_msg(value):
    return hasattr(value, "get_fields_and_field_types")


def _plain(value):
    """Arrays (list, array.array, numpy) as lists; scalars and strings as they are."""
    return list(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def _same(decoded, original, path="msg"):
    """Assert every field of a generated ROS message equals the decoded one."""
    for name in original.get_fields_and_field_types():
        want, got = getattr(original, name), getattr(decoded, name)
        where = f"{path}.{name}"
        if _is_msg(want):
            _same(got, want, where)
        elif isinstance(want, (list, tuple)) and want and _is_msg(want[0]):
            assert len(got) == len(want), where
            for i, (g, w) in enumerate(zip(got, want)):
                _same(g, w, f"{where}[{i}]")
        elif isinstance(want, float) and math.isnan(want):
            assert math.isnan(got), where
        else:
            assert _plain(got) == _plain(want), where


@pytest.mark.parametrize("compression", [None, "zstd"])
def test_round_trip_through_mcap_ros2_decoder(tmp_path, compression):
    messages = _messages()
    with BagWriter(tmp_path / "bag", compression=compression) as writer:
        for topic, type_name, _ in messages:
            writer.add_topic(topic, type_name, QOS)
        for i, (topic, _, msg) in enumerate(messages):
            writer.write(topic, serialize_message(msg), 1_000 + i, publish_time_ns=500 + i)
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
    assert [c.topic for _, c, _, _ in decoded] == [t for t, _, _ in messages]
    for (schema_rec, channel, message, value), (topic, type_name, original) in zip(
            decoded, messages):
        assert schema_rec.name == type_name and schema_rec.encoding == "ros2msg"
        assert channel.message_encoding == "cdr"
        assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert channel.metadata["offered_qos_profiles"] == QOS
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert message.publish_time == message.log_time - 500
        _same(value, original, topic)


def test_metadata_yaml_and_rosbag2_record(tmp_path):
    bag_dir = tmp_path / "run1"
    messages = _messages()[:3]
    with BagWriter(bag_dir, custom_data={"seed": "4"}) as writer:
        for topic, type_name, _ in messages:
            writer.add_topic(topic, type_name, QOS)
        for k in range(4):
            for topic, _, msg in messages:
                writer.write(topic, serialize_message(msg), 10**9 * (5 + k))
    assert sorted(p.name for p in bag_dir.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    text = (bag_dir / "metadata.yaml").read_text()
    meta = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert list(meta) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["duration"] == {"nanoseconds": 3 * 10**9}
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 5 * 10**9}
    assert meta["message_count"] == 12
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    assert meta["relative_file_paths"] == ["run1_0.mcap"]
    assert meta["files"] == [{"path": "run1_0.mcap",
                              "starting_time": {"nanoseconds_since_epoch": 5 * 10**9},
                              "duration": {"nanoseconds": 3 * 10**9}, "message_count": 12}]
    assert meta["custom_data"] == {"seed": "4"} and meta["ros_distro"] == "jazzy"
    first = meta["topics_with_message_count"][0]
    assert first["message_count"] == 4
    assert list(first["topic_metadata"]) == ["name", "type", "serialization_format",
                                             "offered_qos_profiles", "type_description_hash"]
    assert first["topic_metadata"]["offered_qos_profiles"] == yaml.safe_load(QOS)
    assert first["topic_metadata"]["type_description_hash"] == schema.type_hash(
        "msgs_schema/msg/EscState")
    assert '  compression_format: ""\n' in text and "  custom_data:\n    seed: \"4\"" in text
    with open(bag_dir / "run1_0.mcap", "rb") as stream:
        records = [m for m in make_reader(stream).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 1 and list(records[0].metadata) == ["serialized_metadata"]
    assert yaml.safe_load(records[0].metadata["serialized_metadata"]) == meta


def test_qos_yaml_is_rosbag2_format():
    assert md.dump_qos_profiles([md.qos_profile(depth=1000, durability="transient_local")]) == (
        "- history: keep_last\n  depth: 1000\n  reliability: reliable\n"
        "  durability: transient_local\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n"
        "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  avoid_ros_namespace_conventions: false")
    assert md.dump_qos_profiles([]) == "[]"
    assert md.load_qos_profiles("") == []


def _share_text(type_name):
    package, _, name = type_name.split("/")
    share = Path(schema.ament_prefixes()[0]) / "share"
    return (share / package / "msg" / f"{name}.msg").read_text()


def test_schema_of_esc_state_has_dependencies_in_rosbag2_format():
    text = schema.message_definition("msgs_schema/msg/EscState")
    bar = "=" * 80
    expected = (_share_text("msgs_schema/msg/EscState")
                + f"\n{bar}\nMSG: msgs_schema/EscParameter\n"
                + _share_text("msgs_schema/msg/EscParameter")
                + f"\n{bar}\nMSG: std_msgs/Header\n" + _share_text("std_msgs/msg/Header")
                + f"\n{bar}\nMSG: builtin_interfaces/Time\n"
                + _share_text("builtin_interfaces/msg/Time"))
    assert text == expected
    assert text.count("MSG: builtin_interfaces/Time") == 1  # deduplicated


def test_schema_rules_on_a_synthetic_package(tmp_path):
    msg_dir = tmp_path / "share" / "pkg" / "msg"
    msg_dir.mkdir(parents=True)
    (msg_dir / "Top.msg").write_text(
        "# comment naming other/Type\nuint8 MODE_A=1\nint32 x 5\nInner[] inners\n"
        "Inner[<=3] bounded\nbuiltin_interfaces/Time[2] stamps\nstring<=8 name \"d\"\n")
    (msg_dir / "Inner.msg").write_text("float64 v\nbuiltin_interfaces/Time t\n")
    time_dir = tmp_path / "share" / "builtin_interfaces" / "msg"
    time_dir.mkdir(parents=True)
    (time_dir / "Time.msg").write_text("int32 sec\nuint32 nanosec\n")
    assert schema.dependencies((msg_dir / "Top.msg").read_text(), "pkg") == [
        "builtin_interfaces/Time", "pkg/Inner"]
    text = schema.message_definition("pkg/msg/Top", prefixes=[tmp_path])
    assert text.split("=" * 80 + "\n")[1:] == [
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\n",
        "MSG: pkg/Inner\nfloat64 v\nbuiltin_interfaces/Time t\n"]
    assert schema.type_hash("pkg/msg/Top", prefixes=[tmp_path]) == ""
    with pytest.raises(schema.SchemaNotFoundError):
        schema.message_definition("pkg/msg/Missing", prefixes=[tmp_path])


def test_refuses_non_empty_dir_and_close_is_idempotent(tmp_path):
    bag_dir = tmp_path / "b"
    bag_dir.mkdir()
    (bag_dir / "keep.txt").write_text("x")
    with pytest.raises(FileExistsError, match="not empty"):
        BagWriter(bag_dir)
    assert (bag_dir / "keep.txt").exists()
    writer = BagWriter(bag_dir, overwrite=True)
    writer.add_topic("/t", "rosgraph_msgs/msg/Clock", QOS)
    writer.close()
    writer.close()
    with pytest.raises(ValueError, match="closed"):
        writer.write("/t", b"", 1)
    assert Bag(bag_dir).info.complete and not (bag_dir / "keep.txt").exists()


def test_unflushed_writer_leaves_readable_prefix_and_early_metadata(tmp_path):
    from msgs_schema.msg import Throughput

    now = [0.0]
    writer = BagWriter(tmp_path / "c", flush_period_s=1.0, clock=lambda: now[0])
    assert yaml.safe_load((tmp_path / "c" / "metadata.yaml").read_text())
    writer.add_topic("/throughput", "msgs_schema/msg/Throughput", QOS)
    for i in range(50):  # 10 messages per fake second
        now[0] = i / 10
        writer.write("/throughput", serialize_message(Throughput(completed=i)), 10**8 * i)
    # No close: what is on disk now is what a SIGKILL would leave.
    info = Bag(tmp_path / "c").info
    assert not info.complete and info.message_count == 41  # flushed at 1.0, 2.0, 3.0, 4.0 s
    meta = md.read_metadata_yaml(tmp_path / "c")
    assert meta["message_count"] == 41
    writer.close()
    assert Bag(tmp_path / "c").info.message_count == 50
