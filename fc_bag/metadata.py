"""rosbag2 bag metadata (version 9, as Jazzy writes it) and QoS profile YAML.

Pure: plain dicts in, YAML text out, in the block layout of yaml-cpp that
rosbag2 uses (sequences indented under their key, ``""`` for empty strings,
``~`` for no custom data). ``metadata.yaml`` wraps the metadata in
``rosbag2_bagfile_information``; the MCAP ``rosbag2`` Metadata record holds the
same mapping unwrapped under ``serialized_metadata``.
"""

import copy
import json
import re
from functools import lru_cache
from pathlib import Path

import yaml

from fc_bag import fsio

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
METADATA_FILE = "metadata.yaml"
# RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
_PLAIN_UNSAFE_START = set("-?:,[]{}#&*!|>'\"%@` ")


def qos_profile(*, history="keep_last", depth=10, reliability="reliable",
                durability="volatile", deadline=None, lifespan=None,
                liveliness="automatic", liveliness_lease_duration=None,
                avoid_ros_namespace_conventions=False):
    """One offered QoS profile as rosbag2 serialises it (policy names as rmw spells them).

    Durations are ``{"sec", "nsec"}`` dicts; None means infinite.
    """
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(deadline or INFINITE_DURATION),
        "lifespan": dict(lifespan or INFINITE_DURATION),
        "liveliness": liveliness,
        "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE_DURATION),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def dump_qos_profiles(profiles):
    """The ``offered_qos_profiles`` channel metadata string for a list of profiles."""
    return to_yaml(list(profiles))


def load_qos_profiles(text):
    """Profiles back from ``offered_qos_profiles`` text; ``[]`` for an empty string.

    Raises ValueError when the text is not a YAML sequence of mappings. The
    parse is cached (a recorder rebuilds its metadata at every flush), and
    each call gets its own copy.
    """
    return copy.deepcopy(_parsed_qos_profiles(text))


@lru_cache(maxsize=256)
def _parsed_qos_profiles(text):
    if not text:
        return []
    loaded = yaml.safe_load(text)
    if not isinstance(loaded, list) or not all(isinstance(p, dict) for p in loaded):
        raise ValueError(f"offered_qos_profiles is not a sequence of profiles: {text[:60]!r}")
    return loaded


def _scalar(value):
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    text = str(value)
    return text if _plain(text) else json.dumps(text)


@lru_cache(maxsize=4096)
def _plain(text):
    """Whether ``text`` reads back as itself written as a plain YAML scalar
    (cached: the same names, types and hashes recur at every flush)."""
    plain = (text and text[0] not in _PLAIN_UNSAFE_START and text == text.strip()
             and ": " not in text and " #" not in text and "\n" not in text)
    if plain:
        try:
            plain = yaml.safe_load(text) == text
        except yaml.YAMLError:
            plain = False
    return bool(plain)


def _lines(value, indent):
    pad = " " * indent
    if isinstance(value, dict):
        out = []
        for key, item in value.items():
            if isinstance(item, (dict, list)) and item:
                out.append(f"{pad}{key}:")
                out.extend(_lines(item, indent + 2))
            else:
                out.append(f"{pad}{key}: {_empty_or_scalar(item)}")
        return out
    if isinstance(value, list):
        out = []
        for item in value:
            if isinstance(item, (dict, list)) and item:
                body = _lines(item, indent + 2)
                body[0] = f"{pad}- {body[0][indent + 2:]}"
                out.extend(body)
            else:
                out.append(f"{pad}- {_empty_or_scalar(item)}")
        return out
    return [pad + _scalar(value)]


def _empty_or_scalar(item):
    if isinstance(item, dict):
        return "{}"
    if isinstance(item, list):
        return "[]"
    return _scalar(item)


def to_yaml(value):
    """Block YAML of dicts/lists/scalars in yaml-cpp's layout, without a final newline."""
    if isinstance(value, (dict, list)) and not value:
        return _empty_or_scalar(value)
    return "\n".join(_lines(value, 0))


def file_name(bag_dir, index):
    """rosbag2's name of file ``index`` (0, 1, ...) of the bag in ``bag_dir``:
    ``<bag_dir name>_<index>.mcap``, as ``format_storage_uri`` of rosbag2 names them."""
    return f"{Path(bag_dir).resolve().name}_{int(index)}.mcap"


_INDEXED_NAME = re.compile(r"_(\d+)\.mcap$")


def file_index(name):
    """The index of a ``<bag>_<index>.mcap`` file name, or None for another name."""
    match = _INDEXED_NAME.search(str(name))
    return int(match.group(1)) if match else None


def file_order(name):
    """Sort key of bag file names: by index (``bag_2`` before ``bag_10``), then
    names without an index, by name."""
    index = file_index(name)
    return (index is None, index or 0, str(name))


def bag_metadata(*, files, compression_format="", compression_mode="", custom_data=None):
    """The BagMetadata mapping of an mcap bag made of ``files``, as rosbag2 writes it
    for a split bag.

    ``files`` lists each file, in order, as a dict with ``path`` (the name in
    the bag directory), ``starting_time_ns``, ``duration_ns`` and ``topics``: a
    list of dicts with name, type, offered_qos_profiles (the YAML string),
    type_description_hash and message_count. The bag's topics are those of all
    files, in order of first appearance, with the metadata of the first file
    that has them and the counts summed; ``message_count`` is the total;
    ``starting_time`` and ``duration`` span the files that hold messages (0
    when none does). ``relative_file_paths`` and ``files`` list every file.
    """
    topics = {}
    spans = []
    entries = []
    for f in files:
        count = 0
        for t in f["topics"]:
            merged = topics.setdefault(t["name"], dict(t, message_count=0))
            merged["message_count"] += t["message_count"]
            count += t["message_count"]
        start, duration = int(f["starting_time_ns"]), int(f["duration_ns"])
        if count:
            spans.append((start, start + duration))
        entries.append({
            "path": f["path"],
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": duration},
            "message_count": count,
        })
    start = min((s for s, _ in spans), default=0)
    end = max((e for _, e in spans), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(e["message_count"] for e in entries),
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t["name"],
                "type": t["type"],
                "serialization_format": "cdr",
                "offered_qos_profiles": load_qos_profiles(t["offered_qos_profiles"]),
                "type_description_hash": t["type_description_hash"],
            }, "message_count": t["message_count"]}
            for t in topics.values()],
        "compression_format": compression_format,
        "compression_mode": compression_mode,
        "relative_file_paths": [e["path"] for e in entries],
        "files": entries,
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }


def write_metadata_yaml(bag_dir, metadata, *, fsync=True):
    """Atomically write ``<bag_dir>/metadata.yaml`` (``fsio.write_atomic``).

    Raises ``fsio.WriteError`` (an OSError naming a full disk) and leaves the
    previous file in place when it cannot be written.
    """
    fsio.write_atomic(Path(bag_dir) / METADATA_FILE,
                      to_yaml({"rosbag2_bagfile_information": metadata}) + "\n", fsync=fsync)


def read_metadata_yaml(bag_dir):
    """The BagMetadata mapping of ``<bag_dir>/metadata.yaml``, or None if absent.

    Raises ValueError, naming the file, when it exists but is not UTF-8 YAML
    holding a ``rosbag2_bagfile_information`` mapping.
    """
    path = Path(bag_dir) / METADATA_FILE
    if not path.is_file():
        return None
    try:
        loaded = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not YAML ({err.__class__.__name__})") from None
    if not isinstance(loaded, dict) or not isinstance(loaded.get("rosbag2_bagfile_information"), dict):
        raise ValueError(f"{path}: no rosbag2_bagfile_information mapping")
    return loaded["rosbag2_bagfile_information"]


def mismatch(metadata, files):
    """Why the BagMetadata mapping ``metadata`` does not describe the bag's files, or None.

    ``files`` lists ``(name, message_count)`` for each ``.mcap`` file in the bag
    directory, the count None when it is not final (an incomplete or corrupt
    file). Checked in this order: every file is in ``relative_file_paths`` and
    every listed file exists; when all counts are final, the total
    ``message_count`` is their sum; each final count equals that file's
    ``files`` entry.
    """
    listed = metadata.get("relative_file_paths")
    if not isinstance(listed, list):
        return "has no relative_file_paths list"
    names = [name for name, _ in files]
    for name in names:
        if name not in listed:
            return f"does not list {name} in relative_file_paths"
    for name in listed:
        if name not in names:
            return f"lists {name} in relative_file_paths, which is missing"
    counts = [count for _, count in files]
    if None not in counts and metadata.get("message_count") != sum(counts):
        holder = f"{names[0]} holds" if len(names) == 1 else f"its {len(names)} files hold"
        return f"says {metadata.get('message_count')} messages, {holder} {sum(counts)}"
    entries = metadata.get("files")
    entries = {e.get("path"): e for e in entries if isinstance(e, dict)} if isinstance(entries, list) else {}
    for name, count in files:
        if count is None:
            continue
        if name not in entries:
            return f"has no files entry for {name}"
        if entries[name].get("message_count") != count:
            return (f"says {entries[name].get('message_count')} messages for {name}, "
                    f"which holds {count}")
    return None
