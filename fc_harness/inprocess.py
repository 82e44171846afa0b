"""The fast in-process mode: the simulator, planner and ESC cores in one loop, no ROS.

It follows the graph's lockstep exactly: sim time runs to the next update
time ``t_k + dt``; the mean throughput of the windows inside ``[t_k, t_k + dt]``
goes to the law; its new values are applied (gamma to the planner's weights,
rho to the simulator) before sim time moves on. As in the tuner node, an
interval its windows do not cover holds (no law step, nothing applied), and
a last interval shorter than ``dt`` gets no update. So for the same seed and
settings it gives the same windows and updates as ``fc-run`` through ROS (a
test holds it to that), only faster: used for sweeps and the experiments.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from esc_tuner_node.esc import EscSettings, TunedParameter
from esc_tuner_node.lockstep import UpdateSteps
from esc_tuner_node.tuned import DEFAULT_TUNED, builtin_parameters, builtin_ranges, default_initial
from esc_tuner_node.tuners import make_tuner
from fc_digout.plan import CostWeights
from fc_harness.summary import PARAM_FIELDS, clean, totals
from fc_harness.weights import WEIGHTS, plan_weights
from fc_sim_node.floor import Floor, load_floor
from fc_sim_node.schedule import RunSchedule
from fc_sim_node.simulation import SimConfig, Simulation, WindowReport
from planner_node.search import plan_digout

SIM_SET_BY_HARNESS = {"robots": "--robots", "seed": "--seed/--seeds", "rho": "--rho or the run's rho0",
                      "events": "the experiment's scenario"}
"""SimConfig fields the harness sets itself, and where they come from: ``--sim`` refuses them."""


MODEL_VERSION = 5
"""Raised by each change that alters runs at the same settings (the
simulator, the planner's plans, the law): a saved experiment run of another
version, or of none, is run again (``fc_harness.study.saved_matches``).
2: the planner of fc8e4b8, which picks other plans among equal-cost optima.
3: put-away by physics (popularity slotting on a stowed floor, cell
conflicts between plans and put-aways), dispatch at t = 0, MAP2's stations
round the perimeter.
4: the floor aged 4 h at each run's settings; a plan deferred for a pod on
its way in holds only its own request.
5: a run goes on from the state its aging left, floor, fleet and requests
(``Simulation._age``), not from its storage with an idle fleet."""


def sim_fields() -> dict[str, dataclasses.Field]:
    """The SimConfig fields ``--sim`` may set (read at run time: the model grows options)."""
    return {f.name: f for f in dataclasses.fields(SimConfig) if f.name not in SIM_SET_BY_HARNESS}


def _kind(default: Any) -> tuple[tuple[type, ...], str] | None:
    """Accepted JSON types and their name, from a field's default value."""
    if isinstance(default, bool):
        return (bool,), "true or false"
    if isinstance(default, int):
        return (int,), "an integer"
    if isinstance(default, float):
        return (int, float), "a number"
    if isinstance(default, str):
        return (str,), "a string"
    return None


def check_sim_overrides(sim: Mapping[str, Any], floor: Floor | None = None) -> dict[str, Any]:
    """Validate SimConfig overrides ``{field: value}``; return them as a dict.

    Raises ValueError naming the key: one of SIM_SET_BY_HARNESS, a key that is
    no SimConfig field (listing the valid ones), a value of the wrong type
    (judged by the field's default), or one ``SimConfig.validate`` refuses
    (checked against ``floor`` when given).
    """
    fields = sim_fields()
    for key, value in sim.items():
        if key in SIM_SET_BY_HARNESS:
            raise ValueError(f"--sim {key}: set by the harness itself ({SIM_SET_BY_HARNESS[key]}), not by --sim")
        if key not in fields:
            raise ValueError(f"--sim {key}: no such SimConfig field; valid keys: {', '.join(sorted(fields))}")
        f = fields[key]
        kind = _kind(f.default) if f.default is not dataclasses.MISSING else None
        if kind is not None and (isinstance(value, bool) != (kind[0] == (bool,)) or not isinstance(value, kind[0])):
            raise ValueError(f"--sim {key}: expects {kind[1]} (default {json.dumps(f.default)}), got {value!r}")
    out: dict[str, Any] = {k: float(v) if isinstance(fields[k].default, float) and isinstance(v, int) else v
                           for k, v in sim.items()}
    if floor is not None:
        try:
            SimConfig(robots=1, **out).validate(floor)
        except (TypeError, ValueError) as err:
            raise ValueError(f"--sim {', '.join(f'{k}={v!r}' for k, v in out.items())}: {err}") from None
    return out


def _pairs(flag: str, pairs: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` options as a dict: values are JSON (``true``, ``3``,
    ``0.5``, ``"name"``), or a plain string when not JSON."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"{flag} takes KEY=VALUE, got {pair!r}")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def parse_sim_overrides(pairs: Sequence[str], floor: Floor | None = None) -> dict[str, Any]:
    """``--sim KEY=VALUE`` options to SimConfig overrides, checked by
    :func:`check_sim_overrides`; raises ValueError naming the key."""
    return check_sim_overrides(_pairs("--sim", pairs), floor)


def parse_esc_overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``--esc KEY=VALUE`` options to EscSettings overrides (``dt_s``, ``gain``,
    ``adaptive_dither``, ...); ValueError naming the key for an unknown field
    or a value EscSettings refuses."""
    out = _pairs("--esc", pairs)
    fields = {f.name: f for f in dataclasses.fields(EscSettings)}
    for key, value in out.items():
        if key not in fields:
            raise ValueError(f"--esc {key}: no such EscSettings field; valid keys: {', '.join(sorted(fields))}")
        default = fields[key].default
        if isinstance(default, bool) != isinstance(value, bool) or (
                isinstance(default, (int, float)) and not isinstance(value, (int, float))):
            raise ValueError(f"--esc {key}: expects a value like {json.dumps(default)}, got {value!r}")
    try:
        EscSettings(**out)
    except (TypeError, ValueError) as err:
        raise ValueError(f"--esc: {err}") from None
    return out


def sim_config(robots: int, seed: int, rho: float, sim: Mapping[str, Any] = {}, events: Sequence = ()) -> SimConfig:
    """The SimConfig of a run: the harness's own fields plus ``sim`` overrides
    (checked by :func:`check_sim_overrides`; SimConfig.validate runs when the
    Simulation is built)."""
    return SimConfig(robots=robots, seed=seed, rho=rho, events=list(events), **check_sim_overrides(sim))


@dataclass
class RunSpec:
    """One run: floor, fleet, seed, initial parameters, policy and law settings.

    Tuning ranges come from ``ranges`` (``{name: [lower, upper]}``), else the
    map's ``tuning:`` section, else the global defaults (esc_tuner_node.tuned).
    ``gamma0`` None is the default initial dig cost, 0.4 of the gamma range
    (the paper's normalised theta_0); a given ``gamma0`` or ``rho0`` must lie
    inside the range of a tuned parameter (ValueError otherwise). ``sim``
    overrides SimConfig fields other than robots, seed, rho and events;
    ``planner`` passes ``max_lifted`` or ``max_expansions`` to the planner
    (ValueError for another name). ``weights`` sets the plan cost's alpha
    and beta (fc_harness.weights): ``"count"`` (the default) 1 and 1,
    ``"seconds"`` the robot-seconds of one SLIDE and one LIFT in this run's
    kinematics, so that gamma is in seconds too (the map's ``tuning:`` gamma
    range is measured at count weights: give ``ranges`` and ``gamma0`` in
    seconds with it, docs/esc.md "Weights in operational units").
    ``method`` is the tuner (esc_tuner_node.tuners.METHODS, seeded by ``seed``;
    ``oracle`` its values, ``{name: raw}``, for method oracle); ``policy``
    "fixed" drives none (the passive tuner, whatever ``method``).
    """

    map: str = "MAP1"
    robots: int = 300
    hours: float = 8.0
    seed: int = 1
    rho0: float = 2.0
    gamma0: float | None = None
    policy: str = "esc"  # or "fixed"
    method: str = "esc"  # the tuner, with policy "esc"
    oracle: dict = field(default_factory=dict)  # method oracle's values, {name: raw}
    tuned: tuple[str, ...] = DEFAULT_TUNED
    esc: dict = field(default_factory=dict)  # EscSettings overrides
    events: list = field(default_factory=list)  # simulator scenario events
    sim: dict = field(default_factory=dict)  # SimConfig overrides (--sim)
    ranges: dict = field(default_factory=dict)  # tuning range overrides, {name: [lower, upper]}
    planner: dict = field(default_factory=dict)  # plan_digout options: max_lifted, max_expansions
    weights: str = "count"  # plan-cost alpha, beta: "count" (1, 1) or "seconds" (fc_harness.weights)

    def tuning_ranges(self, floor: Floor | None = None) -> dict[str, tuple[float, float]]:
        """[lower, upper] of each built-in parameter for this run (``floor``: the
        map, loaded when not given)."""
        floor = load_floor(self.map) if floor is None else floor
        return builtin_ranges({**floor.tuning_ranges, **self.ranges})

    def resolved(self, floor: Floor | None = None) -> RunSpec:
        """This spec with ``gamma0`` filled in (None: 0.4 of the gamma range)."""
        if self.gamma0 is not None:
            return self
        return dataclasses.replace(self, gamma0=default_initial("gamma", self.tuning_ranges(floor)))

    def parameters(self, floor: Floor | None = None, alpha0: float = 1.0) -> list[TunedParameter]:
        """The tuned parameters on this run's ranges (``alpha0``: alpha's
        start, the run's plan weight); ValueError naming the map when an
        initial value lies outside its range."""
        floor = load_floor(self.map) if floor is None else floor
        try:
            return builtin_parameters(self.tuned, {"gamma": self.gamma0, "rho": self.rho0, "alpha": alpha0},
                                      self.tuning_ranges(floor))
        except ValueError as err:
            where = "RunSpec.ranges" if self.ranges else \
                f"the tuning: section of {floor.source}" if floor.tuning_ranges else "the global defaults"
            raise ValueError(f"{self.map}: {err}, from {where}") from None


def window_row(r: WindowReport) -> dict:
    """A summary.json window row (same keys as rows built from a bag)."""
    row = dataclasses.asdict(r)
    row["station_completed"] = dict(zip(row.pop("station_ids"), row.pop("station_completed")))
    row["robot_states"] = dict(zip(row.pop("robot_state_names"), row.pop("robot_state_counts")))
    return row


def run(spec: RunSpec, progress: Callable[[float, float], None] | None = None,
        on_update: Callable[[Simulation], None] | None = None) -> dict:
    """Run ``spec`` to its end and return its summary (summary.json's shape, no bag).
    ``progress(t, end)`` and ``on_update(sim)`` (e.g. ``fc_sim_node.invariants.check``)
    are called after each update."""
    floor = load_floor(spec.map)
    spec = spec.resolved(floor)
    assert spec.gamma0 is not None
    settings = EscSettings(**spec.esc)
    unknown = sorted(set(spec.planner) - {"max_lifted", "max_expansions"})
    if unknown:
        raise ValueError(f"RunSpec.planner: unknown option(s) {', '.join(unknown)}; known: max_lifted, "
                         "max_expansions")
    if spec.weights not in WEIGHTS:
        raise ValueError(f"RunSpec.weights: must be one of {', '.join(WEIGHTS)}, got {spec.weights!r}")
    cfg = sim_config(spec.robots, spec.seed, spec.rho0, spec.sim, spec.events)
    alpha_beta = plan_weights(spec.weights, floor, cfg)
    seeker = make_tuner(spec.method, spec.parameters(floor, alpha_beta["alpha"]), settings, spec.seed, spec.oracle)
    weights = {**alpha_beta, "gamma": spec.gamma0}
    sim = Simulation(floor, cfg, lambda request: plan_digout(request, CostWeights(**weights), **spec.planner))
    active = spec.policy == "esc"
    setters = {"planner_node": weights.__setitem__, "fc_sim_node": sim.set_parameter}  # the owners' setters

    def apply(states) -> None:
        for s in states:
            setters[s.node](s.name, s.applied_raw)

    if active:
        apply(seeker.states())
    end_s, dt_s = spec.hours * 3600.0, settings.dt_s
    steps = UpdateSteps(seeker, dt_s, active)  # the node's step rules (esc_tuner_node.lockstep)
    windows, updates = [], []
    wall0 = time.monotonic()
    schedule = RunSchedule(end_s, dt_s, dt_s)  # the node's sync points (fc_sim_node.schedule), one per update
    while sim.now < end_s:
        target = schedule.target()
        rows = [window_row(r) for r in sim.run_until(target)]
        windows += rows
        steps.offer(rows)
        if schedule.reached(target).sync is None:
            continue
        schedule.synced()
        while (step := steps.next()) is not None:
            if step.applies:
                apply(step.states)
            nominal = seeker.nominal_throughput
            set_ok = active and not step.hold_reason
            updates.append({
                "t": step.t, "update_index": step.index, "active": active, "throughput": step.y,
                "throughput_normalised": step.y / nominal if nominal else math.nan,
                "parameters": {s.name: {**{f: getattr(s, f) for f in PARAM_FIELDS if f != "set_ok"},
                                        "set_ok": set_ok}
                               for s in seeker.states()},
            })
            if on_update is not None:
                on_update(sim)
            if progress is not None:
                progress(step.t, end_s)
    config = dataclasses.asdict(spec)
    config.update(wall_s=time.monotonic() - wall0, warmup_s=settings.warmup_s, mode="in-process",
                  plan_weights=alpha_beta,  # alpha and beta in use (from ``weights``)
                  ranges={p.name: [p.lower, p.upper] for p in seeker.params},
                  esc_settings=dataclasses.asdict(settings),  # the law's settings, defaults resolved
                  model_version=MODEL_VERSION)
    return clean({"config": config, "windows": windows, "esc_updates": updates, "sim": sim.summary(),
                  "totals": totals(windows, settings.warmup_s)})
