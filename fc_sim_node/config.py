"""A run's settings (``SimConfig``) and its scenario events (``ScenarioEvent``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from fc_sim_node.floor import Floor, FloorError

SCENARIO_KINDS = ("logout", "login")

PUTAWAY_NAMES = ("popularity", "deepest", "edge")
"""``SimConfig.putaway``: where a put-away lowers its pod (docs/simulator.md, "Put-away")."""
BLOCK_CONFLICTS = ("cells", "block")
"""``SimConfig.block_conflicts``: what keeps a plan and a put-away in one block apart."""
INITIAL_FLOORS = ("stowed", "random")
"""``SimConfig.initial_floor``: how the pods stand at t = 0."""

# The paper's RQ4 disturbance happens at a time drawn in 150-250 min.
RQ4_WINDOW_S = (150 * 60.0, 250 * 60.0)


@dataclass(frozen=True)
class ScenarioEvent:
    """``fraction`` of the online (logout) or offline (login) stations change
    at ``t_s`` sim seconds; ``t_s`` None draws the time from the run's seed,
    uniformly in 150-250 min (the paper's RQ4)."""

    kind: str
    fraction: float = 1.0
    t_s: float | None = None

    def check(self, where: str) -> None:
        """Raise ValueError naming ``where`` and the field on a bad value."""
        if self.kind not in SCENARIO_KINDS:
            raise ValueError(f"{where}: kind must be 'logout' or 'login', got {self.kind!r}")
        frac = self.fraction
        if isinstance(frac, bool) or not (isinstance(frac, (int, float)) and 0.0 <= frac <= 1.0):
            raise ValueError(f"{where}.fraction must be in [0, 1], got {frac!r}")
        t_s = self.t_s
        if t_s is not None and (isinstance(t_s, bool) or not (isinstance(t_s, (int, float))
                                                            and math.isfinite(t_s) and t_s >= 0)):
            raise ValueError(f"{where}.t_s must be >= 0 or None, got {t_s!r}")

    @classmethod
    def from_dict(cls, raw: Any, where: str = "event") -> ScenarioEvent:
        """Build from ``{"kind", "fraction"?, "t_s"?}`` (summary.json's form);
        ValueError naming the field on unknown keys or bad values."""
        if not isinstance(raw, dict):
            raise ValueError(f"{where}: must be a mapping, got {raw!r}")
        unknown = sorted(set(raw) - {"kind", "fraction", "t_s"})
        if unknown:
            raise ValueError(f"{where}.{unknown[0]}: unknown key")
        kind = raw.get("kind")
        if kind not in SCENARIO_KINDS:
            raise ValueError(f"{where}: kind must be 'logout' or 'login', got {kind!r}")
        event = cls(kind=str(kind), fraction=raw.get("fraction", 1.0), t_s=raw.get("t_s"))
        event.check(where)
        return event


def rq4_events(fraction: float = 0.5, login_t_s: float | None = None) -> list[ScenarioEvent]:
    """The paper's RQ4 disturbance: ``fraction`` of stations log off at a time
    drawn from the run's seed uniformly in 150-250 min; they log on again at
    ``login_t_s`` when given."""
    events = [ScenarioEvent("logout", fraction)]
    if login_t_s is not None:
        events.append(ScenarioEvent("login", 1.0, login_t_s))
    return events


MODEL_OPTIONS = ("unladen_in_lanes", "shuffle_helpers", "zipf_s", "putaway", "block_conflicts", "initial_floor",
                 "aging_s")
"""The SimConfig fields that are model options, with read-only fc_sim_node parameters of the same names."""


@dataclass
class SimConfig:
    """One run's settings. Kinematics default to a Kiva-like drive unit.

    Model options (docs/simulator.md, "Model options"): ``unladen_in_lanes``
    sends unladen robots (crews, shuffle helpers) to their block through the
    lanes and crossings (False: straight under the stored pods, sharing
    nothing); ``shuffle_helpers`` has a shuffled put-away's inward shifts done
    by a helper robot from the idle pool (False: by the laden robot itself);
    ``zipf_s`` is the skew of pod demand; ``putaway`` the put-away policy
    (``PUTAWAY_NAMES``); ``block_conflicts`` "cells" lets a plan and
    put-aways share a block where their cells do not meet, "block" keeps
    each out of a block the other is using; ``initial_floor`` "stowed" lays
    each block's pods out as its put-away policy stows them, "random" at
    random cells; ``aging_s`` > 0 then has the floor work that long at the
    run's own settings (same seed and planner, no scenario events) and
    goes on from there with the clock back at 0 (``Simulation._age``). ``direct_lifts`` lifts a target
    already on a boundary cell without asking the planner (its answer under
    any weights, so runs are the same with the A* planner); False asks for
    every target, for tools that record what the planner is asked.

    ``events`` holds ScenarioEvents; dicts of the same fields are converted
    (ValueError naming the event and field when one is bad).
    """

    robots: int = 300
    seed: int = 1
    rho: float = 1.0
    window_s: float = 60.0
    events: list[ScenarioEvent] = field(default_factory=list)
    speed_m_s: float = 1.5
    accel_m_s2: float = 1.0
    turn_s: float = 2.0
    lift_s: float = 1.5
    lower_s: float = 1.5
    zipf_s: float = 0.5
    deadlock_timeout_s: float = 120.0
    retry_s: float = 20.0
    max_plan_failures: int = 3
    unladen_in_lanes: bool = True
    shuffle_helpers: bool = True
    direct_lifts: bool = True
    putaway: str = "popularity"
    block_conflicts: str = "cells"
    initial_floor: str = "stowed"
    aging_s: float = 14400.0

    @classmethod
    def from_params(cls, p: Mapping[str, Any], events: Sequence[ScenarioEvent] = ()) -> SimConfig:
        """The config of fc_sim_node's parameters ``p`` (its robots, seed,
        rho, window and model options; ``events`` its scenario): the one
        place the node and fc-run's aging build it, so both age alike."""
        return cls(robots=p["robots"], seed=p["seed"], rho=p["rho"], window_s=p["window_s"], events=list(events),
                   **{k: p[k] for k in MODEL_OPTIONS})

    def __post_init__(self) -> None:
        self.events = [ev if isinstance(ev, ScenarioEvent) else ScenarioEvent.from_dict(ev, f"SimConfig.events[{i}]")
                       for i, ev in enumerate(self.events)]

    def first_difference(self, other: SimConfig) -> str:
        """The first field where this config differs from ``other``, as
        ``name=mine, this run has other's``; '' when they are equal."""
        for f in fields(self):
            mine, theirs = getattr(self, f.name), getattr(other, f.name)
            if mine != theirs:
                return f"{f.name}={mine!r}, this run has {theirs!r}"
        return ""

    def validate(self, floor: Floor) -> None:
        """Raise ValueError on a bad setting, FloorError when the fleet does not fit."""
        for name in ("rho", "window_s", "speed_m_s", "accel_m_s2", "deadlock_timeout_s", "retry_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"SimConfig.{name} must be finite and > 0, got {value!r}")
        for name in ("turn_s", "lift_s", "lower_s", "zipf_s", "aging_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"SimConfig.{name} must be finite and >= 0, got {value!r}")
        for name in ("unladen_in_lanes", "shuffle_helpers", "direct_lifts"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"SimConfig.{name} must be true or false, got {getattr(self, name)!r}")
        for name, choices in (("putaway", PUTAWAY_NAMES), ("block_conflicts", BLOCK_CONFLICTS),
                              ("initial_floor", INITIAL_FLOORS)):
            if getattr(self, name) not in choices:
                raise ValueError(f"SimConfig.{name} must be one of {', '.join(choices)}, got {getattr(self, name)!r}")
        if isinstance(self.max_plan_failures, bool) or not (isinstance(self.max_plan_failures, int)
                                                             and self.max_plan_failures >= 1):
            raise ValueError(f"SimConfig.max_plan_failures must be an integer >= 1, got {self.max_plan_failures!r}")
        if self.robots < 1:
            raise ValueError(f"SimConfig.robots must be >= 1, got {self.robots}")
        if self.robots > floor.cells_without_pod():
            raise FloorError(f"{floor.source}: robots: {self.robots} robots exceed the "
                             f"{floor.cells_without_pod()} cells without a pod")
        for i, ev in enumerate(self.events):
            if not isinstance(ev, ScenarioEvent):
                raise ValueError(f"SimConfig.events[{i}]: not a ScenarioEvent: {ev!r}")
            ev.check(f"SimConfig.events[{i}]")
