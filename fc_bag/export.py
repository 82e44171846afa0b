"""Export a bag to one CSV per topic and the project's standard plots (PNG).

CSV: one row per message, ``log_time_ns`` first, then every field flattened
with dotted names (``header.stamp.sec``); arrays of messages are indexed
(``parameters[0].theta_hat``), arrays of primitives are joined with ``;`` in
one cell, byte arrays are hex. Columns are the union over all rows in order of
first appearance, empty where a row lacks one. File name: the topic with ``/``
replaced by ``_`` (``/esc/state`` -> ``esc_state.csv``).

Plots (each only when its topic has messages), x axis sim time in hours:
``throughput.png`` (``/throughput`` rate_per_hour at window_end),
``esc_parameters.png`` (``/esc/state`` applied_raw and theta_hat per parameter),
``station_status.png`` (``/station_status`` requests_queued and robots_waiting
per station).

Messages are deserialized with the installed generated types (rclpy's
serialization, no node, imported by :func:`export` only: :func:`flatten` and
:func:`csv_name` need no ROS); topics whose type is not installed, or whose
messages the installed type cannot deserialize (the definition changed since
recording), are skipped and reported, with no CSV written for them.

Damaged bags: a corrupt file is refused (CorruptBagError) unless
``allow_partial``, which exports the chunks that pass their CRC check; an
incomplete file exports its readable part. Either way the problems, each with
the file and offset, are in ``ExportReport.warnings``.
"""

import array
import csv
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from fc_bag import schema
from fc_bag.reader import Bag, BagError
from fc_bag.ros_glue import import_type


@dataclass
class ExportReport:
    files: list = field(default_factory=list)
    skipped: dict = field(default_factory=dict)  # topic -> reason
    warnings: list = field(default_factory=list)  # one line per problem of the bag


def _is_message(value):
    return hasattr(value, "get_fields_and_field_types")


def _cell(value):
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    if isinstance(value, (list, tuple, array.array)) or hasattr(value, "tolist"):
        items = value.tolist() if hasattr(value, "tolist") else list(value)
        if items and isinstance(items[0], bytes):
            return b"".join(items).hex()
        return ";".join(str(v) for v in items)
    return value


def flatten(msg, prefix=""):
    """{dotted field name: cell value} of a ROS message (see module docstring)."""
    row = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        key = prefix + name
        if _is_message(value):
            row.update(flatten(value, key + "."))
        elif isinstance(value, (list, tuple)) and value and _is_message(value[0]):
            for i, item in enumerate(value):
                row.update(flatten(item, f"{key}[{i}]."))
        else:
            row[key] = _cell(value)
    return row


def csv_name(topic):
    return topic.strip("/").replace("/", "_") + ".csv"


def _stamp_h(stamp):
    return (stamp.sec + stamp.nanosec * 1e-9) / 3600.0


def _plot_throughput(msgs, path, plt):
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot([_stamp_h(m.window_end) for m in msgs], [m.rate_per_hour for m in msgs], lw=1)
    ax.set_xlabel("sim time [h]")
    ax.set_ylabel("throughput [retrievals/h]")
    ax.set_title("/throughput")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_series(msgs, path, plt, *, items, label, fields, title):
    """Per-item step series (items(msg) -> [(key, element)]) of each field, one axis each:
    the values hold until the next message."""
    series = {f: defaultdict(lambda: ([], [])) for f in fields}
    for m in msgs:
        t = _stamp_h(m.header.stamp)
        for key, element in items(m):
            for f in fields:
                xs, ys = series[f][key]
                xs.append(t)
                ys.append(getattr(element, f))
    fig, axes = plt.subplots(len(fields), 1, figsize=(8, 2.6 * len(fields)), sharex=True,
                             squeeze=False)
    for ax, f in zip(axes[:, 0], fields):
        for key in sorted(series[f]):
            xs, ys = series[f][key]
            ax.plot(xs, ys, lw=1, drawstyle="steps-post", label=f"{label} {key}".strip())
        ax.set_ylabel(f)
        ax.grid(alpha=0.3)
        if series[f]:
            ax.legend(fontsize=7, loc="best")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("sim time [h]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plots(decoded, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    if decoded.get("/throughput"):
        path = out_dir / "throughput.png"
        _plot_throughput(decoded["/throughput"], path, plt)
        written.append(path)
    if decoded.get("/esc/state"):
        path = out_dir / "esc_parameters.png"
        _plot_series(decoded["/esc/state"], path, plt,
                     items=lambda m: [(p.name, p) for p in m.parameters], label="",
                     fields=("applied_raw", "theta_hat"), title="/esc/state")
        written.append(path)
    if decoded.get("/station_status"):
        path = out_dir / "station_status.png"
        _plot_series(decoded["/station_status"], path, plt,
                     items=lambda m: [(s.id, s) for s in m.stations], label="station",
                     fields=("requests_queued", "robots_waiting"), title="/station_status")
        written.append(path)
    return written


PLOTTED_TOPICS = ("/throughput", "/esc/state", "/station_status")


def _undecodable(topic):
    try:
        changed = schema.message_definition(topic.type) != topic.schema_text
    except schema.SchemaNotFoundError:
        changed = True
    why = ("the recorded definition differs from the installed one" if changed
           else "corrupt message data")
    return f"cannot deserialize {topic.type} with the installed type ({why})"


def export(bag_path, out_dir, *, force=False, allow_partial=False):
    """Write CSVs and plots of the bag at ``bag_path`` into ``out_dir``; returns ExportReport.

    Raises BagError for a non-bag path, an incomplete file with no readable
    message, or an existing non-empty ``out_dir`` without ``force`` (which
    overwrites files of the same names only); CorruptBagError for a corrupt
    file without ``allow_partial``. Nothing is written when it raises.
    """
    from rclpy.serialization import deserialize_message

    bag = Bag(bag_path)
    if not bag.info.complete and bag.info.message_count == 0:
        raise BagError(bag.info.nothing_readable())
    report = ExportReport(warnings=bag.check(allow_partial=allow_partial))
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not force)):
        raise BagError(f"{out_dir} exists and is not an empty directory (use --force)")
    out_dir.mkdir(parents=True, exist_ok=True)
    types = {}
    for name, topic in sorted(bag.info.topics.items()):
        try:
            types[name] = import_type(topic.type)
        except (ImportError, AttributeError, ValueError):
            report.skipped[name] = f"type {topic.type} not installed"
    rows = defaultdict(list)
    decoded = defaultdict(list)
    for msg in bag.messages(sorted(types), allow_partial=allow_partial):
        if msg.topic in report.skipped:
            continue
        try:
            value = deserialize_message(msg.data, types[msg.topic])
        except Exception:  # noqa: BLE001 - rclpy raises RMWError on a layout mismatch
            report.skipped[msg.topic] = _undecodable(bag.info.topics[msg.topic])
            rows.pop(msg.topic, None)
            decoded.pop(msg.topic, None)
            continue
        rows[msg.topic].append({"log_time_ns": msg.log_time_ns, **flatten(value)})
        if msg.topic in PLOTTED_TOPICS:
            decoded[msg.topic].append(value)
    for name in sorted(set(types) - set(report.skipped)):
        columns = list(dict.fromkeys(k for row in rows[name] for k in row)) or ["log_time_ns"]
        path = out_dir / csv_name(name)
        with open(path, "w", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=columns, restval="")
            writer.writeheader()
            writer.writerows(rows[name])
        report.files.append(path)
    report.files.extend(_plots(decoded, out_dir))
    return report
