"""Rebuild a crashed bag: summary, index, footer, rosbag2 metadata. No rclpy.

``recover`` copies every readable message (those in whole chunks, in file
order, with their channels' QoS, type hashes and original schema text) into a
new file, checks that the new file reads back complete with the same count,
and only then replaces the original atomically (``os.replace``), keeping the
original as ``<file>.bak`` (and ``metadata.yaml.bak``) unless
``backup=False``. Nothing is replaced when the check fails.
"""

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from fc_bag import metadata as md
from fc_bag.reader import Bag, BagError
from fc_bag.writer import BagWriter


@dataclass
class RecoverReport:
    """What ``recover`` did. ``was_complete`` means the input already had its footer
    (then nothing was rewritten); ``kept`` counts messages per topic."""
    mcap_path: Path
    was_complete: bool
    kept: dict = field(default_factory=dict)
    stop_reason: str | None = None
    backup_path: Path | None = None
    duration_ns: int = 0

    @property
    def kept_total(self):
        return sum(self.kept.values())

    def line(self):
        """One line for the user."""
        per_topic = ", ".join(f"{t}: {n}" for t, n in sorted(self.kept.items()))
        if self.was_complete:
            return (f"{self.mcap_path}: complete (has footer), nothing to recover; "
                    f"{self.kept_total} messages ({per_topic})")
        backup = f"; backup {self.backup_path}" if self.backup_path else "; no backup kept"
        return (f"{self.mcap_path}: was incomplete (no footer; scan stopped at "
                f"{self.stop_reason or 'end of file'}); kept {self.kept_total} messages "
                f"({per_topic}) over {self.duration_ns / 1e9:.3f} s{backup}")


def _backup_target(path):
    target = path.with_name(path.name + ".bak")
    if target.exists():
        raise BagError(f"{target} already exists: remove it or recover without a backup")
    return target


def _copy(path, target):
    try:
        os.link(path, target)
    except OSError:
        shutil.copy2(path, target)


def recover(bag_path, *, backup=True):
    """Recover the bag at ``bag_path`` (directory or ``.mcap``); returns a RecoverReport.

    Raises BagError (one-line message) for a non-bag or non-MCAP path, a file
    with no readable message (truncated beyond repair or corrupt), an
    existing ``.bak`` when ``backup`` is set, or a rebuilt file that does not
    read back consistently.
    """
    bag = Bag(bag_path)
    info = bag.info
    kept = {name: t.message_count for name, t in info.topics.items()}
    report = RecoverReport(mcap_path=info.mcap_path, was_complete=info.complete, kept=kept,
                           stop_reason=info.stop_reason, duration_ns=info.duration_ns)
    if info.complete:
        return report
    if info.message_count == 0:
        raise BagError(f"{info.mcap_path}: no readable message before "
                       f"{info.stop_reason or 'end of file'}; nothing to recover")
    meta_path = None if info.bag_dir is None else info.bag_dir / md.METADATA_FILE
    originals = [info.mcap_path] + ([meta_path] if meta_path and meta_path.exists() else [])
    backups = [_backup_target(p) for p in originals] if backup else []
    work_dir = info.mcap_path.parent / f".{info.mcap_path.name}.recovering"
    shutil.rmtree(work_dir, ignore_errors=True)
    try:
        custom_data = _custom_data(info.rosbag2_metadata, info.bag_dir)
        with BagWriter(work_dir, file_name=info.mcap_path.name, custom_data=custom_data,
                       flush_period_s=3600.0, fsync=False) as out:
            for t in info.topics.values():
                out.add_topic(t.name, t.type, t.offered_qos_profiles,
                              type_hash=t.type_description_hash,
                              schema_def=(t.schema_encoding, t.schema_text))
            for msg in bag.messages():
                out.write(msg.topic, msg.data, msg.log_time_ns, msg.publish_time_ns)
        rebuilt = Bag(out.path).info
        counts = {name: t.message_count for name, t in rebuilt.topics.items()}
        if not rebuilt.complete or counts != kept:
            raise BagError(f"{info.mcap_path}: rebuilt file did not read back consistently; "
                           "original left untouched")
        with open(out.path, "rb") as stream:
            os.fsync(stream.fileno())
        for original, target in zip(originals, backups):
            _copy(original, target)
        report.backup_path = backups[0] if backups else None
        os.replace(out.path, info.mcap_path)
        if meta_path is not None:
            os.replace(work_dir / md.METADATA_FILE, meta_path)
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)
    return report


def _custom_data(serialized, bag_dir):
    """custom_data from the file's rosbag2 record, else the bag's metadata.yaml."""
    sources = []
    if serialized:
        sources.append(lambda: yaml.safe_load(serialized))
    if bag_dir is not None:
        sources.append(lambda: md.read_metadata_yaml(bag_dir))
    for source in sources:
        try:
            meta = source() or {}
        except (ValueError, yaml.YAMLError):
            continue
        if isinstance(meta, dict) and meta.get("custom_data"):
            return meta["custom_data"]
    return None
