"""Repair a bag: rebuild crashed or corrupt files, or a bad ``metadata.yaml``;
continue a bag with a new file. No rclpy.

``recover`` decides from what ``Bag`` found (every CRC checked), file by file:

- a complete and intact file is left alone;
- an incomplete (a crash, a full disk) or corrupt file is rebuilt: every
  readable message (those in whole chunks that pass their CRC check, in file
  order, with their channels' QoS, type hashes and original schema text) is
  copied into a new file, which must read back complete with the same counts;
  only then is the original replaced atomically (``os.replace``);
- an incomplete or corrupt file without a readable message, in a bag whose
  other files hold some, is set aside: removed from the bag (kept as
  ``<file>.bak``) and from ``metadata.yaml``. A bag with no readable message
  at all is an error;
- ``metadata.yaml`` is written anew, from the files (topics, QoS, type hashes,
  counts, times, ``custom_data`` from their rosbag2 records or the old
  ``metadata.yaml``), once any file changed, or when it is missing, unreadable
  or does not match them: then it alone is rebuilt.

Originals are kept as ``<file>.bak`` and ``metadata.yaml.bak`` unless
``backup=False``. An existing ``.bak`` is never written over (one that is
already a hard link of the file, left by an interrupted run, counts as the
backup). Each file is replaced only after its copy checked out, and
``metadata.yaml`` last; a check or write that fails leaves that file, and
``metadata.yaml``, as they were.

``open_append`` continues a bag (the recorder's ``--append``): it leaves the
existing files as they are except for a last file cut by a kill, which it
repairs as ``recover`` does, then opens a ``BagWriter`` for the bag's next
file.
"""

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from fc_bag import fsio
from fc_bag import metadata as md
from fc_bag.reader import Bag, BagError
from fc_bag.writer import BagWriter


def _per_topic(kept):
    return ", ".join(f"{t}: {n}" for t, n in sorted(kept.items()))


@dataclass
class FileReport:
    """What recovery did to one file. ``was_complete``: it had its footer;
    ``damage``: the corrupt parts dropped; ``kept``: its messages per topic
    (after); ``rebuilt``: it was rewritten; ``set_aside``: it had no readable
    message and was taken out of the bag."""
    mcap_path: Path
    was_complete: bool
    kept: dict = field(default_factory=dict)
    stop: str = "end of file"
    damage: list = field(default_factory=list)
    duration_ns: int = 0
    rebuilt: bool = False
    set_aside: bool = False

    @property
    def changed(self):
        return self.rebuilt or self.set_aside

    def line(self):
        """What was done to the file, in one phrase naming it."""
        if self.set_aside:
            return f"{self.mcap_path}: no readable message before {self.stop}; set aside"
        state = ("was complete" if self.was_complete else
                 f"was incomplete (no footer; scan stopped at {self.stop})")
        dropped = "".join(f"; dropped {d.line()}" for d in self.damage)
        return (f"{self.mcap_path}: {state}{dropped}; kept {sum(self.kept.values())} messages "
                f"({_per_topic(self.kept)}) over {self.duration_ns / 1e9:.3f} s")


@dataclass
class RecoverReport:
    """What ``recover`` did to the bag at ``path``: a FileReport per file in ``files``;
    ``metadata_problem``: why ``metadata.yaml`` was rewritten while every file was
    intact; ``backup_paths``: the backups made; ``duration_ns``: the bag's time span
    after recovery. ``kept`` and the flags are over all files."""
    path: Path
    files: list = field(default_factory=list)
    metadata_problem: str | None = None
    backup_paths: list = field(default_factory=list)
    duration_ns: int = 0

    @property
    def was_complete(self):
        return all(f.was_complete for f in self.files)

    @property
    def rebuilt(self):
        return any(f.rebuilt for f in self.files)

    @property
    def kept(self):
        """Messages per topic over the files kept in the bag."""
        kept = {}
        for f in self.files:
            if not f.set_aside:
                for topic, n in f.kept.items():
                    kept[topic] = kept.get(topic, 0) + n
        return kept

    @property
    def kept_total(self):
        return sum(self.kept.values())

    @property
    def backup_path(self):
        """The first backup made, or None."""
        return self.backup_paths[0] if self.backup_paths else None

    def line(self):
        """One line for the user."""
        per_topic = _per_topic(self.kept)
        backup = (f"; backup {', '.join(map(str, self.backup_paths))}" if self.backup_paths
                  else "; no backup kept")
        kept_files = [f for f in self.files if not f.set_aside]
        in_files = f" in {len(kept_files)} files" if len(kept_files) > 1 else ""
        changed = [f for f in self.files if f.changed]
        if not changed and self.metadata_problem:
            source = "the file" if len(kept_files) == 1 else f"the {len(kept_files)} files"
            return (f"{self.path}: complete and intact; {self.metadata_problem}: rebuilt from "
                    f"{source} ({self.kept_total} messages: {per_topic}){backup}")
        if not changed:
            return (f"{self.path}: complete and intact (has footer, every CRC checked), "
                    f"nothing to recover; {self.kept_total} messages{in_files} ({per_topic})")
        total = (f"; {self.path}: {self.kept_total} messages{in_files} ({per_topic}) over "
                 f"{self.duration_ns / 1e9:.3f} s" if len(self.files) > 1 else "")
        return "; ".join(f.line() for f in changed) + total + backup


def _backup_targets(paths, backup):
    """{path: its .bak} for the existing ``paths`` when ``backup``, else {}. Raises
    BagError for a .bak already there that is not a hard link of the file itself
    (checked before anything is written)."""
    targets = {}
    for path in paths if backup else ():
        if path is None or not path.exists():
            continue
        target = path.with_name(path.name + ".bak")
        if target.exists() and not os.path.samefile(path, target):
            raise BagError(f"{target} already exists: remove it or recover without a backup")
        targets[path] = target
    return targets


def _back_up(path, targets, made):
    """Keep ``path`` as its target in ``targets`` (a hard link, else a copy), if it has
    one, and note the backup in ``made``."""
    target = targets.get(path)
    if target is None:
        return
    if not target.exists():
        try:
            os.link(path, target)
        except OSError:
            shutil.copy2(path, target)
    made.append(target)


def _not_recovered(err, what, kept):
    """The BagError for an OSError ``err`` while recovering ``what``; ``kept`` says
    what is left as it was."""
    where = getattr(err, "path", None) or err.filename
    return BagError(f"{what}: not recovered: {fsio.cause(err)}"
                    f"{f' writing {where}' if where else ''}; {kept}")


def _file_report(info):
    return FileReport(mcap_path=info.mcap_path, was_complete=info.complete,
                      kept={name: t.message_count for name, t in info.topics.items()},
                      stop=info.stop, damage=list(info.damage), duration_ns=info.duration_ns)


def recover(bag_path, *, backup=True):
    """Recover the bag at ``bag_path`` (directory or ``.mcap``); returns a RecoverReport.

    Every incomplete or corrupt file is rebuilt (or set aside when it has no
    readable message), then ``metadata.yaml`` is rewritten if a file changed
    or it does not describe the files (see the module docstring). A bag whose
    files are all complete and intact, with a good ``metadata.yaml``, is left
    alone. Raises BagError (one-line message) for a non-bag or non-MCAP path, a
    bag with no readable message (every file truncated beyond repair or
    corrupt), an existing ``.bak`` when ``backup`` is set, a rebuilt file that
    does not read back consistently, or a write that fails (a full disk is
    named); the file being recovered is then left as it was.
    """
    bag = Bag(bag_path)
    damaged = [f for f in bag.files if not f.info.intact]
    if damaged and bag.info.message_count == 0:
        raise BagError(f"{bag.info.nothing_readable()}; nothing to recover")
    report, _ = _repair(bag, damaged, backup=backup, backup_metadata=backup)
    return report


def _repair(bag, damaged, *, backup, backup_metadata):
    """Rebuild, or set aside, the BagFiles ``damaged`` of ``bag``; then rewrite
    ``metadata.yaml`` if one of them changed or the bag has a metadata problem.

    Returns (RecoverReport, the FileInfo of each file left in the bag, in
    order). ``backup`` keeps each changed file as ``<file>.bak``,
    ``backup_metadata`` the old ``metadata.yaml``. Raises BagError for a
    ``.bak`` already there (before anything is written), a rebuilt file that
    does not read back consistently, or a failed write (naming the cause).
    """
    info = bag.info
    meta_path = None if info.bag_dir is None else info.bag_dir / md.METADATA_FILE
    rewrite = meta_path is not None and bool(damaged or info.metadata_problem)
    targets = {**_backup_targets([f.info.mcap_path for f in damaged], backup),
               **_backup_targets([meta_path] if rewrite else [], backup_metadata)}
    report = RecoverReport(path=info.path, files=[_file_report(f.info) for f in bag.files])
    custom_data = _custom_data(info)
    after = []  # FileInfo of each file left in the bag
    for bag_file, file_report in zip(bag.files, report.files):
        if bag_file not in damaged:
            after.append(bag_file.info)
            continue
        path = bag_file.info.mcap_path
        try:
            if bag_file.info.message_count == 0:
                _back_up(path, targets, report.backup_paths)
                path.unlink()
                file_report.set_aside = True
                continue
            rebuilt = _rebuild(bag_file, after, custom_data, targets, report.backup_paths)
        except OSError as err:
            raise _not_recovered(err, path, "the original is left as it was") from err
        file_report.rebuilt = True
        after.append(rebuilt)
    if not damaged and info.metadata_problem:
        report.metadata_problem = info.metadata_problem
    start = min((f.start_ns for f in after if f.start_ns is not None), default=0)
    report.duration_ns = max((f.end_ns for f in after if f.end_ns is not None), default=start) - start
    if rewrite:
        try:
            _back_up(meta_path, targets, report.backup_paths)
            md.write_metadata_yaml(info.bag_dir, _metadata(after, custom_data))
        except OSError as err:
            raise _not_recovered(err, meta_path, "metadata.yaml is left as it was; the files "
                                 "recovered before are in place") from err
    return report, after


def _rebuild(bag_file, before, custom_data, targets, made):
    """Copy the readable messages of ``bag_file`` into a new file, check it, back the
    original up (``targets``) and replace it; returns the new file's FileInfo. The
    new file's rosbag2 record describes the bag's files ``before`` it (FileInfo)
    and itself.

    Raises BagError when the copy does not read back complete with the same
    counts, OSError when a write fails; the original is then as it was."""
    info = bag_file.info
    work_dir = info.mcap_path.parent / f".{info.mcap_path.name}.recovering"
    shutil.rmtree(work_dir, ignore_errors=True)
    try:
        with BagWriter(work_dir, file_name=info.mcap_path.name, custom_data=custom_data,
                       previous_files=[f.metadata_entry() for f in before],
                       flush_period_s=3600.0, fsync=False) as out:
            for t in info.topics.values():
                out.add_topic(t.name, t.type, t.offered_qos_profiles,
                              type_hash=t.type_description_hash,
                              schema_def=(t.schema_encoding, t.schema_text))
            for msg in bag_file.messages(None, allow_partial=True):
                out.write(msg.topic, msg.data, msg.log_time_ns, msg.publish_time_ns)
        rebuilt = Bag(out.path).info.files[0]
        counts = {name: t.message_count for name, t in rebuilt.topics.items()}
        if not rebuilt.intact or counts != {n: t.message_count for n, t in info.topics.items()}:
            raise BagError(f"{info.mcap_path}: rebuilt file did not read back consistently; "
                           "original left untouched")
        with open(out.path, "rb") as stream:
            os.fsync(stream.fileno())
        _back_up(info.mcap_path, targets, made)
        os.replace(out.path, info.mcap_path)
        rebuilt.mcap_path = info.mcap_path
        return rebuilt
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)


def _metadata(files, custom_data):
    """The BagMetadata mapping of a bag of the complete, intact ``files`` (FileInfo),
    from what they hold."""
    return md.bag_metadata(files=[f.metadata_entry() for f in files], custom_data=custom_data)


def _custom_data(info):
    """custom_data of the bag (BagInfo): from its files' rosbag2 records, else its
    metadata.yaml; None when none has any."""
    sources = [lambda text=f.rosbag2_metadata: yaml.safe_load(text)
               for f in info.files if f.rosbag2_metadata]
    if info.bag_dir is not None:
        sources.append(lambda: md.read_metadata_yaml(info.bag_dir))
    for source in sources:
        try:
            meta = source() or {}
        except (ValueError, yaml.YAMLError):
            continue
        if isinstance(meta, dict) and meta.get("custom_data"):
            return meta["custom_data"]
    return None


def open_append(bag_dir, **options):
    """A BagWriter that continues the bag in ``bag_dir`` with its next file
    (``<bag_dir name>_<n>.mcap``, see ``writer.next_file_name``): the recorder's
    ``--append``. ``options`` are BagWriter's (not ``overwrite``).

    Without a bag there (no directory, or an empty one) this is a new bag,
    ``BagWriter(bag_dir, **options)``. Otherwise the existing files are not
    rewritten, except a last file without its footer (left by a killed
    recorder, or cut by a full disk): it is first made readable as ``recover``
    does it (rebuilt, the original kept as ``<file>.bak``; set aside when it
    has no readable message). Corrupt chunks in complete files are left to
    ``fc-bag recover``. The writer's ``metadata.yaml`` lists every file, with
    the readable counts of the existing ones and totals over all; its
    ``custom_data`` is the bag's unless ``options`` give one. Never call it on
    a bag that a live recorder is writing.

    Raises BagError when ``bag_dir`` holds no bag (no ``.mcap`` file) or a file
    that is not MCAP, or when the last file cannot be recovered (a ``.bak`` in
    the way, a failed write: see ``recover``); FileExistsError when
    ``bag_dir`` is a file; ``fsio.WriteError`` when the new file cannot be
    written.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir() or not any(bag_dir.iterdir()):
        return BagWriter(bag_dir, **options)
    bag = Bag(bag_dir)
    files = bag.info.files
    last = bag.files[-1]
    if not last.info.complete:
        _, files = _repair(bag, [last], backup=True, backup_metadata=False)
    if options.get("custom_data") is None:
        options["custom_data"] = _custom_data(bag.info)
    return BagWriter(bag_dir, previous_files=[f.metadata_entry() for f in files], **options)
