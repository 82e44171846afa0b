"""The tuner's state file: the tuner's state (:meth:`Tuner.to_dict`) and the
last /esc/state messages it published (``sent``: serialized, base64; the
last one is the update the state was saved for), which a restarted tuner
publishes again (:mod:`esc_tuner_node.resume`). Pure Python, no ROS."""

from __future__ import annotations

import json
from pathlib import Path

from esc_tuner_node.tuners import Tuner, tuner_from_dict
from fc_bag.fsio import write_atomic


def load(path: str | Path, method: str, tuned: list[str]) -> tuple[Tuner, list[str]]:
    """The tuner saved in ``path`` by ``method`` for ``tuned`` and the
    messages it sent last (oldest first; empty in a file without them). A
    file's ``published`` record (written before ``sent`` held it) is
    ignored. OSError for a file that cannot be read, ValueError for one that
    is not such a state."""
    saved = json.loads(Path(path).read_text())
    sent: object = []
    if isinstance(saved, dict):
        saved.pop("published", None)
        sent = saved.pop("sent", [])
    tuner = tuner_from_dict(saved, method, tuned)
    if not (isinstance(sent, list) and all(isinstance(m, str) for m in sent)):
        raise ValueError("sent must be a list of strings (serialized /esc/state messages, base64)")
    return tuner, sent


def save(path: str | Path, tuner: Tuner, sent: list[str]) -> None:
    """Write the state atomically; ``fc_bag.fsio.WriteError`` when it cannot
    be written (a full disk), the previous file then unchanged."""
    write_atomic(path, json.dumps({**tuner.to_dict(), "sent": sent}))
