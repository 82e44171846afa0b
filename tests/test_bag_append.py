"""A respawned recorder continues the bag (``--append``), and every reader reads bags of
several files.

| case | tests |
| --- | --- |
| append to a complete bag | ``test_append_to_a_complete_bag_*`` |
| append to a bag cut by a kill | ``test_append_to_a_cut_bag_*``, ``test_sigkill_then_append_*`` (real recorders) |
| a kill before the first flush | ``test_append_sets_aside_*`` |
| no bag yet, or not a bag | ``test_append_without_a_bag_*`` |
| readers of several files | ``test_multi_file_*``, ``test_append_to_a_complete_bag_feeds_*`` |
"""

import signal
import subprocess
import sys
import time

import pytest
from helpers.bag_nodes import wait_for
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message

from fc_bag import cli
from fc_bag import metadata as md
from fc_bag.export import export
from fc_bag.reader import Bag, BagError, CorruptBagError
from fc_bag.recover import open_append, recover
from fc_bag.writer import BagWriter
from fc_harness.summary import build_summary

pytestmark = pytest.mark.faults
QOS = md.dump_qos_profiles([md.qos_profile()])
THROUGHPUT = "msgs_schema/msg/Throughput"


def _throughput(i):
    from msgs_schema.msg import Throughput

    msg = Throughput(completed=i, rate_per_hour=float(i))
    msg.window_start.sec, msg.window_end.sec = 60 * i, 60 * (i + 1)
    return serialize_message(msg)


def _completed(bag_dir, **kwargs):
    from msgs_schema.msg import Throughput

    return [deserialize_message(m.data, Throughput).completed
            for m in Bag(bag_dir).messages(["/throughput"], **kwargs)]


def _fill(writer, numbers, now=None):
    """Write Throughput(completed=i) at log time i s for each i; ``now`` (a one-element
    list, the writer's clock, from 0) reads 0.1 s per message written before, so the
    writer flushes after messages 10, 20, 30, ... (0-based)."""
    writer.add_topic("/throughput", THROUGHPUT, QOS)
    for k, i in enumerate(numbers):
        if now is not None:
            now[0] = k / 10
        writer.write("/throughput", _throughput(i), 10**9 * i)


def _complete_bag(bag_dir, numbers=range(50)):
    with BagWriter(bag_dir, fsync=False, custom_data={"run": "r1"}) as writer:
        _fill(writer, numbers)
    return bag_dir


def _cut_bag(bag_dir, numbers=range(50)):
    """A bag whose recorder was killed: never closed, the messages after the last flush
    lost (the last flush at message 40 of 50). Returns the messages kept."""
    now = [0.0]
    writer = BagWriter(bag_dir, fsync=False, clock=lambda: now[0], custom_data={"run": "r1"})
    _fill(writer, numbers, now)
    writer._stream.flush()  # bytes handed to the OS, as a killed process leaves them
    writer._stream.close()
    return list(numbers)[:41]


def _check_bag(bag_dir, names, counts, capsys):
    """The bag lists ``names`` with these per-file ``counts`` everywhere: metadata.yaml
    (files, totals, per topic), the reader, ``fc-bag info``; recover has nothing to do."""
    meta = md.read_metadata_yaml(bag_dir)
    info = Bag(bag_dir).info
    per_topic = {name: t.message_count for name, t in info.topics.items()}
    assert meta["relative_file_paths"] == names
    assert [(f["path"], f["message_count"]) for f in meta["files"]] == list(zip(names, counts))
    assert meta["message_count"] == sum(counts) == sum(per_topic.values())
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]} == per_topic
    assert [(f.mcap_path.name, f.message_count) for f in info.files] == list(zip(names, counts))
    assert info.complete and not info.corrupt and info.metadata_problem is None
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in meta["files"]]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == min(starts) == info.start_ns
    assert meta["duration"]["nanoseconds"] == info.duration_ns
    assert cli.main(["info", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert f"bag:       {bag_dir} ({len(names)} files)" in out
    for name, count in zip(names, counts):
        assert f"file:      {bag_dir / name}  {count} msgs  " in out
    assert "complete:  yes" in out and f"messages:  {sum(counts)}\n" in out
    topic_lines = [line.split() for line in out.splitlines() if line.startswith("topic:")]
    assert {fields[1]: int(fields[3]) for fields in topic_lines} == per_topic
    report = recover(bag_dir)
    assert not report.rebuilt and "nothing to recover" in report.line()
    assert report.kept == per_topic


# -- append to a complete bag ------------------------------------------------------

def test_append_to_a_complete_bag_writes_the_next_file(tmp_path, capsys):
    bag_dir = _complete_bag(tmp_path / "run")
    first = (bag_dir / "run_0.mcap").read_bytes()
    with open_append(bag_dir, fsync=False) as writer:
        assert writer.file_name == "run_1.mcap"
        _fill(writer, range(45, 80))  # 45-49 again: a transient-local history sent again
    assert (bag_dir / "run_0.mcap").read_bytes() == first  # not touched
    assert sorted(p.name for p in bag_dir.iterdir()) == ["metadata.yaml", "run_0.mcap", "run_1.mcap"]
    _check_bag(bag_dir, ["run_0.mcap", "run_1.mcap"], [50, 35], capsys)
    # both copies of 45-49 are kept, in log-time order across the files
    assert _completed(bag_dir) == list(range(45)) + [i for i in range(45, 50) for _ in (0, 1)] + list(
        range(50, 80))
    assert md.read_metadata_yaml(bag_dir)["custom_data"] == {"run": "r1"}  # the bag's, kept

    with open_append(bag_dir, fsync=False) as writer:  # a third file, after a second respawn
        _fill(writer, range(80, 90))
    _check_bag(bag_dir, ["run_0.mcap", "run_1.mcap", "run_2.mcap"], [50, 35, 10], capsys)


def test_append_to_a_complete_bag_feeds_export_and_the_run_summary(tmp_path):
    bag_dir = _complete_bag(tmp_path / "run", range(20))
    with open_append(bag_dir, fsync=False) as writer:
        _fill(writer, range(18, 30))
    report = export(bag_dir, tmp_path / "csv")
    assert report.warnings == [] and report.skipped == {}
    rows = (tmp_path / "csv" / "throughput.csv").read_text().splitlines()
    assert len(rows) == 1 + 32  # header, 20 + 12 messages, the two resent ones included
    summary = build_summary(bag_dir, {})
    assert summary["bag"]["complete"] and summary["bag"]["problems"] == []
    assert summary["bag"]["topics"] == {"/throughput": 32}
    assert [w["completed"] for w in summary["windows"]][-1] == 29


# -- append to a bag cut by a kill ---------------------------------------------------

def test_append_to_a_cut_bag_rebuilds_the_last_file_first(tmp_path, capsys):
    bag_dir = tmp_path / "run"
    kept = _cut_bag(bag_dir)
    cut = (bag_dir / "run_0.mcap").read_bytes()
    assert not Bag(bag_dir).info.complete
    with open_append(bag_dir, fsync=False) as writer:
        assert writer.file_name == "run_1.mcap"
        _fill(writer, range(60, 70))
    assert (bag_dir / "run_0.mcap.bak").read_bytes() == cut  # the killed recorder's bytes, kept
    assert not (bag_dir / "metadata.yaml.bak").exists()
    _check_bag(bag_dir, ["run_0.mcap", "run_1.mcap"], [len(kept), 10], capsys)
    assert _completed(bag_dir) == kept + list(range(60, 70))
    assert md.read_metadata_yaml(bag_dir)["custom_data"] == {"run": "r1"}


def test_append_sets_aside_a_last_file_with_nothing_readable(tmp_path, capsys):
    bag_dir = _complete_bag(tmp_path / "run", range(10))
    now = [0.0]
    with open_append(bag_dir, fsync=False, clock=lambda: now[0]) as writer:
        _fill(writer, range(10, 15))  # killed before its first flush: nothing readable
        writer._stream.flush()
        writer._closed = True  # as if killed: no footer, no final metadata.yaml
        writer._stream.close()
    assert not Bag(bag_dir).info.complete and Bag(bag_dir).info.files[1].message_count == 0
    with open_append(bag_dir, fsync=False) as writer:
        assert writer.file_name == "run_2.mcap"  # past run_1.mcap.bak, never over it
        _fill(writer, range(20, 25))
    assert (bag_dir / "run_1.mcap.bak").exists() and not (bag_dir / "run_1.mcap").exists()
    _check_bag(bag_dir, ["run_0.mcap", "run_2.mcap"], [10, 5], capsys)


def test_append_without_a_bag_is_a_new_bag_and_refuses_a_non_bag(tmp_path):
    for bag_dir in (tmp_path / "missing", tmp_path / "empty"):
        if bag_dir.name == "empty":
            bag_dir.mkdir()
        with open_append(bag_dir, fsync=False) as writer:
            assert writer.file_name == f"{bag_dir.name}_0.mcap"
            _fill(writer, range(3))
        assert md.read_metadata_yaml(bag_dir)["relative_file_paths"] == [f"{bag_dir.name}_0.mcap"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("x")
    with pytest.raises(BagError, match="no .mcap file"):
        open_append(other)
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    from fc_bag import recorder

    code = recorder.main(["--out", str(other), "--append", "--topics", f"/t:{THROUGHPUT}"])
    assert code == 2
    with pytest.raises(SystemExit):  # --append and --overwrite exclude each other
        recorder.main(["--out", str(other), "--append", "--overwrite", "--all"])


# -- readers of bags of several files --------------------------------------------------

def _two_file_bag(bag_dir):
    _complete_bag(bag_dir, range(0, 100, 2))
    with open_append(bag_dir, fsync=False) as writer:
        _fill(writer, range(1, 100, 2))  # interleaved in log time with the first file
    return bag_dir


def test_multi_file_messages_in_log_time_order_and_metadata_checks_per_file(tmp_path, capsys):
    bag_dir = _two_file_bag(tmp_path / "run")
    assert _completed(bag_dir) == list(range(100))
    written = md.read_metadata_yaml(bag_dir)
    stale = dict(written, files=[written["files"][0], dict(written["files"][1], message_count=7)])
    md.write_metadata_yaml(bag_dir, stale)
    assert Bag(bag_dir).info.metadata_problem.endswith(
        "metadata.yaml: says 7 messages for run_1.mcap, which holds 50")
    md.write_metadata_yaml(bag_dir, dict(written, relative_file_paths=["run_0.mcap"]))
    assert Bag(bag_dir).info.metadata_problem.endswith("does not list run_1.mcap in relative_file_paths")
    assert cli.main(["recover", str(bag_dir), "--no-backup"]) == 0
    assert "rebuilt from the 2 files" in capsys.readouterr().out
    assert md.read_metadata_yaml(bag_dir) == written  # as the writer wrote it at close
    (bag_dir / "run_1.mcap").unlink()
    assert Bag(bag_dir).info.metadata_problem.endswith("lists run_1.mcap in relative_file_paths, "
                                                       "which is missing")


def test_multi_file_damage_is_named_per_file(tmp_path, capsys):
    bag_dir = _two_file_bag(tmp_path / "run")
    second = bag_dir / "run_1.mcap"
    with open(second, "rb") as stream:
        (chunk,) = make_reader(stream).get_summary().chunk_indexes
    data = bytearray(second.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 64] = bytes(b ^ 0xFF for b in data[middle:middle + 64])
    second.write_bytes(bytes(data))
    assert cli.main(["info", str(bag_dir)]) == 1
    out, err = capsys.readouterr()
    assert f"file:      {bag_dir / 'run_0.mcap'}  50 msgs" in out and "CRC of 1 chunks ok" in out
    assert "integrity: CORRUPT: run_1.mcap: chunk 0 at offset " in out
    assert err.startswith(f"fc-bag: error: {second}: corrupt: chunk 0") and "run_0.mcap" not in err
    with pytest.raises(CorruptBagError, match="run_1.mcap: corrupt"):
        list(Bag(bag_dir).messages())
    assert _completed(bag_dir, allow_partial=True) == list(range(0, 100, 2))  # file after file
    report = recover(bag_dir, backup=False)
    assert [f.rebuilt for f in report.files] == [False, False]  # no chunk readable: set aside
    assert [f.set_aside for f in report.files] == [False, True] and "set aside" in report.line()
    assert md.read_metadata_yaml(bag_dir)["relative_file_paths"] == ["run_0.mcap"]
    assert Bag(bag_dir).info.intact and Bag(bag_dir).info.metadata_problem is None


def test_multi_file_recover_rebuilds_only_the_cut_file(tmp_path, capsys):
    bag_dir = _complete_bag(tmp_path / "run", range(30))
    first = (bag_dir / "run_0.mcap").read_bytes()
    now = [0.0]
    writer = open_append(bag_dir, fsync=False, clock=lambda: now[0])
    _fill(writer, range(30, 80), now)
    writer._stream.flush()  # killed: run_1.mcap keeps what was flushed (30-70)
    writer._stream.close()
    assert cli.main(["info", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert "complete:  no (run_1.mcap: no footer; readable up to offset " in out
    assert "readable:  71 messages in 5 of 5 chunks in 2 files" in out
    assert cli.main(["export", str(bag_dir), "--out", str(tmp_path / "csv")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"fc-bag: warning: {bag_dir / 'run_1.mcap'}: incomplete")
    assert _completed(bag_dir) == list(range(71))
    report = recover(bag_dir)
    assert [f.rebuilt for f in report.files] == [False, True] and report.kept_total == 71
    assert report.backup_paths == [bag_dir / "run_1.mcap.bak", bag_dir / "metadata.yaml.bak"]
    assert f"{bag_dir}: 71 messages in 2 files" in report.line()
    assert (bag_dir / "run_0.mcap").read_bytes() == first
    _check_bag(bag_dir, ["run_0.mcap", "run_1.mcap"], [30, 41], capsys)


@pytest.mark.ros
def test_multi_file_play_publishes_every_file(tmp_path):
    bag_dir = _two_file_bag(tmp_path / "run")
    result = subprocess.run([sys.executable, "-P", "-m", "fc_bag.cli", "play", str(bag_dir), "--rate", "0",
                             "--delay-s", "0", "--no-clock"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    assert result.stdout.startswith("played 100 messages in ")


# -- real recorders: SIGKILL, then a respawn with --append ------------------------------------

def _spawn_recorder(bag_dir, *extra):
    """A recorder process (``-P``: the installed package, never the script's directory).

    ``--all`` subscribes once the graph shows a topic's publishers, so a
    transient-local topic gets a transient-local subscription and its history;
    a ``--topics`` subscription made before discovery is volatile."""
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "fc_bag.recorder", "--out", str(bag_dir), "--flush-period-s",
         "0.1", "--all", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _flushed(bag_dir, topic):
    try:
        return Bag(bag_dir).info.topics.get(topic).message_count
    except (BagError, AttributeError):  # not created yet, or the topic not in it yet
        return 0


@pytest.mark.ros
def test_sigkill_then_append_continues_the_bag(tmp_path, rclpy_context, capsys):
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from msgs_schema.msg import Throughput

    node = Node("append_test_pub", context=rclpy_context)
    throughput = node.create_publisher(Throughput, "/throughput",
                                       QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    latched = node.create_publisher(String, "/latched", QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data="map v1"))
    bag_dir = tmp_path / "bag"
    sent = 0

    def publish_until(count, process):
        nonlocal sent
        while _flushed(bag_dir, "/throughput") < count:
            assert process.poll() is None, process.communicate()
            throughput.publish(Throughput(completed=sent))
            sent += 1
            time.sleep(0.01)

    first = _spawn_recorder(bag_dir)
    try:
        wait_for(lambda: throughput.get_subscription_count() >= 1 and _flushed(bag_dir, "/latched") == 1,
                  first, "first recorder never subscribed")
        publish_until(20, first)
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
    finally:
        if first.poll() is None:
            first.kill()
    cut = Bag(bag_dir).info
    assert not cut.complete and len(cut.files) == 1
    kept_first = cut.message_count
    second = _spawn_recorder(bag_dir, "--append")
    try:
        # the respawned recorder gets the transient-local history again
        wait_for(lambda: _flushed(bag_dir, "/latched") == 2, second, "second recorder never subscribed")
        wait_for(lambda: throughput.get_subscription_count() >= 1, second, "no /throughput subscription")
        target = _flushed(bag_dir, "/throughput") + 20
        publish_until(target, second)
        second.send_signal(signal.SIGTERM)
        out, err = second.communicate(timeout=15)
    finally:
        if second.poll() is None:
            second.kill()
        node.destroy_node()
    assert second.returncode == 0, err
    assert err == "" and out.startswith("recorded ") and out.endswith(f" messages to {bag_dir}\n")
    assert (bag_dir / "bag_0.mcap.bak").exists()
    info = Bag(bag_dir).info
    counts = [f.message_count for f in info.files]
    assert counts[0] == kept_first and counts[1] == int(out.split()[1])
    _check_bag(bag_dir, ["bag_0.mcap", "bag_1.mcap"], counts, capsys)
    got = [deserialize_message(m.data, Throughput).completed for m in Bag(bag_dir).messages(["/throughput"])]
    assert got == sorted(got) and len(got) == len(set(got))  # the volatile topic: no copy twice
    latched_got = [deserialize_message(m.data, String).data for m in Bag(bag_dir).messages(["/latched"])]
    assert latched_got == ["map v1", "map v1"]  # kept twice: what each recorder received
