"""Run ids: the messages of one run only (fc-run names each run; docs/faults.md "No cross-talk")."""

from __future__ import annotations

from collections.abc import Callable


class RunFilter:
    """Takes the messages of run ``run_id``. With an empty ``run_id`` every
    message is taken (a node started by hand, outside fc-run); otherwise only
    those stamped with the same id. ``on_foreign(other)`` is called for the
    first refused message of each other id, so that a node warns once per
    foreign run; ``refused`` counts them all."""

    def __init__(self, run_id: str, on_foreign: Callable[[str], None] = lambda other: None):
        self.run_id = run_id
        self.refused: dict[str, int] = {}  # other run id -> messages refused
        self._on_foreign = on_foreign

    def admits(self, other: str) -> bool:
        """Whether a message of run ``other`` is taken."""
        if not self.run_id or other == self.run_id:
            return True
        self.refused[other] = self.refused.get(other, 0) + 1
        if self.refused[other] == 1:
            self._on_foreign(other)
        return False
