"""Run ids: the messages of one run only (fc-run names each run; docs/faults.md "No cross-talk")."""

from __future__ import annotations


class RunFilter:
    """Takes the messages of run ``run_id``. With an empty ``run_id`` every
    message is taken (a node started by hand, outside fc-run); otherwise only
    those stamped with the same id, and :meth:`admits` reports the first
    message of each other id, so that the node warns once per foreign run."""

    def __init__(self, run_id: str):
        self.run_id = run_id
        self.refused: dict[str, int] = {}  # other run id -> messages refused

    def admits(self, other: str) -> tuple[bool, bool]:
        """(the message of run ``other`` is taken, it is the first refused of ``other``)."""
        if not self.run_id or other == self.run_id:
            return True, False
        self.refused[other] = self.refused.get(other, 0) + 1
        return False, self.refused[other] == 1
