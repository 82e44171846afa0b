"""Read rosbag2 MCAP bags (a bag directory of one or more files, or a bare ``.mcap``),
checking every CRC. No rclpy.

A bag directory's files are the ``.mcap`` files in it and those its
``metadata.yaml`` lists (``relative_file_paths``), in index order
(``bag_0.mcap``, ``bag_1.mcap``, ...: a split bag, or one a respawned recorder
continued). Opening a bag reads each file once in file order with mcap's
``StreamReader(validate_crcs=True)`` and checks every chunk with
``breakup_chunk(validate_crc=True)``. ``info`` (a BagInfo, with a FileInfo per
file in ``info.files``) then says what the bag holds and what is wrong with it,
file by file:

- ``complete``: the file ends with its footer (a closed recording); the bag is
  complete when every file is;
- ``damage``: the corrupt parts of a file, each with its byte offset. A chunk
  whose CRC or data is bad is skipped and the scan goes on after it (its
  messages are lost, their number taken from the message indexes after it). A
  record that cannot be parsed in a complete file ends the scan there;
- ``stop_offset``/``stop_reason``: where the scan of an incomplete file (a
  crashed or cut recording) ended; the readable part is everything before;
- ``metadata_problem``: ``metadata.yaml`` missing, unreadable, not listing a
  file or listing a missing one, or, for complete and intact files, counting
  other messages than they hold (``metadata.mismatch``).

``messages()`` reads the files again, CRCs included, and yields every message
of every file: a message recorded twice (a transient-local publisher re-sends
its history to a respawned recorder) comes twice, since a bag is a record of
what was received. The order is log time across all files when every file is
complete and intact (mcap's ``SeekingReader(validate_crcs=True)`` per file,
merged); otherwise file after file, each in log-time order if complete and
intact, else in file order (the recording order). It raises CorruptBagError
for a corrupt file unless ``allow_partial``, which skips the corrupt chunks.
``check()`` is what a command calls before using a bag: it raises for a
corrupt file and returns the warnings to show.
"""

import heapq
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

from fc_bag import metadata as md

_MAGIC = b"\x89MCAP0\r\n"


class BagError(Exception):
    """A path that is not a readable bag; the message is one line for the user."""


class CorruptBagError(BagError):
    """The file has corrupt parts; the message names the file, each part's
    offset and what is still readable."""


class BagMessage(NamedTuple):
    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: str
    type_description_hash: str
    schema_encoding: str
    schema_text: str
    message_count: int = 0  # readable messages


@dataclass
class Damage:
    """A corrupt part of the file at byte ``offset``: chunk number ``chunk``
    (0-based, in file order) with the messages it held and their log-time span,
    or (``chunk`` None) a record after which nothing could be read."""
    offset: int
    reason: str
    chunk: int | None = None
    lost_messages: int = 0
    start_ns: int = 0
    end_ns: int = 0

    def line(self):
        if self.chunk is None:
            return (f"unreadable record at offset {self.offset} ({self.reason}); "
                    "nothing after it could be read")
        return (f"chunk {self.chunk} at offset {self.offset} is corrupt ({self.reason}): "
                f"{self.lost_messages} messages lost, log time "
                f"{self.start_ns / 1e9:.3f}-{self.end_ns / 1e9:.3f} s")


@dataclass
class FileInfo:
    """What one ``.mcap`` file of a bag holds (``topics`` count readable messages)
    and what is wrong with it (see the module docstring)."""
    mcap_path: Path
    file_size: int = 0
    topics: dict = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    complete: bool = False
    stop_offset: int | None = None
    stop_reason: str | None = None
    rosbag2_metadata: str | None = None
    chunk_count: int = 0
    damage: list = field(default_factory=list)
    orphaned: int = 0  # messages of channels defined only in a corrupt chunk

    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    @property
    def duration_ns(self):
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    @property
    def corrupt(self):
        return bool(self.damage)

    @property
    def intact(self):
        """Complete and not corrupt: its counts are final."""
        return self.complete and not self.corrupt

    @property
    def good_chunks(self):
        return self.chunk_count - sum(d.chunk is not None for d in self.damage)

    @property
    def stop(self):
        """Where the scan of an incomplete file stopped, for the user."""
        if self.stop_offset is None:
            return "end of file"
        return f"offset {self.stop_offset} of {self.file_size} bytes ({self.stop_reason})"

    def readable(self):
        """What can be read, in one phrase."""
        return _readable(self.message_count, self.good_chunks, self.chunk_count, self.duration_ns)

    def corruption(self):
        """One line naming the file, every corrupt part and what is still readable."""
        orphaned = (f"; {self.orphaned} messages of channels defined in a corrupt chunk "
                    "cannot be read" if self.orphaned else "")
        return (f"{self.mcap_path}: corrupt: {'; '.join(d.line() for d in self.damage)}"
                f"{orphaned}; still readable: {self.readable()}")

    def incompleteness(self):
        """One line naming the file (without a footer), where its scan stopped and what
        is readable."""
        return (f"{self.mcap_path}: incomplete (no footer: a crashed or cut recording); "
                f"only the part before {self.stop} is read: {self.readable()}; "
                "fc-bag recover rebuilds it")

    def nothing_readable(self):
        """One line: the file has no readable message, and where its scan stopped."""
        return f"{self.mcap_path}: no readable message before {self.stop}"

    def metadata_entry(self):
        """This file as ``metadata.bag_metadata`` takes it (readable messages only)."""
        return {"path": self.mcap_path.name, "starting_time_ns": self.start_ns or 0,
                "duration_ns": self.duration_ns,
                "topics": [{"name": t.name, "type": t.type,
                            "offered_qos_profiles": t.offered_qos_profiles,
                            "type_description_hash": t.type_description_hash,
                            "message_count": t.message_count} for t in self.topics.values()]}


def _readable(messages, good_chunks, chunks, duration_ns, files=1):
    in_files = f" in {files} files" if files > 1 else ""
    return (f"{messages} messages in {good_chunks} of {chunks} chunks{in_files} "
            f"over {duration_ns / 1e9:.3f} s")


@dataclass
class BagInfo:
    """What a bag holds, over all its ``files`` (FileInfo, in index order), and
    what is wrong with it. ``path`` is the bag directory, or the ``.mcap`` file
    opened alone (``bag_dir`` None). ``topics`` merges the files' topics: each
    topic as its first file has it, with the readable messages of all files."""
    path: Path
    bag_dir: Path | None
    files: list
    metadata_problem: str | None = None
    topics: dict = field(init=False)

    def __post_init__(self):
        self.topics = {}
        for f in self.files:
            for name, topic in f.topics.items():
                if name in self.topics:
                    self.topics[name].message_count += topic.message_count
                else:
                    self.topics[name] = replace(topic)

    @property
    def message_count(self):
        return sum(f.message_count for f in self.files)

    @property
    def start_ns(self):
        return min((f.start_ns for f in self.files if f.start_ns is not None), default=None)

    @property
    def end_ns(self):
        return max((f.end_ns for f in self.files if f.end_ns is not None), default=None)

    @property
    def duration_ns(self):
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    @property
    def complete(self):
        """Every file has its footer."""
        return all(f.complete for f in self.files)

    @property
    def corrupt(self):
        return any(f.corrupt for f in self.files)

    @property
    def intact(self):
        return all(f.intact for f in self.files)

    @property
    def chunk_count(self):
        return sum(f.chunk_count for f in self.files)

    def readable(self):
        """What can be read over all files, in one phrase."""
        return _readable(self.message_count, sum(f.good_chunks for f in self.files),
                         self.chunk_count, self.duration_ns, len(self.files))

    def corruption(self):
        """One line naming each corrupt file, its corrupt parts and what is still
        readable in it."""
        return "; ".join(f.corruption() for f in self.files if f.corrupt)

    def nothing_readable(self):
        """One line naming each file and where its scan stopped (for a bag with no
        readable message)."""
        return "; ".join(f.nothing_readable() for f in self.files)

    def warnings(self):
        """One line per problem that leaves the readable data usable: each incomplete
        file, and a bad ``metadata.yaml``."""
        lines = [f.incompleteness() for f in self.files if not f.complete]
        if self.metadata_problem:
            lines.append(f"{self.metadata_problem}; fc-bag recover rebuilds it from "
                         f"{', '.join(f.mcap_path.name for f in self.files)}")
        return lines


def resolve(path):
    """(bag_dir or None, [mcap paths], metadata or None, metadata problem or None) for a
    bag directory or an ``.mcap`` file.

    A directory's files are its ``*.mcap`` files and the existing files its
    ``metadata.yaml`` lists, sorted by index (``metadata.file_order``). A
    damaged ``metadata.yaml`` does not hide the files next to it: it is
    returned as a problem. Raises BagError when ``path`` is neither, or is a
    directory without an ``.mcap`` file.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path}: not an .mcap file or bag directory")
        return None, [path], None, None
    if not path.is_dir():
        raise BagError(f"{path}: no such bag")
    meta, problem = None, None
    try:
        meta = md.read_metadata_yaml(path)
    except ValueError as err:
        problem = str(err)
    if meta is None and problem is None:
        problem = f"{path / md.METADATA_FILE}: missing"
    listed = meta.get("relative_file_paths") if meta else None
    listed = [path / p for p in listed if isinstance(p, str)] if isinstance(listed, list) else []
    files = {p for p in [*listed, *path.glob("*.mcap")] if p.is_file()}
    if not files:
        raise BagError(f"{path}: no .mcap file in bag directory")
    return path, sorted(files, key=lambda p: md.file_order(p.name)), meta, problem


def _topic(channel, schema):
    return TopicInfo(
        name=channel.topic, type=schema.name if schema else "",
        serialization_format=channel.message_encoding,
        offered_qos_profiles=channel.metadata.get("offered_qos_profiles", ""),
        type_description_hash=channel.metadata.get("topic_type_hash", ""),
        schema_encoding=schema.encoding if schema else "",
        schema_text=schema.data.decode(errors="replace") if schema else "")


def _reason(err):
    if isinstance(err, (EndOfFile, struct.error)):
        return "a truncated record"
    return f"{type(err).__name__}: {err}" if str(err) else type(err).__name__


def _check_magic(mcap_path):
    with open(mcap_path, "rb") as stream:
        if stream.read(MAGIC_SIZE) != _MAGIC:
            raise BagError(f"{mcap_path}: not an MCAP file")


def _summary_at_end(mcap_path):
    """(True, summary or None) when the file ends with a readable footer and its magic;
    (False, None) for a file without (a crashed or cut recording)."""
    with open(mcap_path, "rb") as stream:
        if stream.seek(0, os.SEEK_END) < 3 * MAGIC_SIZE:
            return False, None
        stream.seek(-MAGIC_SIZE, os.SEEK_END)
        if stream.read(MAGIC_SIZE) != _MAGIC:
            return False, None
        stream.seek(0)
        try:
            return True, make_reader(stream).get_summary()
        except Exception:  # noqa: BLE001 - corrupt bytes raise anything: no usable footer
            return False, None


class _ChunkStart(NamedTuple):
    """Marks a chunk in the walk; ``error`` is why its records could not be read."""
    chunk: Chunk
    error: Exception | None


class _Stop(NamedTuple):
    """Ends the walk: the record at this offset could not be read."""
    error: Exception


class BagFile:
    """One ``.mcap`` file of a bag: scanned at construction into ``info`` (a FileInfo);
    ``messages()`` reads it again. Raises BagError if it is not MCAP."""

    def __init__(self, mcap_path):
        _check_magic(mcap_path)
        self.info = FileInfo(mcap_path=mcap_path, file_size=mcap_path.stat().st_size)
        self._channels = {}  # channel id -> topic name
        self.info.complete, summary = _summary_at_end(mcap_path)
        self._scan(summary)

    def _add_channel(self, channel, schemas):
        if channel.id not in self._channels:
            self._channels[channel.id] = channel.topic
            self.info.topics[channel.topic] = _topic(channel, schemas.get(channel.schema_id))

    def _walk(self):
        """(offset, item) in file order: each record, a chunk as a ``_ChunkStart`` followed by
        its records when they pass the CRC check, and a final ``_Stop`` at a record that cannot
        be read."""
        with open(self.info.mcap_path, "rb") as stream:
            records = StreamReader(stream, emit_chunks=True, validate_crcs=True).records
            while True:
                offset = stream.tell()
                try:
                    record = next(records)
                except StopIteration:
                    return
                except Exception as err:  # noqa: BLE001 - corrupt bytes raise anything
                    yield offset, _Stop(err)
                    return
                if not isinstance(record, Chunk):
                    yield offset, record
                    continue
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as err:  # noqa: BLE001 - CRC mismatch, bad compression, bad records
                    yield offset, _ChunkStart(record, err)
                    continue
                yield offset, _ChunkStart(record, None)
                for item in inner:
                    yield offset, item

    def _scan(self, summary):
        info = self.info
        schemas = dict(summary.schemas) if summary else {}
        for channel in (summary.channels.values() if summary else ()):
            self._add_channel(channel, schemas)
        bad_chunk = None  # the Damage of the chunk just read, if corrupt: its indexes follow
        for offset, item in self._walk():
            if isinstance(item, _ChunkStart):
                bad_chunk = None
                if item.error is not None:
                    bad_chunk = Damage(offset, _reason(item.error), chunk=info.chunk_count,
                                       start_ns=item.chunk.message_start_time,
                                       end_ns=item.chunk.message_end_time)
                    info.damage.append(bad_chunk)
                info.chunk_count += 1
            elif isinstance(item, _Stop):
                if info.complete:
                    info.damage.append(Damage(offset, _reason(item.error)))
                else:
                    info.stop_offset, info.stop_reason = offset, _reason(item.error)
            elif isinstance(item, MessageIndex) and bad_chunk is not None:
                bad_chunk.lost_messages += len(item.records)
            elif isinstance(item, Schema):
                schemas.setdefault(item.id, item)
            elif isinstance(item, Channel):
                self._add_channel(item, schemas)
            elif isinstance(item, Message):
                self._count(item)
            elif isinstance(item, Metadata) and item.name == "rosbag2":
                info.rosbag2_metadata = item.metadata.get("serialized_metadata")
            elif isinstance(item, Footer):
                info.complete = True

    def _count(self, message):
        info = self.info
        if message.channel_id not in self._channels:
            info.orphaned += 1
            return
        info.topics[self._channels[message.channel_id]].message_count += 1
        t = message.log_time
        info.start_ns = t if info.start_ns is None else min(info.start_ns, t)
        info.end_ns = t if info.end_ns is None else max(info.end_ns, t)

    def messages(self, wanted, allow_partial):
        """Messages of the topics in ``wanted`` (all if None), CRC-checked as they are read:
        log-time order for a complete, intact file, else file order. Raises
        CorruptBagError for a chunk found corrupt unless ``allow_partial``."""
        if self.info.intact:
            yield from self._indexed_messages(wanted)
            return
        for offset, item in self._walk():
            if isinstance(item, _ChunkStart) and item.error is not None and not allow_partial:
                raise CorruptBagError(f"{self.info.mcap_path}: the chunk at offset {offset} "
                                      f"became corrupt after it was opened ({_reason(item.error)})")
            if isinstance(item, Message) and item.channel_id in self._channels:
                topic = self._channels[item.channel_id]
                if wanted is None or topic in wanted:
                    yield BagMessage(topic, item.data, item.log_time, item.publish_time)

    def _indexed_messages(self, wanted):
        with open(self.info.mcap_path, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True)
            try:
                for _, channel, message in reader.iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True):
                    yield BagMessage(channel.topic, message.data, message.log_time,
                                     message.publish_time)
            except Exception as err:  # noqa: BLE001 - the file changed since it was opened
                raise CorruptBagError(f"{self.info.mcap_path}: became unreadable after it was "
                                      f"opened ({_reason(err)})") from err


class Bag:
    """An opened bag, every file of it scanned: ``info`` (a BagInfo), ``files`` (a
    BagFile each), ``check()`` and ``messages()`` (see the module docstring).

    Raises BagError if the path is not a bag or a file is not MCAP; corrupt or
    incomplete files open, and ``info`` says what is wrong with each.
    """

    def __init__(self, path):
        bag_dir, paths, meta, problem = resolve(path)
        self.files = [BagFile(p) for p in paths]  # info.files[i] is files[i].info
        files = [f.info for f in self.files]
        if meta is not None:
            why = md.mismatch(meta, [(f.mcap_path.name, f.message_count if f.intact else None)
                                     for f in files])
            problem = f"{bag_dir / md.METADATA_FILE}: {why}" if why else None
        self.info = BagInfo(path=Path(path), bag_dir=bag_dir, files=files,
                            metadata_problem=problem)

    def check(self, *, allow_partial=False):
        """The warnings to show before the bag is used: incomplete files, bad
        ``metadata.yaml`` and, with ``allow_partial``, the corrupt parts. Raises
        CorruptBagError, naming each corrupt file, without ``allow_partial``."""
        if self.info.corrupt and not allow_partial:
            raise CorruptBagError(f"{self.info.corruption()}; --allow-partial uses the readable "
                                  "part, fc-bag recover rebuilds the file without the damage")
        return ([self.info.corruption()] if self.info.corrupt else []) + self.info.warnings()

    def messages(self, topics=None, *, allow_partial=False) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all if None) of every file, every chunk CRC-checked as it
        is read, duplicates across files included: in log-time order over all files when
        each is complete and intact, else file after file (see the module docstring).
        Raises CorruptBagError for a corrupt file, or a chunk found corrupt while
        reading, unless ``allow_partial`` (then corrupt chunks are skipped)."""
        if self.info.corrupt and not allow_partial:
            raise CorruptBagError(self.info.corruption())
        wanted = None if topics is None else set(topics)
        if wanted is not None and not wanted:
            return
        streams = [f.messages(wanted, allow_partial) for f in self.files]
        if self.info.intact and len(streams) > 1:
            yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)
            return
        for stream in streams:
            yield from stream
