"""Bags an operator can trust: one or more tests per fault, each as an operator meets it.

| fault | tests |
| --- | --- |
| 4 KiB flipped inside a chunk of a complete bag | ``test_corrupt_chunk_*``, ``test_play_*`` |
| corrupt or missing ``metadata.yaml`` | ``test_bad_metadata_*`` |
| truncated bag | ``test_truncated_*``, ``test_play_*`` |
| disk full | ``test_disk_full_*`` |

A full disk cannot be mounted here (no root), so it is simulated below the
code under test: while ``open`` (and ``io.open``, which pathlib uses) is
patched, every file opened for writing is put on a ``_Disk`` with a few bytes
free, which writes what fits and then fails with ENOSPC, as write(2) does on a
full file system. The handling of that error is the real one.
"""

import builtins
import csv
import errno
import io
import os
import re
import signal
import threading

import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message

from fc_bag import cli, recorder
from fc_bag import metadata as md
from fc_bag.reader import Bag, BagError
from fc_bag.recover import recover
from fc_bag.writer import BagWriter
from fc_harness.summary import build_summary, write_summary

pytestmark = pytest.mark.faults
QOS = md.dump_qos_profiles([md.qos_profile()])
_REAL_OPEN = builtins.open


def _bag(path, n=300, per_chunk=100):
    """A complete bag of ``n`` Throughput messages (completed=i at log time i s),
    about ``per_chunk`` to a chunk (3 chunks of 20-25 KiB by default)."""
    from msgs_schema.msg import Throughput

    now = [0.0]
    with BagWriter(path, clock=lambda: now[0], fsync=False) as writer:
        writer.add_topic("/throughput", "msgs_schema/msg/Throughput", QOS)
        for i in range(n):
            now[0] = i / per_chunk
            msg = Throughput(completed=i, station_ids=[f"station{k}" for k in range(10)])
            msg.window_end.sec = 60 * i
            writer.write("/throughput", serialize_message(msg), 10**9 * i)
    return path


def _mcap(bag_dir):
    return bag_dir / f"{bag_dir.name}_0.mcap"


def _chunk_offsets(mcap_path):
    """(offset, length) of each chunk, from the file's own chunk index."""
    with open(mcap_path, "rb") as stream:
        return [(c.chunk_start_offset, c.chunk_length)
                for c in make_reader(stream).get_summary().chunk_indexes]


def _flip_inside_chunk(mcap_path, index=1, size=4096):
    """Invert ``size`` bytes in the middle of chunk ``index``; returns the chunk's offset."""
    offset, length = _chunk_offsets(mcap_path)[index]
    assert length > size + 200  # the flip stays clear of the chunk's header
    data = bytearray(mcap_path.read_bytes())
    start = offset + (length - size) // 2
    data[start:start + size] = bytes(b ^ 0xFF for b in data[start:start + size])
    mcap_path.write_bytes(bytes(data))
    return offset


def _completed(csv_path):
    with open(csv_path) as stream:
        return [int(row["completed"]) for row in csv.DictReader(stream)]


class _Disk:
    """A disk with ``free`` bytes left, shared by every file opened on it for writing."""

    def __init__(self, free):
        self.free = free

    def open(self, path, mode="r", *args, **kwargs):
        if not set(mode) & set("wax+"):
            return _REAL_OPEN(path, mode, *args, **kwargs)
        buffered = io.BufferedWriter(_DiskFile(self, path))
        return buffered if "b" in mode else io.TextIOWrapper(buffered)


class _DiskFile(io.RawIOBase):
    """A real file on a ``_Disk``: a write takes what fits, a write with nothing free
    fails with ENOSPC."""

    def __init__(self, disk, path):
        self._disk = disk
        self._file = _REAL_OPEN(path, "wb", buffering=0)

    def writable(self):
        return True

    def seekable(self):
        return True

    def seek(self, *args):
        return self._file.seek(*args)

    def fileno(self):
        return self._file.fileno()

    def write(self, data):
        if self._disk.free <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written = self._file.write(bytes(data[:self._disk.free]))
        self._disk.free -= written
        return written

    def close(self):
        self._file.close()
        super().close()


def _full_disk(monkeypatch, free):
    """Put every file opened for writing from now on on a ``_Disk`` with ``free`` bytes."""
    disk = _Disk(free)
    monkeypatch.setattr(builtins, "open", disk.open)
    monkeypatch.setattr(io, "open", disk.open)
    return disk


@pytest.fixture
def own_signals():
    """Give back the SIGINT/SIGTERM handlers an in-process recorder or player installs."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


# -- 4 KiB flipped inside a chunk of a complete bag --------------------------------

def test_corrupt_chunk_is_an_error_naming_file_and_offset(tmp_path, capsys):
    bag_dir = _bag(tmp_path / "run")
    offset = _flip_inside_chunk(_mcap(bag_dir))
    where = f"chunk 1 at offset {offset} is corrupt"

    assert cli.main(["info", str(bag_dir)]) == 1
    out, err = capsys.readouterr()
    assert "complete:  yes" in out and f"integrity: CORRUPT: run_0.mcap: {where}" in out
    assert "100 messages lost" in out and "readable:  200 messages in 2 of 3 chunks" in out
    assert err.count("\n") == 1 and err.startswith(f"fc-bag: error: {_mcap(bag_dir)}: corrupt: ")
    assert where in err and "still readable: 200 messages" in err

    out_dir = tmp_path / "csv"
    assert cli.main(["export", str(bag_dir), "--out", str(out_dir)]) == 1
    err = capsys.readouterr().err
    assert where in err and "--allow-partial" in err and not out_dir.exists()

    assert cli.main(["export", str(bag_dir), "--out", str(out_dir), "--allow-partial"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("fc-bag: warning: ") and where in err
    assert _completed(out_dir / "throughput.csv") == list(range(101)) + list(range(201, 300))

    with pytest.raises(BagError, match=f"offset {offset}"):
        list(Bag(bag_dir).messages())  # every read checks the CRCs, not only the commands
    with pytest.raises(BagError, match=where):
        build_summary(bag_dir, {})


def test_corrupt_chunk_is_dropped_by_recover_with_a_backup(tmp_path):
    bag_dir = _bag(tmp_path / "run")
    offset = _flip_inside_chunk(_mcap(bag_dir))
    damaged = _mcap(bag_dir).read_bytes()
    report = recover(bag_dir)
    assert report.rebuilt and report.kept == {"/throughput": 200}
    assert f"dropped chunk 1 at offset {offset}" in report.line()
    assert (bag_dir / "run_0.mcap.bak").read_bytes() == damaged
    info = Bag(bag_dir).info
    assert info.complete and not info.corrupt and info.metadata_problem is None


# -- corrupt or missing metadata.yaml --------------------------------------------

@pytest.mark.parametrize("fault, said", [
    ("missing", "metadata.yaml: missing"),
    ("not_yaml", "metadata.yaml: not YAML"),
    ("stale", "metadata.yaml: says 7 messages, run_0.mcap holds 300"),
])
def test_bad_metadata_is_reported_and_recover_rebuilds_it(tmp_path, capsys, fault, said):
    bag_dir = _bag(tmp_path / "run")
    meta_path = bag_dir / md.METADATA_FILE
    written = md.read_metadata_yaml(bag_dir)
    if fault == "missing":
        meta_path.unlink()
    elif fault == "not_yaml":
        meta_path.write_bytes(b"rosbag2_bagfile_information: [\x00\xff")
    else:
        md.write_metadata_yaml(bag_dir, dict(written, message_count=7))

    assert cli.main(["info", str(bag_dir)]) == 0
    assert f"metadata:  {meta_path.parent}/{said}" in capsys.readouterr().out
    assert cli.main(["export", str(bag_dir), "--out", str(tmp_path / "csv")]) == 0
    err = capsys.readouterr().err
    assert err.startswith("fc-bag: warning: ") and said in err and "fc-bag recover" in err

    assert cli.main(["recover", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert "complete and intact" in out and said in out and "rebuilt from the file" in out
    assert md.read_metadata_yaml(bag_dir) == written  # as the writer wrote it at close
    assert Bag(bag_dir).info.metadata_problem is None
    assert (bag_dir / "metadata.yaml.bak").exists() == (fault != "missing")


# -- truncated bag ------------------------------------------------------------------

def test_truncated_bag_export_warns_and_exports_the_readable_part(tmp_path, capsys):
    bag_dir = _bag(tmp_path / "run")
    mcap_path = _mcap(bag_dir)
    cut = _chunk_offsets(mcap_path)[2][0]
    mcap_path.write_bytes(mcap_path.read_bytes()[:cut + 1000])  # inside the last chunk

    out_dir = tmp_path / "csv"
    assert cli.main(["export", str(bag_dir), "--out", str(out_dir)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("wrote ")
    assert err.count("\n") == 1 and err.startswith(f"fc-bag: warning: {mcap_path}: incomplete")
    assert f"before offset {cut} of {cut + 1000} bytes (a truncated record)" in err
    assert "201 messages in 2 of 2 chunks" in err and "fc-bag recover" in err
    assert _completed(out_dir / "throughput.csv") == list(range(201))
    assert cli.main(["info", str(bag_dir)]) == 0
    assert f"readable up to offset {cut} of {cut + 1000} bytes" in capsys.readouterr().out


# -- play: corrupt and truncated bags ------------------------------------------------

@pytest.mark.ros
def test_play_refuses_a_corrupt_bag_and_warns_on_partial_ones(tmp_path, capsys, own_signals):
    corrupt = _bag(tmp_path / "corrupt")
    offset = _flip_inside_chunk(_mcap(corrupt))
    truncated = _bag(tmp_path / "cut")
    cut = _chunk_offsets(_mcap(truncated))[2][0]
    _mcap(truncated).write_bytes(_mcap(truncated).read_bytes()[:cut + 1000])
    fast = ["--rate", "0", "--delay-s", "0", "--no-clock"]

    assert cli.main(["play", str(corrupt), *fast]) == 1
    out, err = capsys.readouterr()
    assert out == "" and f"fc-bag: error: {_mcap(corrupt)}: corrupt: chunk 1 at offset {offset}" in err
    assert cli.main(["play", str(corrupt), *fast, "--allow-partial"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("played 200 messages") and f"offset {offset}" in err
    assert cli.main(["play", str(truncated), *fast]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("played 201 messages")
    assert err.startswith(f"fc-bag: warning: {_mcap(truncated)}: incomplete") and f"offset {cut}" in err


# -- disk full ----------------------------------------------------------------------

def test_disk_full_writer_stops_at_its_last_flush_and_the_bag_recovers(tmp_path, monkeypatch):
    from msgs_schema.msg import Throughput

    disk = _full_disk(monkeypatch, free=60_000)
    bag_dir = tmp_path / "full"
    now = [0.0]
    writer = BagWriter(bag_dir, clock=lambda: now[0], fsync=False)
    writer.add_topic("/throughput", "msgs_schema/msg/Throughput", QOS)
    with pytest.raises(OSError) as failed:
        for i in range(10_000):
            now[0] = i / 50
            writer.write("/throughput", serialize_message(Throughput(completed=i)), 10**9 * i)
    err = failed.value
    assert err.errno == errno.ENOSPC and disk.free == 0
    message = str(err)
    kept = int(re.search(r"keeps the (\d+) messages flushed", message).group(1))
    assert "disk full (ENOSPC) writing " in message and str(writer.path) in message
    assert f"fc-bag recover {bag_dir}" in message and kept > 0
    with pytest.raises(OSError, match="disk full"):
        writer.write("/throughput", b"", 1)
    writer.close()  # nothing left to write: no second error

    info = Bag(bag_dir).info
    assert not info.complete and not info.corrupt and info.message_count == kept
    assert md.read_metadata_yaml(bag_dir)["message_count"] <= kept  # as at the last good flush
    original = writer.path.read_bytes()
    with pytest.raises(BagError, match=r"not recovered: disk full \(ENOSPC\)"):
        recover(bag_dir)  # still full: says so and leaves the bag as it was
    assert writer.path.read_bytes() == original and sorted(os.listdir(bag_dir)) == [
        "full_0.mcap", "metadata.yaml"]
    monkeypatch.undo()  # space freed
    report = recover(bag_dir)
    assert report.kept == {"/throughput": kept} and Bag(bag_dir).info.complete
    got = [deserialize_message(m.data, Throughput).completed for m in Bag(bag_dir).messages()]
    assert got == list(range(kept))


@pytest.mark.ros
def test_disk_full_recorder_exits_1_naming_enospc_and_the_bag_recovers(
        tmp_path, monkeypatch, capsys, rclpy_context, own_signals):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from msgs_schema.msg import Throughput

    _full_disk(monkeypatch, free=40_000)
    node = Node("faults_pub", context=rclpy_context)
    publisher = node.create_publisher(Throughput, "/faults/throughput",
                                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    done = threading.Event()

    def publish():
        i = 0
        while not done.wait(0.005):
            publisher.publish(Throughput(completed=i, station_ids=["s1", "s2"]))
            i += 1

    thread = threading.Thread(target=publish)
    thread.start()
    bag_dir = tmp_path / "bag"
    try:
        status = recorder.main(["--out", str(bag_dir), "--flush-period-s", "0.1",
                                "--duration-s", "60",
                                "--topics", "/faults/throughput:msgs_schema/msg/Throughput"])
    finally:
        done.set()
        thread.join()
        node.destroy_node()
    out, err = capsys.readouterr()
    assert status == 1 and out == "", err
    assert err.count("\n") == 1 and err.startswith("fc_bag.recorder: error: [Errno 28] disk full (ENOSPC) writing ")
    kept = int(re.search(r"keeps the (\d+) messages flushed", err).group(1))
    assert f"fc-bag recover {bag_dir}" in err and kept > 0
    info = Bag(bag_dir).info
    assert not info.complete and not info.corrupt and info.message_count == kept
    monkeypatch.undo()
    assert recover(bag_dir).kept == {"/faults/throughput": kept}
    got = [deserialize_message(m.data, Throughput).completed for m in Bag(bag_dir).messages()]
    assert got == list(range(got[0], got[0] + kept))  # a gap-free stretch of what was sent


def test_disk_full_summary_keeps_the_previous_file_and_names_enospc(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    summary = {"windows": [{"t_end": float(i), "completed": i} for i in range(2000)]}
    for previous in ('{"old": true}\n', None):
        if previous is None:
            path.unlink()
        else:
            path.write_text(previous)
        with monkeypatch.context() as patch, pytest.raises(OSError) as failed:
            _full_disk(patch, free=4096)
            write_summary(summary, path)
        assert failed.value.errno == errno.ENOSPC
        assert f"disk full (ENOSPC) writing {path}" in str(failed.value)
        assert (path.read_text() if path.exists() else None) == previous  # never a 0-byte file
        assert os.listdir(tmp_path) == ([] if previous is None else ["summary.json"])
    write_summary(summary, path)
    assert path.read_text().startswith('{\n "windows"')
