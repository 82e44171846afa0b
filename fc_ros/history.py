"""The last messages a node sent on one topic, kept serialized: what it saves
with its state and publishes again when it resumes (a late joiner, such as a
respawned recorder, then misses none of them).

Saved, each message is its CDR serialization in base64 (ASCII), so a list
of them fits a JSON state file."""

from __future__ import annotations

import base64
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Generic, TypeVar

from rclpy.serialization import deserialize_message, serialize_message

M = TypeVar("M")


class History(Generic[M]):
    """The last ``maxlen`` messages of type ``msg_type`` appended, oldest
    first; an append beyond ``maxlen`` drops the oldest."""

    def __init__(self, msg_type: type[M], maxlen: int) -> None:
        self.msg_type = msg_type
        self._kept: deque[bytes] = deque(maxlen=maxlen)

    def append(self, msg: M) -> None:
        """Keep ``msg`` as it is now (later changes to it are not kept)."""
        self._kept.append(serialize_message(msg))

    def encoded(self) -> list[str]:
        """The messages kept, oldest first, each serialized (CDR) in base64: what :meth:`load` reads."""
        return [base64.b64encode(m).decode("ascii") for m in self._kept]

    @classmethod
    def load(cls, msg_type: type[M], encoded: Iterable[str], maxlen: int) -> History[M]:
        """The history :meth:`encoded` gave (only its last ``maxlen`` kept).
        ValueError for an item that is not base64 or not a ``msg_type``."""
        history = cls(msg_type, maxlen)
        for i, item in enumerate(encoded):
            try:
                raw = base64.b64decode(item, validate=True)
                deserialize_message(raw, msg_type)
            except Exception as err:  # rclpy raises its own error for bytes that do not decode
                raise ValueError(f"saved message {i} does not decode as {msg_type.__name__} ({err})") from err
            history._kept.append(raw)
        return history

    def __iter__(self) -> Iterator[M]:
        """The messages kept, oldest first, each decoded anew."""
        return (deserialize_message(m, self.msg_type) for m in self._kept)
