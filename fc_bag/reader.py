"""Read rosbag2 MCAP bags (a bag directory or a bare ``.mcap``). No rclpy.

A complete file (footer and summary) is read through its summary; a file
without them (a crashed recording) is scanned record by record up to the
first unreadable record, so every whole chunk before it is available.
"""

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from fc_bag import metadata as md


class BagError(Exception):
    """A path that is not a readable bag; the message is one line for the user."""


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
    message_count: int = 0


@dataclass
class BagInfo:
    """What a bag holds. ``complete`` is True when the file ends with its footer;
    ``stop_reason`` says why a scan of an incomplete file ended."""
    mcap_path: Path
    bag_dir: Path | None
    topics: dict = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    complete: bool = False
    stop_reason: str | None = None
    rosbag2_metadata: str | None = None

    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    @property
    def duration_ns(self):
        return 0 if self.start_ns is None else self.end_ns - self.start_ns


def resolve(path):
    """(bag_dir or None, mcap path) for a bag directory or an ``.mcap`` file.

    Raises BagError for anything else.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path}: not an .mcap file or bag directory")
        return None, path
    if not path.is_dir():
        raise BagError(f"{path}: no such bag")
    try:
        meta = md.read_metadata_yaml(path) or {}
    except ValueError:
        meta = {}  # a damaged metadata.yaml does not hide the .mcap
    listed = [path / p for p in meta.get("relative_file_paths") or []]
    candidates = [p for p in listed if p.is_file()] or sorted(path.glob("*.mcap"))
    if not candidates:
        raise BagError(f"{path}: no .mcap file in bag directory")
    if len(candidates) > 1:
        raise BagError(f"{path}: split bags ({len(candidates)} files) are not supported")
    return path, candidates[0]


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
        if stream.read(8) != b"\x89MCAP0\r\n":
            raise BagError(f"{mcap_path}: not an MCAP file")


class Bag:
    """An opened bag: ``info`` and ``messages()``.

    Raises BagError if the path is not a bag or the file is not MCAP.
    """

    def __init__(self, path):
        bag_dir, mcap_path = resolve(path)
        _check_magic(mcap_path)
        self.info = BagInfo(mcap_path=mcap_path, bag_dir=bag_dir)
        self._indexed = self._read_summary()
        if not self._indexed:
            self._scan()

    def _read_summary(self):
        try:
            with open(self.info.mcap_path, "rb") as stream:
                reader = make_reader(stream)
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return False
                meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        except Exception:  # noqa: BLE001 - no usable summary: scan instead
            return False
        stats = summary.statistics
        for channel_id, channel in summary.channels.items():
            topic = _topic(channel, summary.schemas.get(channel.schema_id))
            topic.message_count = stats.channel_message_counts.get(channel_id, 0)
            self.info.topics[channel.topic] = topic
        if stats.message_count:
            self.info.start_ns, self.info.end_ns = stats.message_start_time, stats.message_end_time
        self.info.complete = True
        if meta:
            self.info.rosbag2_metadata = meta[-1].metadata.get("serialized_metadata")
        return True

    def _records(self):
        """Records in file order, ending quietly at the first unreadable one."""
        with open(self.info.mcap_path, "rb") as stream:
            records = StreamReader(stream, validate_crcs=True).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except Exception as err:  # noqa: BLE001 - corrupt bytes raise anything
                    yield err
                    return
                yield record

    def _scan(self):
        schemas, channels = {}, {}
        for record in self._records():
            if isinstance(record, Exception):
                self.info.stop_reason = _reason(record)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.id not in channels:
                channels[record.id] = record
                self.info.topics[record.topic] = _topic(record, schemas.get(record.schema_id))
            elif isinstance(record, Message) and record.channel_id in channels:
                self.info.topics[channels[record.channel_id].topic].message_count += 1
                t = record.log_time
                self.info.start_ns = t if self.info.start_ns is None else min(self.info.start_ns, t)
                self.info.end_ns = t if self.info.end_ns is None else max(self.info.end_ns, t)
            elif isinstance(record, Metadata) and record.name == "rosbag2":
                self.info.rosbag2_metadata = record.metadata.get("serialized_metadata")
            elif isinstance(record, Footer):
                self.info.complete = True

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all if None): log-time order for a file with a summary,
        file order (the recording order) for a scanned one."""
        wanted = None if topics is None else set(topics)
        if wanted is not None and not wanted:
            return
        if self._indexed:
            with open(self.info.mcap_path, "rb") as stream:
                for _, channel, message in make_reader(stream).iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True):
                    yield BagMessage(channel.topic, message.data, message.log_time,
                                     message.publish_time)
            return
        channels = {}
        for record in self._records():
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channels:
                topic = channels[record.channel_id]
                if wanted is None or topic in wanted:
                    yield BagMessage(topic, record.data, record.log_time, record.publish_time)
