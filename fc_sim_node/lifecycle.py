"""How the simulator node's run starts and ends, without ROS: resuming from
a checkpoint file (and the tuned values a resumed node takes) or starting
from an aged floor file, the start-up waits, and the run's summary. The
node passes ROS's part (its last windows as ``fc_ros.history.History.encoded``
gives them, its conditions as callables).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol

from fc_sim_node import checkpoint
from fc_sim_node.config import SimConfig
from fc_sim_node.digout import Planner
from fc_sim_node.floor import Floor
from fc_sim_node.simulation import Simulation
from fc_tunables import TUNABLES

TUNED_HERE = tuple(name for name, t in TUNABLES.items() if t.owner == "fc_sim_node")
"""The tunable parameters the simulator owns (:meth:`Simulation.set_parameter`)."""
_EPS_S = 1e-6


class CannotStart(Exception):
    """The simulation cannot start as asked; the message says why."""


@dataclasses.dataclass(frozen=True)
class Resumed:
    """A run resumed from its checkpoint: the simulation, the run schedule's
    state (:meth:`fc_sim_node.schedule.RunSchedule.to_dict`), the planner
    timeouts counted so far and the windows it had published last, as
    :meth:`fc_ros.history.History.encoded` gives them."""

    sim: Simulation
    loop: dict[str, float | None]
    planner_timeouts: int
    sent: list[str]


def save(path: Path | str, sim: Simulation, run: dict[str, Any], loop: Mapping[str, float | None],
         planner_timeouts: int, sent: Iterable[str]) -> None:
    """The checkpoint :func:`resume` reads; fc_bag.fsio.WriteError when it cannot be written."""
    state = {"loop": dict(loop), "planner_timeouts": planner_timeouts,
             "sent": list(sent)}
    checkpoint.save(path, sim, run, state)


def resume(path: Path | str, floor: Floor, plan: Planner, run: dict[str, Any]) -> Resumed:
    """The run :func:`save` left in ``path``, saved with the settings ``run``;
    CannotStart (``cannot resume from <path>: ...``) for a file that does not
    read, of another run or whose saved windows are not a list of strings."""
    try:
        sim, state = checkpoint.load(path, floor, plan, run)
        loop, timeouts = dict(state["loop"]), int(state["planner_timeouts"])
    except (OSError, checkpoint.CheckpointError, KeyError, TypeError, ValueError) as err:
        raise CannotStart(f"cannot resume from {path}: {err}") from err
    sent = state.get("sent", [])
    if not isinstance(sent, list) or not all(isinstance(m, str) for m in sent):
        raise CannotStart(f"cannot resume from {path}: its saved windows are not a list of strings")
    return Resumed(sim, loop, timeouts, sent)


class AppliedParameter(Protocol):
    """One tuned parameter as ``/esc/state`` reports it (``msgs_schema/EscParameter``)."""

    node: str
    name: str
    applied_raw: float
    set_ok: bool


def tuned_values(sim: Simulation) -> dict[str, float]:
    """The values of ``TUNED_HERE`` in force in ``sim`` (a resumed one: as the tuner last set them)."""
    return {name: sim.parameter(name) for name in TUNED_HERE}


def applied_on(node: str, stamp_s: float, parameters: Iterable[AppliedParameter],
               t_sync: float) -> dict[str, float]:
    """After a resume: the values the tuner applied on ``node`` for sync point
    ``t_sync``, as the ``/esc/state`` stamped ``stamp_s`` (sim s) with
    ``parameters`` says (it may have set them on the process the resumed one
    replaces, after the checkpoint); none when that state is of another sync
    point. Sets that failed are not taken."""
    if abs(stamp_s - t_sync) > _EPS_S:
        return {}
    return {p.name: p.applied_raw for p in parameters if p.node.lstrip("/") == node and p.set_ok}


def from_aged_floor(path: Path | str, floor: Floor, config: SimConfig, plan: Planner,
                    settings: dict[str, Any]) -> tuple[Simulation, float]:
    """The simulation aged in ``path`` (at ``settings``), at ``config``'s rho
    (a respawn after the tuner moved rho), and the rho it was aged at.
    CannotStart for a file that does not read, was aged at other settings or
    with another config (rho aside; the message names the first difference)."""
    try:
        sim, _ = checkpoint.load(path, floor, plan, settings)
    except (OSError, checkpoint.CheckpointError) as err:
        raise CannotStart(f"cannot start from the aged floor: {err}") from err
    aged_rho = sim.cfg.rho
    differs = dataclasses.replace(sim.cfg, rho=config.rho).first_difference(config)
    if differs:
        raise CannotStart(f"cannot start from the aged floor {path}: aged with {differs}")
    if aged_rho != config.rho:
        sim.set_rho(config.rho)
    return sim, aged_rho


class Waits:
    """Conditions waited for in turn, each for at most ``timeout_s`` (wall
    seconds on ``clock``) from the first :meth:`poll` that finds it not ready."""

    def __init__(self, timeout_s: float, clock: Callable[[], float]):
        self.timeout_s, self._clock = timeout_s, clock
        self._waits: deque[tuple[Callable[[], bool], Exception, Callable[[], None] | None]] = deque()
        self._deadline: float | None = None

    def add(self, ready: Callable[[], bool], error: Exception, then: Callable[[], None] | None = None) -> None:
        """Wait for ``ready()``; raise ``error`` when it is not within the
        timeout; call ``then()`` once it is (it may add further waits)."""
        self._waits.append((ready, error, then))

    def poll(self) -> bool:
        """Whether every wait is over; raises the error of the one still not
        ready ``timeout_s`` after it began."""
        while self._waits:
            ready, error, then = self._waits[0]
            if not ready():
                now_s = self._clock()
                self._deadline = now_s + self.timeout_s if self._deadline is None else self._deadline
                if now_s > self._deadline:
                    raise error
                return False
            self._waits.popleft()
            self._deadline = None
            if then is not None:
                then()
        return True


def incomplete(now_s: float, duration_s: float, finished: bool, stop_signal: str) -> str | None:
    """Why a run at sim time ``now_s`` has not reached ``duration_s`` (0: runs
    until stopped); None when it has (``finished``) or runs until stopped."""
    if finished or duration_s <= 0:
        return None
    by = f" by {stop_signal}" if stop_signal else ""
    return (f"stopped{by} at t={now_s:g} s, before the end of the run (duration_s {duration_s:g}): "
            "the run is incomplete")


def summary(sim: Simulation, run_id: str, planner_timeouts: int, run_wall_s: float, incomplete: str | None,
            other_runs_ignored: Mapping[str, int]) -> dict[str, Any]:
    """The run's summary as ``/sim_summary`` carries it: the simulation's,
    with ``incomplete`` and ``other_runs_ignored`` only when there are."""
    return {**sim.summary(), "run_id": run_id, "planner_timeouts": planner_timeouts, "run_wall_s": run_wall_s,
            **({"incomplete": incomplete} if incomplete else {}),
            **({"other_runs_ignored": dict(other_runs_ignored)} if other_runs_ignored else {})}
