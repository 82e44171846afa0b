"""Checkpoint files: a running simulation saved to disk and resumed, or an
aged one started from (fc-run's ``aged_floor_file``). No ROS.

A file is one JSON line (the header: format, the settings that define the
run, and whatever the caller adds, such as its loop state) followed by the
bytes of :meth:`Simulation.checkpoint`. It is written atomically (a reader
finds the previous checkpoint or the new one, never a part), so a process
killed at any moment leaves a checkpoint it can resume from.
"""

from __future__ import annotations

import json
from pathlib import Path

from fc_bag.fsio import write_atomic
from fc_sim_node.digout import Planner
from fc_sim_node.floor import Floor
from fc_sim_node.simulation import Simulation

FORMAT = "fc_sim_node checkpoint 1"


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed here: unreadable, another format,
    or saved by a run with other settings (the message names the first one)."""


def save(path: Path | str, sim: Simulation, run: dict, state: dict) -> None:
    """Write ``sim`` to ``path`` with ``run`` (the settings that define the run,
    JSON-able) and ``state`` (the caller's own, JSON-able). Raises
    fc_bag.fsio.WriteError when the file cannot be written (the previous one stays)."""
    header = json.dumps({"format": FORMAT, "t_s": sim.now, "run": run, "state": state}, allow_nan=False)
    write_atomic(path, header.encode() + b"\n" + sim.checkpoint())


def load(path: Path | str, floor: Floor, planner: Planner, run: dict) -> tuple[Simulation, dict]:
    """The simulation saved in ``path`` and the caller's ``state``, on ``floor``
    with ``planner``. CheckpointError when the file is not a checkpoint of
    this format or ``run`` differs from the settings it was saved with."""
    data = Path(path).read_bytes()
    line, sep, body = data.partition(b"\n")
    try:
        header = json.loads(line) if sep else None
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT!r} file")
    saved = header.get("run", {})
    for key in sorted(set(saved) | set(run)):
        if saved.get(key) != run.get(key):
            raise CheckpointError(f"{path}: saved by a run with {key}={saved.get(key)!r}, this one has "
                                  f"{run.get(key)!r}")
    try:
        sim = Simulation.restore(body, floor, planner)
    except ValueError as err:
        raise CheckpointError(f"{path}: {err}") from None
    return sim, header.get("state", {})
