"""The tuner's state file: the tuner's state (:meth:`Tuner.to_dict`), the
last /esc/state it published (:func:`esc_tuner_node.lockstep.step_record`)
and the last ones as sent (``sent``: serialized messages, base64), which a
restarted tuner publishes again. Pure Python, no ROS."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from esc_tuner_node.lockstep import step_from_record
from esc_tuner_node.tuners import Tuner, tuner_from_dict
from fc_bag.fsio import write_atomic


def load(path: str | Path, method: str, tuned: list[str]) -> tuple[Tuner, dict[str, Any] | None, list[str]]:
    """The tuner saved in ``path`` by ``method`` for ``tuned``, its last
    published step's record (None in a file without one) and the messages it
    sent last (oldest first; empty in a file without them). OSError for a
    file that cannot be read, ValueError for one that is not such a state."""
    saved = json.loads(Path(path).read_text())
    published = saved.pop("published", None) if isinstance(saved, dict) else None
    sent = saved.pop("sent", []) if isinstance(saved, dict) else []
    tuner = tuner_from_dict(saved, method, tuned)
    if published is not None:
        step_from_record(published, len(tuner.params))  # checked now: a restart publishes it
    if not (isinstance(sent, list) and all(isinstance(m, str) for m in sent)):
        raise ValueError("sent must be a list of strings (serialized /esc/state messages, base64)")
    return tuner, published, sent


def save(path: str | Path, tuner: Tuner, published: dict[str, Any] | None, sent: list[str]) -> None:
    """Write the state atomically; ``fc_bag.fsio.WriteError`` when it cannot
    be written (a full disk), the previous file then unchanged."""
    write_atomic(path, json.dumps({**tuner.to_dict(), "published": published, "sent": sent}))
