"""The simulator node's run, without ROS: a state machine (:class:`State`)
that :meth:`Runner.step` moves on without ever waiting, doing its I/O
through a :class:`Port` (the node).

Starting: the simulation is built (resumed from the checkpoint file, started
from the aged floor file, or laid out and aged here, which needs the
planner), then the run waits for the planner and ``wait_for_subscribers``
on ``/throughput``, each within ``startup_timeout_s``. Running: tick by tick
along the :class:`~fc_sim_node.schedule.RunSchedule`, paced in live mode
(:class:`~fc_sim_node.pacing.Pacer`), callbacks served every
``SERVE_PERIOD_S`` in a fast run; a sync point saves the checkpoint and, in
lockstep, holds the run (:class:`~fc_sim_node.sync.SyncHold`). Ending: the
summary out, then a bounded wait for its readers. A stop signal ends the
run where it is (before it runs, nothing is published).
"""

from __future__ import annotations

import enum
import math
import os
import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from fc_digout.plan import PlannerUnavailable
from fc_sim_node import lifecycle
from fc_sim_node.config import SimConfig
from fc_sim_node.digout import Planner
from fc_sim_node.floor import Floor
from fc_sim_node.metrics import StationSnapshot
from fc_sim_node.pacing import Pacer
from fc_sim_node.schedule import RunSchedule
from fc_sim_node.simulation import Simulation, WindowReport
from fc_sim_node.sync import Facts, SyncHold, SyncTimeout

SERVE_PERIOD_S = 0.02
"""Wall seconds between the callbacks served in a fast run (parameter sets between ticks)."""
POLL_S = 0.01
"""Longest wall wait for callbacks while the run waits for something (a stop is seen this often)."""
PACE_POLL_S = 0.05
"""Longest wall wait for callbacks in live mode until the next instant is due."""


class State(enum.Enum):
    STARTING = "starting"  # the simulation built, then the planner and /throughput's subscribers waited for
    RUNNING = "running"
    HELD = "held"  # at a lockstep sync point
    ENDING = "ending"  # the summary out, a bounded wait for its readers
    DONE = "done"


class RunError(Exception):
    """The run cannot go on (planner gone, tuner silent in lockstep)."""


class Stopped(Exception):
    """A stop signal came: the run ends where it is (:meth:`Runner.stop`)."""


class Port(Protocol):
    """What the run does through the node."""

    def planner_ready(self) -> bool: ...
    def subscribers(self) -> int: ...  # /throughput's
    def facts(self) -> Facts: ...  # what holds a sync point
    def resumed(self, resumed: lifecycle.Resumed) -> None: ...  # the node's part of a resume
    def info(self, message: str) -> None: ...
    def publish_windows(self, reports: list[WindowReport], stations: list[StationSnapshot]) -> None: ...
    def publish_clock(self, t_s: float) -> None: ...
    def publish_view(self, t_s: float, sim: Simulation) -> None: ...
    def save_checkpoint(self, sim: Simulation, loop: dict[str, float | None]) -> None: ...
    def synced(self, t_sync: float) -> None: ...  # a hold released
    def report_sync(self, message: str, error: bool) -> None: ...  # a warning, or why the hold timed out
    def tuner(self) -> str: ...  # the tuner as the graph names it
    def publish_summary(self, sim: Simulation, incomplete: str | None, run_wall_s: float) -> None: ...
    def summary_read(self) -> bool: ...  # as many readers of the summary as the run had, and hold false
    def wait_acked(self) -> None: ...  # bounded
    def ok(self) -> bool: ...  # the node can still publish


class Runner:
    """One run of ``config`` on ``floor`` with ``plan``, on the node's
    parameters as ``params()`` gives them now (changes apply at once);
    ``resuming``: from the checkpoint file, saved with the settings ``run``;
    ``aged``: the settings of the aged floor file. ``clock``: wall seconds."""

    def __init__(self, port: Port, params: Callable[[], Mapping[str, Any]], floor: Floor, config: SimConfig,
                 plan: Planner, *, resuming: bool, run: dict[str, Any], aged: dict[str, Any],
                 clock: Callable[[], float] = time.monotonic):
        self.port, self.params, self.clock = port, params, clock
        self._floor, self._config, self._plan, self._resuming = floor, config, plan, resuming
        self._settings = {"run": run, "aged": aged}
        self.state, self.stop_signal, self.finished = State.STARTING, "", False  # finished: reached duration_s
        self.before_sim = False
        self.sim: Simulation | None = None
        self.schedule: RunSchedule | None = None
        self._hold: SyncHold | None = None
        self._pacer = Pacer()
        self._due: float | None = None  # live mode: the wall instant the next tick is due at
        self._serve_at = self._run_t0 = self._end_by = 0.0
        self._waits = self._start_waits()

    def _start_waits(self) -> lifecycle.Waits:
        p = self.params()
        service, wait, need = p["planner_service"], p["startup_timeout_s"], p["wait_for_subscribers"]
        ages = not self._resuming and not p["aged_floor_file"] and self._config.aging_s > 0
        if ages:
            self.port.info(f"aging the floor for {self._config.aging_s:g} sim s (planner {service})")
        waits = lifecycle.Waits(wait, self.clock)
        waits.add(lambda: not ages or self.port.planner_ready(), lifecycle.CannotStart(
            f"aging the floor needs the planner, and {service} did not come within {wait:g} s "
            "(aging_s:=0 starts without it)"), then=self._build)
        waits.add(self.port.planner_ready, RunError(f"planner service {service} not available within {wait:g} s"))
        waits.add(lambda: self.port.subscribers() >= need,
                  RunError(f"{need} subscribers on /throughput did not appear within {wait:g} s"))
        return waits

    def _build(self) -> None:
        """The simulation; CannotStart when it cannot be built as asked."""
        p = self.params()
        try:
            if self._resuming:
                resumed = lifecycle.resume(p["checkpoint_file"], self._floor, self._plan, self._settings["run"])
                self.schedule = self._run_schedule(resumed.loop)
                self.port.resumed(resumed)
                self.sim = resumed.sim
            elif p["aged_floor_file"]:
                self.sim, aged_rho = lifecycle.from_aged_floor(p["aged_floor_file"], self._floor, self._config,
                                                               self._plan, self._settings["aged"])
                self.port.info(f"starting from the aged floor {p['aged_floor_file']} (aged "
                               f"{self._config.aging_s:g} sim s at rho {aged_rho:g})")
            else:
                self.sim = Simulation(self._floor, self._config, self._plan)
        except PlannerUnavailable as err:
            raise lifecycle.CannotStart(f"aging the floor: {err}") from err
        except ValueError as err:  # a setting the model refuses
            raise lifecycle.CannotStart(str(err)) from err

    def _run_schedule(self, saved: Mapping[str, float | None] | None = None) -> RunSchedule:
        p = self.params()
        syncs = p["lockstep"] or bool(p["checkpoint_file"])
        return RunSchedule(p["duration_s"] if p["duration_s"] > 0 else math.inf, p["clock_period_s"],
                           p["sync_period_s"] if syncs else None, p["floor_view_period_s"] or None, saved)

    def stop(self, signal_name: str) -> None:
        """End the run where it is: the next step, or a plan's wait (:meth:`check_stop`), sees it.
        ``before_sim``: the first stop came before the simulation existed (nothing ran, as
        a signal before the node is made)."""
        if not self.stop_signal:
            self.stop_signal, self.before_sim = signal_name, self.sim is None

    def check_stop(self) -> None:
        """Raise Stopped once a stop signal came."""
        if self.stop_signal:
            raise Stopped(self.stop_signal)

    def parameters_set(self, changed: Mapping[str, Any]) -> None:
        """Parameters the node took at run time (``params()`` gives them already):
        a tunable the simulator owns applies to the simulation at once (before
        it exists, only a resume sets them, to its own values); with a new
        ``real_time_factor`` the run is paced at that rate from the next tick."""
        for name, value in changed.items():
            if name in lifecycle.TUNED_HERE and self.sim is not None:
                self.sim.set_parameter(name, value)
            elif name == "real_time_factor":
                self._pacer.reanchor()

    def incomplete(self) -> str | None:
        """Why the run has not reached ``duration_s``; None when it has, or runs until stopped."""
        assert self.sim is not None
        return lifecycle.incomplete(self.sim.now, self.params()["duration_s"], self.finished, self.stop_signal)

    def step(self) -> float | None:
        """Move the run on by one step of its state, without waiting: the wall
        seconds the node may serve callbacks before the next step, None to step
        again at once. Raises CannotStart when the run cannot start, RunError,
        PlannerUnavailable or the port's errors (a checkpoint not written) when
        it cannot go on."""
        try:
            if self.state in (State.STARTING, State.RUNNING, State.HELD):
                self.check_stop()
            if self.state is State.STARTING:
                return self._start()
            if self.state is State.RUNNING:
                return self._tick()
            if self.state is State.HELD:
                return self._held()
        except Stopped:
            if self.state is State.STARTING:  # nothing ran
                self.state = State.DONE
                return None
            self._end()
        return self._ending() if self.state is State.ENDING else None

    def _start(self) -> float | None:
        if not self._waits.poll():
            return POLL_S
        assert self.sim is not None
        self._run_t0 = self.clock()  # the run's own wall time, start-up and the wait for subscribers excluded
        self.schedule = self.schedule or self._run_schedule()
        self.port.publish_clock(self.sim.now)
        self.state = State.RUNNING
        return None

    def _tick(self) -> float | None:
        sim, schedule, p = self.sim, self.schedule, self.params()
        assert sim is not None and schedule is not None
        if sim.now >= schedule.end_s:
            self._end()
            return None
        target = schedule.target()
        if self._due is None:
            self._due = self._pacer.due(target, p["real_time_factor"], self.clock(), sim.now)
        if self._due is not None and (left := self._due - self.clock()) > 0:
            return min(left, PACE_POLL_S)
        self._due = None
        reports = sim.run_until(target)
        self.port.publish_windows(reports, sim.station_states() if reports else [])
        self.port.publish_clock(target)
        due = schedule.reached(target)
        if due.view:
            self.port.publish_view(target, sim)
        if due.sync is not None:
            if p["checkpoint_file"]:  # before the tuner's update: a resumed run waits for it again
                self.port.save_checkpoint(sim, schedule.to_dict())
            if p["lockstep"]:
                self._hold = SyncHold(due.sync, p["wait_for_subscribers"], p["sync_timeout_s"],
                                      p["planner_timeout_s"], self.clock())
                self.state = State.HELD
                return self._held()
            schedule.synced()
        return self._served()

    def _served(self) -> float | None:
        """0 (serve what is pending: parameter sets) every SERVE_PERIOD_S between ticks, else None."""
        if self.clock() < self._serve_at:
            return None
        self._serve_at = self.clock() + SERVE_PERIOD_S
        return 0.0

    def _held(self) -> float | None:
        hold, schedule = self._hold, self.schedule
        assert hold is not None and schedule is not None
        facts = self.port.facts()
        if hold.released(facts):
            self.port.synced(hold.t_sync)
            schedule.synced()
            self.state = State.RUNNING
            return self._served()
        if self.clock() >= hold.next_look_s:
            self.port.publish_clock(hold.t_sync)  # for a node started during the hold
            try:
                warning = hold.look(self.clock(), facts, self.params()["planner_timeout_s"], self.port.tuner)
            except SyncTimeout as err:
                self.port.report_sync(err.why, error=True)
                raise RunError(str(err)) from err
            if warning:
                self.port.report_sync(warning, error=False)
        return POLL_S

    def _end(self) -> None:
        """The run is over (its end, or a stop signal): the summary (``incomplete``
        says why when it stopped early), then the ending wait (:meth:`_ending`)."""
        sim, p = self.sim, self.params()
        assert sim is not None
        if not self.port.ok():
            self.state = State.DONE  # shut down from outside: nothing can be published
            return
        self.finished = sim.now >= (p["duration_s"] if p["duration_s"] > 0 else math.inf)
        if self.finished and p["checkpoint_file"]:  # the run is over: a later start with this file begins a new one
            os.remove(p["checkpoint_file"])
        self.port.publish_summary(sim, self.incomplete(), self.clock() - self._run_t0)
        self._end_by = self.clock() + p["startup_timeout_s"]
        self.state = State.ENDING

    def _ending(self) -> float | None:
        """The summary and the windows' history die with the node: first wait
        (bounded by ``startup_timeout_s``; a stop signal ends it) until the
        summary is read (``Port.summary_read``: a recorder respawned just now
        may not have subscribed yet), then for its acknowledgements."""
        if not self.port.summary_read() and not self.stop_signal and self.clock() <= self._end_by:
            return POLL_S
        self.port.wait_acked()
        self.state = State.DONE
        return None
