"""A rosbag2-layout MCAP bag writer for serialized (CDR) messages. No rclpy.

Layout (what ``ros2 bag record -s mcap`` on Jazzy produces)::

    <bag_dir>/metadata.yaml
    <bag_dir>/<bag_dir name>_0.mcap   profile ros2, ros2msg schemas, cdr channels
    <bag_dir>/<bag_dir name>_1.mcap   ... when a recording continues the bag (``previous_files``)

Crash safety: the open chunk is closed, written and flushed (and fsync'ed
unless ``fsync=False``) whenever ``flush_period_s`` of wall time has passed,
checked on every ``write`` and on ``maybe_flush`` (call it from a timer when
messages are sparse). After a SIGKILL the file lacks its summary and footer
but every flushed chunk is readable; ``fc_bag.recover`` rebuilds it.
``metadata.yaml`` is written at open, rewritten at each flush with the counts
flushed so far, and rewritten at ``close``.

A write that fails (a full disk above all) stops the writer for good: the
``.mcap`` is truncated back to the end of its last flushed chunk, so that it
reads as a crashed recording with every flushed message and nothing half
written (which also gives back the space of the failed chunk), and
``metadata.yaml`` stays as written at that flush. The call raises
``fsio.WriteError`` (an OSError with the cause's errno) naming the cause
(``disk full (ENOSPC)``), the file and what was kept; later calls raise it
again and ``close`` does nothing. ``fc_bag.recover`` rebuilds such a bag.

Not thread-safe: call from one thread (an rclpy single-threaded executor).
"""

import functools
import os
import shutil
import time
from contextlib import suppress
from pathlib import Path

from mcap.writer import CompressionType, Writer

from fc_bag import fsio, schema
from fc_bag import metadata as md

CHUNK_SIZE_BYTES = 768 * 1024  # mcap-cpp's default, which rosbag2 keeps
_COMPRESSIONS = {None: CompressionType.NONE, "zstd": CompressionType.ZSTD}


def _installed_definition(type_name):
    try:
        return "ros2msg", schema.message_definition(type_name)
    except schema.SchemaNotFoundError:
        return "unknown", ""


def _stops_on_os_error(method):
    """Run a BagWriter method; an OSError in it stops the writer (``BagWriter._fail``)."""
    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except OSError as err:
            if self._failure is not None:
                raise
            self._fail(err)
    return guarded


def next_file_name(bag_dir):
    """The name of the next file of the bag in ``bag_dir``: ``<bag_dir name>_<n>.mcap``
    with ``n`` one past the highest index of its ``.mcap`` files and their ``.bak``
    backups (``fc_bag.recover``), so that neither is ever written over; 0 in an
    empty or missing directory."""
    bag_dir = Path(bag_dir)
    names = [p.name.removesuffix(".bak") for p in bag_dir.iterdir()] if bag_dir.is_dir() else []
    indexes = [i for i in map(md.file_index, names) if i is not None]
    return md.file_name(bag_dir, max(indexes, default=-1) + 1)


class BagWriter:
    """Write a rosbag2 bag directory: its first file, or its next one (``previous_files``).

    ``compression="zstd"`` compresses MCAP chunks (rosbag2's ``zstd_fast``
    storage preset); metadata then still says ``compression_format: ""``, as
    rosbag2 does, since no rosbag2 file/message compression is involved.

    ``file_name`` replaces the default ``<bag_dir name>_0.mcap`` (recovery
    writes under the original name); ``clock`` is the wall clock of the flush
    period (injectable for tests).

    ``previous_files`` continues an existing bag: the file entries (as
    ``metadata.bag_metadata`` takes them) of the ``.mcap`` files already in
    ``bag_dir``, which is then neither refused nor emptied. The new file is
    ``next_file_name(bag_dir)`` (``<bag_dir name>_<n>.mcap``, one past the
    highest index there) unless ``file_name``, and ``metadata.yaml`` (and the
    file's rosbag2 record) describe the previous files and this one, totals
    over all. The previous files are not opened.

    Raises FileExistsError if ``bag_dir`` exists and is not empty unless
    ``overwrite`` (which deletes it first) or ``previous_files``, or if the
    file to write exists already; ValueError on an unknown compression, a
    non-positive flush period, or ``overwrite`` with ``previous_files``;
    RuntimeError with mcap < 1.6; ``fsio.WriteError`` from any method when the
    file system fails a write (see the module docstring).
    """

    def __init__(self, bag_dir, *, compression=None, overwrite=False, flush_period_s=1.0,
                 fsync=True, custom_data=None, file_name=None, previous_files=None,
                 clock=time.monotonic):
        if compression not in _COMPRESSIONS:
            raise ValueError(f"compression must be one of None, 'zstd'; got {compression!r}")
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s}")
        if overwrite and previous_files is not None:
            raise ValueError("overwrite and previous_files exclude each other")
        if not hasattr(Writer, "flush"):
            raise RuntimeError("fc_bag needs mcap>=1.6 (Writer.flush closes the open chunk)")
        self.bag_dir = Path(bag_dir)
        self._previous_files = list(previous_files or ())
        if self.bag_dir.exists() and previous_files is None:
            if not self.bag_dir.is_dir():
                raise FileExistsError(f"{self.bag_dir} exists and is not a directory")
            if any(self.bag_dir.iterdir()):
                if not overwrite:
                    raise FileExistsError(
                        f"bag directory {self.bag_dir} exists and is not empty (use overwrite)")
                shutil.rmtree(self.bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or (md.file_name(self.bag_dir, 0) if previous_files is None
                                       else next_file_name(self.bag_dir))
        self.path = self.bag_dir / self.file_name
        self._custom_data = dict(custom_data or {})
        self._flush_period_s = flush_period_s
        self._fsync = fsync
        self._clock = clock
        self._schema_ids = {}
        self._topics = {}  # name -> dict(type, qos, hash, channel_id, message_count)
        self._start_ns = None
        self._end_ns = None
        self._closed = False
        self._pending = False
        self._failure = None
        self._flushed_bytes = 0
        self._flushed_messages = 0
        self._stream = open(self.path, "xb")  # never over a file of the bag
        self._mcap = Writer(self._stream, chunk_size=CHUNK_SIZE_BYTES,
                            compression=_COMPRESSIONS[compression])
        self._start()

    @_stops_on_os_error
    def _start(self):
        self._mcap.start(profile="ros2", library="fc_bag (python mcap)")
        self._flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def message_count(self):
        """Messages written so far (flushed or not)."""
        return sum(t["message_count"] for t in self._topics.values())

    @_stops_on_os_error
    def add_topic(self, name, type_name, qos_profiles_yaml, *, type_hash=None, schema_def=None):
        """Create the channel (and the type's schema on first use) for ``name``.

        ``qos_profiles_yaml`` is the ``offered_qos_profiles`` string (see
        ``metadata.dump_qos_profiles``); ``type_hash`` defaults to the hash
        in the type's installed description; ``schema_def`` (encoding, text)
        to the definition built from the installed ``.msg`` files, and a type
        without one gets an empty schema of encoding ``unknown``, as rosbag2 does. Adding a
        known topic again is a no-op. Raises ValueError after close or for
        unparsable QoS text, ``fsio.WriteError`` after a failed write.
        """
        self._check_open()
        if name in self._topics:
            return
        md.load_qos_profiles(qos_profiles_yaml)  # validate before it is stored
        if type_name not in self._schema_ids:
            encoding, text = schema_def or _installed_definition(type_name)
            self._schema_ids[type_name] = self._mcap.register_schema(
                name=type_name, encoding=encoding, data=text.encode())
        type_hash = schema.type_hash(type_name) if type_hash is None else type_hash
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schema_ids[type_name],
            metadata={"offered_qos_profiles": qos_profiles_yaml, "topic_type_hash": type_hash})
        self._topics[name] = {"type": type_name, "qos": qos_profiles_yaml, "hash": type_hash,
                              "channel_id": channel_id, "message_count": 0}
        self._write_metadata_yaml()

    @_stops_on_os_error
    def write(self, topic, cdr, log_time_ns, publish_time_ns=None):
        """Append one serialized message; ``publish_time_ns`` defaults to ``log_time_ns``.

        Raises KeyError for a topic not added, ValueError after close or for a
        negative time, ``fsio.WriteError`` when this or an earlier write failed.
        """
        self._check_open()
        if log_time_ns < 0:
            raise ValueError(f"log_time_ns must be >= 0, got {log_time_ns}")
        entry = self._topics[topic]
        self._mcap.add_message(
            channel_id=entry["channel_id"], log_time=int(log_time_ns), data=bytes(cdr),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=0)
        entry["message_count"] += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
        self._pending = True
        self.maybe_flush()

    @_stops_on_os_error
    def maybe_flush(self):
        """Flush if messages are pending and ``flush_period_s`` has passed; True if it did."""
        if self._closed or not self._pending:
            return False
        if self._clock() - self._last_flush < self._flush_period_s:
            return False
        self._flush()
        return True

    @_stops_on_os_error
    def close(self):
        """Write the rosbag2 Metadata record, summary, footer and the final metadata.yaml.

        Idempotent, and a no-op after a failed write."""
        if self._closed:
            return
        self._closed = True
        serialized = md.to_yaml(self.metadata())
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized})
        self._mcap.finish()
        self._sync()
        self._stream.close()
        self._write_metadata_yaml()

    def metadata(self):
        """The BagMetadata mapping of the bag: the previous files and everything written
        to this one so far."""
        start = self._start_ns or 0
        this_file = {
            "path": self.file_name, "starting_time_ns": start,
            "duration_ns": (self._end_ns - start) if self._end_ns is not None else 0,
            "topics": [{"name": name, "type": t["type"], "offered_qos_profiles": t["qos"],
                        "type_description_hash": t["hash"], "message_count": t["message_count"]}
                       for name, t in self._topics.items()]}
        return md.bag_metadata(files=[*self._previous_files, this_file],
                               custom_data=self._custom_data)

    def _check_open(self):
        if self._failure is not None:
            raise self._failure
        if self._closed:
            raise ValueError(f"bag {self.bag_dir} is closed")

    def _flush(self):
        self._mcap.flush()
        self._sync()
        self._pending = False
        self._last_flush = self._clock()
        self._write_metadata_yaml()

    def _fail(self, err):
        """Stop for good after ``err``: close the stream, cut the file back to its last
        flush, raise (now and on every later call) a WriteError saying so."""
        self._closed = True
        with suppress(OSError):  # flushing the buffer fails again; the descriptor is closed anyway
            self._stream.close()
        with suppress(OSError):  # shrinking needs no space; if it fails, recover drops the tail
            os.truncate(self.path, self._flushed_bytes)
        self._failure = fsio.WriteError(
            err, getattr(err, "path", self.path),
            f"recording stopped: {self.file_name} keeps the {self._flushed_messages} messages "
            f"flushed before ({self._flushed_bytes} bytes); "
            f"fc-bag recover {self.bag_dir} rebuilds it")
        raise self._failure from err

    def _sync(self):
        """Hand everything to the OS (and the disk, with fsync); the file is good up to here."""
        self._stream.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._flushed_bytes = self._stream.tell()
        self._flushed_messages = self.message_count

    def _write_metadata_yaml(self):
        md.write_metadata_yaml(self.bag_dir, self.metadata(), fsync=self._fsync)
