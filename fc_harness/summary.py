"""A run's ``summary.json``, built from its bag (not from the live graph).

Shape (the analysis commands read exactly this)::

    {"config": {...},
     "windows": [{"t_start", "t_end", "completed", "rate_per_hour", "rho", "queue_limit", ...}],
     "esc_updates": [{"t", "update_index", "active", "throughput", "throughput_normalised",
                      "parameters": {name: {"theta_hat", "dither", "applied", "applied_raw",
                                            "high_passed", "demodulated", "gradient", "set_ok"}}}],
     "sim": {...the simulator's own end-of-run totals...},
     "totals": {...},
     "bag": {"path", "topics": {topic: count}, "complete", "problems": [line, ...],
             "other_runs_ignored": {run id: messages}}}

Windows and updates stamped with another run id than the config's
``run_id`` (another run on the domain) are left out and counted in
``other_runs_ignored``. A window or an update recorded twice (a respawned node sends again what it
sent before it died) is kept once, its first copy. Floats that are NaN become null, so the file is standard JSON. Only
:func:`build_summary` needs ROS (rclpy's deserialization, imported when
called); the in-process mode uses the rest without it.

A summary is never built from damaged data: the bag's CRCs are all checked
and a corrupt bag is refused. An incomplete bag (a crash, a full disk) gives
the summary of its readable part, ``complete`` false and the reason in
``problems``. :func:`write_summary` writes atomically, so ``summary.json`` is
the old file or the new one, never a part.
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

from esc_tuner_node.throughput import interval_throughput
from fc_bag.fsio import write_atomic
from fc_bag.reader import Bag, BagError
from fc_bag.schema import type_hash
from fc_ros.run_id import RunFilter
from fc_ros.time import to_s

WINDOW_FIELDS = ("completed", "rate_per_hour", "rho", "queue_limit", "mean_retrieval_time_s",
                 "digs_per_retrieval", "slides_per_retrieval", "station_utilisation", "lane_occupancy")
PARAM_FIELDS = ("theta_hat", "dither", "amplitude", "applied", "applied_raw", "high_passed", "demodulated", "gradient",
                "set_ok")


def message_type(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def clean(value):
    """``value`` with NaN and infinities replaced by None, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    return value


def _window(msg: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"t_start": to_s(msg.window_start), "t_end": to_s(msg.window_end)}
    row.update({f: getattr(msg, f) for f in WINDOW_FIELDS})
    row["station_completed"] = dict(zip(msg.station_ids, (int(c) for c in msg.station_completed)))
    row["robot_states"] = dict(zip(msg.robot_state_names, (int(c) for c in msg.robot_state_counts)))
    return row


def _esc_update(msg) -> dict:
    return {
        "t": to_s(msg.header.stamp), "update_index": msg.update_index, "active": msg.active,
        "throughput": msg.throughput, "throughput_normalised": msg.throughput_normalised,
        "parameters": {p.name: {f: getattr(p, f) for f in PARAM_FIELDS} for p in msg.parameters},
    }


def totals(windows: list[dict], warmup_s: float) -> dict:
    """Throughput over the run, after warm-up, and over its last two hours."""
    end = windows[-1]["t_end"] if windows else 0.0
    return {
        "sim_hours": end / 3600.0,
        "completed": sum(r["completed"] for r in windows),
        "rate_per_hour": interval_throughput(windows).rate_per_hour,
        "rate_per_hour_after_warmup": interval_throughput(windows, warmup_s).rate_per_hour,
        "rate_per_hour_last_2h": interval_throughput(windows, end - 7200.0).rate_per_hour,
    }


def build_summary(bag_dir: Path, config: dict) -> dict:
    """Read the bag of a run and return its summary (see the module docstring).

    Raises ``fc_bag.reader.CorruptBagError`` (a BagError: one line naming the
    file, the offset of each corrupt part and what is readable) for a corrupt
    bag, BagError for a path that is not a bag or a message that does not
    decode with the installed type (a bag of an older msgs_schema).
    """
    from rclpy.serialization import deserialize_message

    bag = Bag(bag_dir)
    problems = bag.check()
    types = {name: message_type(t.type) for name, t in bag.info.topics.items()
             if name in ("/throughput", "/esc/state", "/sim_summary")}
    windows, updates, sim = [], [], {}
    run = RunFilter(config.get("run_id", ""))
    for m in bag.messages(topics=list(types)):
        try:
            msg = deserialize_message(m.data, types[m.topic])
        except Exception as err:  # noqa: BLE001 - rclpy raises RMWError on a layout mismatch
            t = bag.info.topics[m.topic]
            raise BagError(f"{bag_dir}: {m.topic} cannot be read as the installed {t.type} (recorded with type hash "
                           f"{t.type_description_hash or 'unknown'}, installed {type_hash(t.type) or 'unknown'}): "
                           "a bag of an older msgs_schema? (docs/bags.md)") from err
        if m.topic == "/sim_summary":
            msg = json.loads(msg.data)
        if not run.admits(msg.get("run_id", "") if m.topic == "/sim_summary" else msg.run_id):
            continue
        if m.topic == "/throughput":
            windows.append(_window(msg))
        elif m.topic == "/esc/state":
            updates.append(_esc_update(msg))
        else:
            sim = {k: v for k, v in msg.items() if k != "run_id"}  # the config holds it
    # A respawned node sends again what it sent before it died (the simulator from its
    # checkpoint, a transient-local history to a respawned recorder): keep each once.
    windows = sorted({(r["t_start"], r["t_end"]): r for r in reversed(windows)}.values(), key=lambda r: r["t_end"])
    updates = sorted({(u["t"], u["update_index"]): u for u in reversed(updates)}.values(), key=lambda u: u["t"])
    return clean({
        "config": config,
        "windows": windows,
        "esc_updates": updates,
        "sim": sim,
        "totals": totals(windows, config.get("warmup_s", 600.0)),
        "bag": {"path": str(bag_dir), "complete": bag.info.complete,
                "topics": {name: t.message_count for name, t in bag.info.topics.items()},
                "problems": problems, "other_runs_ignored": run.refused},
    })


def write_summary(summary: dict, path: Path) -> None:
    """Write ``summary`` as JSON to ``path``: a temporary file in the same directory,
    fsync'ed, then ``os.replace``. Raises ``fc_bag.fsio.WriteError`` (an OSError whose
    errno is ENOSPC for a full disk and whose message says ``disk full (ENOSPC)`` and
    names the file) when it cannot be written; ``path`` is then as it was."""
    write_atomic(path, json.dumps(summary, indent=1, allow_nan=False) + "\n")
