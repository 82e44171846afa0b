"""recover, reader fallbacks, export and the fc-bag CLI on good and bad input (no ROS graph)."""

import csv
import subprocess
import sys

import pytest
import yaml
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message

from fc_bag import cli
from fc_bag import metadata as md
from fc_bag.export import export
from fc_bag.reader import Bag, BagError
from fc_bag.recover import recover
from fc_bag.writer import BagWriter

QOS = md.dump_qos_profiles([md.qos_profile()])


def _crashed_bag(path, n=100, per_s=10):
    """A bag whose writer never closed (as after SIGKILL): returns messages written."""
    from msgs_schema.msg import Throughput

    now = [0.0]
    writer = BagWriter(path, clock=lambda: now[0], custom_data={"run": "r1"})
    writer.add_topic("/throughput", "msgs_schema/msg/Throughput", QOS)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", QOS)
    for i in range(n):
        now[0] = i / per_s
        writer.write("/throughput", serialize_message(Throughput(completed=i)), 10**8 * i)
    writer._stream.flush()  # bytes handed to the OS, as a killed process leaves them
    return writer


def _complete_bag(path):
    from msgs_schema.msg import EscParameter, EscState, StationState, StationStatus, Throughput

    with BagWriter(path) as writer:
        for topic, name in [("/throughput", "Throughput"), ("/esc/state", "EscState"),
                            ("/station_status", "StationStatus")]:
            writer.add_topic(topic, f"msgs_schema/msg/{name}", QOS)
        for i in range(20):
            stamp = Time(sec=300 * i)
            writer.write("/throughput", serialize_message(Throughput(
                window_end=stamp, rate_per_hour=100.0 + i, station_ids=["s1", "s2"],
                station_completed=[i, 2 * i])), 10**9 * i)
            esc = EscState(update_index=i, parameters=[
                EscParameter(name="rho", theta_hat=0.01 * i, applied_raw=1.0 + 0.1 * i)])
            esc.header.stamp = stamp
            writer.write("/esc/state", serialize_message(esc), 10**9 * i)
            status = StationStatus(stations=[StationState(id="s1", requests_queued=i % 4,
                                                          robots_waiting=i % 3)])
            status.header.stamp = stamp
            writer.write("/station_status", serialize_message(status), 10**9 * i)
    return path


def test_recover_rebuilds_and_reports_truthfully(tmp_path):
    bag_dir = tmp_path / "crash"
    writer = _crashed_bag(bag_dir)
    before = Bag(bag_dir).info
    assert not before.complete and before.message_count == 91  # last flush at 9.0 s
    report = recover(bag_dir)
    assert not report.was_complete
    assert report.kept == {"/throughput": 91, "/clock": 0} and report.kept_total == 91
    assert report.backup_path == bag_dir / "crash_0.mcap.bak"
    assert "kept 91 messages" in report.line() and "\n" not in report.line()
    after = Bag(bag_dir)
    assert after.info.complete and after.info.message_count == 91
    from rclpy.serialization import deserialize_message

    from msgs_schema.msg import Throughput
    kept = [deserialize_message(m.data, Throughput).completed for m in after.messages()]
    assert kept == list(range(91))
    meta = md.read_metadata_yaml(bag_dir)
    assert meta["message_count"] == 91 and meta["custom_data"] == {"run": "r1"}
    assert meta["relative_file_paths"] == ["crash_0.mcap"]
    assert (bag_dir / "metadata.yaml.bak").exists()
    assert recover(bag_dir).was_complete  # second run: nothing to do
    writer._stream.close()


def test_recover_refuses_to_overwrite_backup_and_no_backup_mode(tmp_path):
    bag_dir = tmp_path / "crash"
    _crashed_bag(bag_dir)._stream.close()
    (bag_dir / "crash_0.mcap.bak").write_bytes(b"older")
    original = (bag_dir / "crash_0.mcap").read_bytes()
    with pytest.raises(BagError, match="already exists"):
        recover(bag_dir)
    assert (bag_dir / "crash_0.mcap").read_bytes() == original
    report = recover(bag_dir, backup=False)
    assert report.backup_path is None and report.kept_total == 91
    assert (bag_dir / "crash_0.mcap.bak").read_bytes() == b"older"


def test_truncated_beyond_repair(tmp_path):
    source = _complete_bag(tmp_path / "full")
    data = (source / "full_0.mcap").read_bytes()
    truncated = tmp_path / "t.mcap"
    truncated.write_bytes(data[:200])  # inside the only chunk
    with pytest.raises(BagError, match="nothing to recover"):
        recover(truncated)
    assert truncated.read_bytes() == data[:200]


def _run_cli(*args):
    result = subprocess.run([sys.executable, "-P", "-m", "fc_bag.cli", *map(str, args)],
                            capture_output=True, text=True, timeout=60)
    return result.returncode, result.stdout, result.stderr


@pytest.mark.parametrize("make", ["missing", "not_mcap", "garbage_mcap", "empty_dir", "truncated"])
def test_bad_paths_exit_2_with_one_line(tmp_path, make):
    path = {"missing": tmp_path / "nope", "not_mcap": tmp_path / "x.txt",
            "garbage_mcap": tmp_path / "g.mcap", "empty_dir": tmp_path / "d",
            "truncated": tmp_path / "t.mcap"}[make]
    if make == "not_mcap":
        path.write_text("hello")
    elif make == "garbage_mcap":
        path.write_bytes(b"\x00" * 64)
    elif make == "empty_dir":
        path.mkdir()
    elif make == "truncated":
        path.write_bytes(b"\x89MCAP0\r\n\x01\x05")
    for command in (["recover"], ["export", "--out", tmp_path / "o"]):
        code, out, err = _run_cli(command[0], path, *command[1:])
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and err.startswith("fc-bag: error: "), err
        assert "Traceback" not in err


def test_cli_info_and_export_in_process(tmp_path, capsys):
    bag_dir = _complete_bag(tmp_path / "run")
    assert cli.main(["info", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert "complete:  yes" in out and "messages:  60" in out and "/esc/state" in out
    assert cli.main(["export", str(bag_dir), "--out", str(tmp_path / "out")]) == 0
    names = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert names == ["esc_parameters.png", "esc_state.csv", "station_status.csv",
                     "station_status.png", "throughput.csv", "throughput.png"]
    assert cli.main(["export", str(bag_dir), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.startswith("fc-bag: error: ")
    report = export(bag_dir, tmp_path / "out", force=True)
    assert len(report.files) == 6
    with open(tmp_path / "out" / "esc_state.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 20 and rows[3]["parameters[0].name"] == "rho"
    assert float(rows[3]["parameters[0].applied_raw"]) == pytest.approx(1.3)
    with open(tmp_path / "out" / "throughput.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert rows[2]["station_ids"] == "s1;s2" and rows[2]["station_completed"] == "2;4"
    assert rows[2]["log_time_ns"] == str(2 * 10**9)


def test_info_on_crashed_bag_says_incomplete(tmp_path, capsys):
    _crashed_bag(tmp_path / "c")._stream.close()
    assert cli.main(["info", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "complete:  no" in out and "messages:  91" in out
    assert yaml.safe_load((tmp_path / "c" / "metadata.yaml").read_text())


def test_export_skips_topic_the_installed_type_cannot_decode(tmp_path):
    from msgs_schema.msg import Throughput

    with BagWriter(tmp_path / "old") as writer:
        writer.add_topic("/esc/state", "msgs_schema/msg/EscState", QOS,
                         schema_def=("ros2msg", "float64 only_field\n"))
        writer.add_topic("/throughput", "msgs_schema/msg/Throughput", QOS)
        writer.write("/esc/state", b"\x00\x01\x00\x00\x01", 1)
        writer.write("/throughput", serialize_message(Throughput(completed=3)), 2)
    report = export(tmp_path / "old", tmp_path / "out")
    assert report.skipped == {"/esc/state": "cannot deserialize msgs_schema/msg/EscState with "
                              "the installed type (the recorded definition differs from the "
                              "installed one)"}
    assert sorted(p.name for p in report.files) == ["throughput.csv", "throughput.png"]
