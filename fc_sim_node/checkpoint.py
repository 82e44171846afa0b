"""Checkpoints: a simulation's whole state as bytes (:func:`dumps`,
:func:`loads`), and checkpoint files, a running simulation saved to disk
and resumed, or an aged one started from (fc-run's ``aged_floor_file``).
No ROS.

The state is pickled with everything it holds (events, robots, pods,
stations, metrics, RNG streams) but the floor, the planner and the trace,
which :func:`loads` is given; a load refuses any callable outside the
simulator's own modules and the standard types it uses.

A file is one JSON line (the header: format, the settings that define the
run, and whatever the caller adds, such as its loop state) followed by the
bytes of :func:`dumps`. It is written atomically (a reader finds the
previous checkpoint or the new one, never a part), so a process killed at
any moment leaves a checkpoint it can resume from.
"""

from __future__ import annotations

import copyreg
import io
import json
import pickle
from pathlib import Path
from typing import Any

from fc_bag.fsio import write_atomic
from fc_digout.plan import DigoutRequest, Plan
from fc_sim_node.digout import Planner
from fc_sim_node.events import Trace
from fc_sim_node.floor import Floor
from fc_sim_node.simulation import Simulation

FORMAT = "fc_sim_node checkpoint 1"


CHECKPOINT_VERSION = 4
"""Bumped whenever the simulator's state changes shape."""


def dumps(sim: Simulation) -> bytes:
    """``sim``'s whole state as bytes; :func:`loads` continues the run from it
    exactly. The floor, planner and trace are not in it: ``loads`` is given them."""
    planner, trace = sim.digouts.planner, sim.trace
    sim.digouts.planner, sim.trace = _detached_planner, None
    try:
        buf = io.BytesIO()
        pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
        pickler.dispatch_table = {**copyreg.dispatch_table, Floor: lambda _floor: (_restored_floor, ())}
        pickler.dump((CHECKPOINT_VERSION, sim))
    finally:
        sim.digouts.planner, sim.trace = planner, trace
    return buf.getvalue()


def loads(data: bytes, floor: Floor, planner: Planner, trace: Trace | None = None) -> Simulation:
    """The simulation :func:`dumps` saved, on ``floor`` (the map it ran on)
    with ``planner`` and ``trace``. ValueError for data that is not a
    checkpoint of this version."""
    _RESTORING.append(floor)
    try:
        version, sim = _Restorer(io.BytesIO(data)).load()
    except Exception as err:  # noqa: BLE001 - whatever a damaged file raises, it is not a checkpoint
        raise ValueError(f"not a simulator checkpoint: {type(err).__name__}: {err}") from None
    finally:
        _RESTORING.pop()
    if version != CHECKPOINT_VERSION or not isinstance(sim, Simulation):
        raise ValueError(f"checkpoint version {version!r}, this simulator reads {CHECKPOINT_VERSION}")
    sim.digouts.planner, sim.trace = planner, trace
    return sim


def _detached_planner(request: DigoutRequest) -> Plan:
    """The planner of a simulation being checkpointed: ``loads`` puts the real one back."""
    raise RuntimeError("a checkpointed simulation has no planner until restored")


_RESTORING: list[Floor] = []
"""The floor a checkpoint being restored runs on (the floor is not pickled)."""


def _restored_floor() -> Floor:
    if not _RESTORING:
        raise pickle.UnpicklingError("a floor outside checkpoint.loads")
    return _RESTORING[-1]


class _Restorer(pickle.Unpickler):
    """Loads only the simulator's own classes and the standard types it uses:
    a checkpoint names no other callable (a file that does is refused)."""

    _PACKAGES = ("fc_sim_node", "fc_digout", "numpy")
    _NAMES = {
        "builtins": {"set", "frozenset", "list", "dict", "tuple", "int", "float", "bool", "str", "bytes",
                     "bytearray", "complex", "range", "slice", "object", "getattr"},
        "collections": {"deque", "Counter", "OrderedDict", "defaultdict"},
        "functools": {"partial"},
        "random": {"Random"},
        "copyreg": {"_reconstructor"},
    }

    def find_class(self, module: str, name: str) -> Any:
        if module.split(".")[0] in self._PACKAGES or name in self._NAMES.get(module, ()):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"checkpoint refers to {module}.{name}")


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed here: unreadable, another format,
    or saved by a run with other settings (the message names the first one)."""


def save(path: Path | str, sim: Simulation, run: dict[str, Any], state: dict[str, Any]) -> None:
    """Write ``sim`` to ``path`` with ``run`` (the settings that define the run,
    JSON-able) and ``state`` (the caller's own, JSON-able). Raises
    fc_bag.fsio.WriteError when the file cannot be written (the previous one stays)."""
    header = json.dumps({"format": FORMAT, "t_s": sim.now, "run": run, "state": state}, allow_nan=False)
    write_atomic(path, header.encode() + b"\n" + dumps(sim))


def load(path: Path | str, floor: Floor, planner: Planner, run: dict[str, Any]) -> tuple[Simulation, dict[str, Any]]:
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
        sim = loads(body, floor, planner)
    except ValueError as err:
        raise CheckpointError(f"{path}: {err}") from None
    return sim, header.get("state", {})
