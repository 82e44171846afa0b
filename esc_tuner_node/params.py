"""The tuner node's ROS parameters: the law's settings, the run's, and each
tuned parameter's (``<name>.node``, ``.lower``, ...), with their defaults from
the registry of tunables (fc_tunables), and what the node builds from them.
"""

from __future__ import annotations

from rclpy.node import Node

from esc_tuner_node.esc import MAX_NOMINAL_WINDOWS, EscSettings, TunedParameter
from esc_tuner_node.operators import OVERRIDE_POLICIES
from esc_tuner_node.tuned import DEFAULT_TUNED, omega_for
from esc_tuner_node.tuners import METHODS, Tuner, make_tuner
from fc_ros.params import ParamSpec, declare, values
from fc_tunables import TUNABLES

PARAMS = (
    ParamSpec("active", True, "Set the parameters (false: the fixed policy, measuring only)", read_only=True),
    ParamSpec("method", "esc", f"Tuner: {', '.join(METHODS)} (docs/esc.md)", read_only=True),
    ParamSpec("seed", 1, "Seed of the randomised tuners (spsa, bo)", 0, 2**31 - 1, read_only=True),
    ParamSpec("tuned", list(DEFAULT_TUNED), "Names of the tuned parameters", read_only=True),
    ParamSpec("dt_s", 300.0, "Update period (sim seconds)", 1.0, 86_400.0, read_only=True),
    ParamSpec("tau_h_s", 2520.0, "High-pass time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("tau_l_s", 1440.0, "Low-pass time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("gain", 0.0003, "Integrator gain k (normalised units per second)", 1e-9, 1.0, read_only=True),
    ParamSpec("amplitude", 0.10, "Dither amplitude as a fraction of each range", 1e-4, 0.5, read_only=True),
    ParamSpec("phase_delay_s", 0.0, "Demodulation phase compensation tau (s)", 0.0, 86_400.0, read_only=True),
    ParamSpec("warmup_s", 600.0, "Sim seconds excluded at the start", 0.0, 86_400.0, read_only=True),
    ParamSpec("nominal_throughput", 0.0, "Throughput scale (per hour); 0: the median of the first "
              "nominal_windows measurements after warm-up", 0.0, 1e9, read_only=True),
    ParamSpec("nominal_windows", 5, "Windows after warm-up whose median is the nominal throughput (when that is 0)",
              1, MAX_NOMINAL_WINDOWS, read_only=True),
    ParamSpec("adaptive_dither", False, "Shrink the dither as the gradient estimate settles", read_only=True),
    ParamSpec("dither_min_fraction", 0.2, "Adaptive dither: smallest amplitude, as a fraction of amplitude",
              0.01, 1.0, read_only=True),
    ParamSpec("dither_gradient_ref", 0.2, "Adaptive dither: gradient magnitude that keeps the full amplitude",
              1e-6, 1e3, read_only=True),
    ParamSpec("dither_tau_s", 3600.0, "Adaptive dither: decay time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("run_id", "", "Run id stamped on /esc/state; /throughput of another run id is ignored "
              "('': stamps none, takes any)", read_only=True),
    ParamSpec("state_file", "", "JSON file to save the tuner's state to and resume from", read_only=True),
    ParamSpec("pick_capacity", 0.0, "Stations' pick capacity (per hour): windows with more than twice it are "
              "refused; 0 = no check", 0.0, 1e9, read_only=True),
    ParamSpec("manual_override", "hold", "When someone else sets a tuned parameter: hold (set nothing until "
              "~/resume), recenter (restart theta_hat at their value) or ignore (the next update overwrites it)",
              read_only=True, choices=OVERRIDE_POLICIES),
    ParamSpec("set_timeout_s", 10.0, "Wall seconds to wait for a set_parameters answer", 0.1, 3600.0),
    ParamSpec("wait_for_subscribers", 0, "A resumed tuner publishes its saved states again once /esc/state has "
              "this many subscribers (a respawned recorder among them), or after wait_for_subscribers_s", 0, 100,
              read_only=True),
    ParamSpec("wait_for_subscribers_s", 10.0, "Longest wait (wall seconds) of a resumed tuner for its "
              "wait_for_subscribers", 0.0, 3600.0, read_only=True),
)


def tuned_specs(name: str, n_tuned: int, bounds: tuple[float, float] | None = None) -> tuple[ParamSpec, ...]:
    """Per-parameter settings, defaulting to the registry's for a tunable
    (fc_tunables; another name must be given its node and range). ``bounds``:
    the ``lower``/``upper`` in use, on which a tunable's default theta_0 is
    placed (gamma: 0.4 of the range), so a range set at start-up without an
    ``initial`` starts inside it."""
    t = TUNABLES.get(name)
    node, (lower, upper), integer = (t.owner, t.tuning, t.integer) if t else ("", (0.0, 1.0), False)
    initial = t.initial_in(*(bounds or (lower, upper))) if t else 0.0
    where = "" if t is None or t.initial_fraction is None else f" (default: {t.initial_fraction:g} of [lower, upper])"
    omega = omega_for(name, n_tuned)
    return (
        ParamSpec(f"{name}.node", node, f"Node that owns {name}", read_only=True),
        ParamSpec(f"{name}.lower", lower, f"Lower bound of {name}", read_only=True),
        ParamSpec(f"{name}.upper", upper, f"Upper bound of {name}", read_only=True),
        ParamSpec(f"{name}.initial", initial, f"theta_0 of {name}, raw units{where}", read_only=True),
        ParamSpec(f"{name}.omega", omega, f"Dither frequency of {name} (rad/s)", 1e-7, 10.0, read_only=True),
        ParamSpec(f"{name}.integer", integer, f"Apply {name} rounded to an integer", read_only=True),
        ParamSpec(f"{name}.oracle", 0.0, f"Value of {name} the oracle method holds, raw units (required with it)",
                  read_only=True),
    )


def declare_all(node: Node) -> tuple[dict, dict]:
    """Declare :data:`PARAMS` and every tuned parameter's settings on ``node``
    (its bounds first, so that a default theta_0 is placed on the range given
    at start-up); return the values of both. ValueError for an unknown ``method``."""
    declare(node, PARAMS)
    p = values(node, PARAMS)
    if p["method"] not in METHODS:
        raise ValueError(f"unknown method {p['method']!r}; choose from {', '.join(METHODS)}")
    specs: list[ParamSpec] = []
    for name in p["tuned"]:
        bounds = [s for s in tuned_specs(name, len(p["tuned"])) if s.name.endswith((".lower", ".upper"))]
        declare(node, bounds)
        got = values(node, bounds)
        rest = [s for s in tuned_specs(name, len(p["tuned"]), (got[f"{name}.lower"], got[f"{name}.upper"]))
                if s not in bounds]
        declare(node, rest)
        specs += bounds + rest
    return p, values(node, specs)


def law_settings(p: dict) -> EscSettings:
    """The law's settings from the node's parameters ``p``."""
    return EscSettings(
        dt_s=p["dt_s"], tau_h_s=p["tau_h_s"], tau_l_s=p["tau_l_s"], gain=p["gain"], amplitude=p["amplitude"],
        phase_delay_s=p["phase_delay_s"], warmup_s=p["warmup_s"],
        nominal_throughput=p["nominal_throughput"] or None, nominal_windows=p["nominal_windows"],
        adaptive_dither=p["adaptive_dither"], dither_min_fraction=p["dither_min_fraction"],
        dither_gradient_ref=p["dither_gradient_ref"], dither_tau_s=p["dither_tau_s"])


def new_tuner(p: dict, per_param: dict, given: set[str]) -> Tuner:
    """The tuner of ``method`` for the node's parameters ``p``, at theta_0;
    ``given``: the names set at start-up (an ``<name>.oracle`` counts only
    when given: no default is valid). ValueError as :func:`make_tuner` raises it."""
    oracle = {name: per_param[f"{name}.oracle"] for name in p["tuned"] if f"{name}.oracle" in given}
    return make_tuner(p["method"], tuned_parameters(p, per_param), law_settings(p), p["seed"], oracle)


def tuned_parameters(p: dict, per_param: dict) -> list[TunedParameter]:
    """The tuned parameters from their settings; ValueError for one without a node."""
    params = []
    for name in p["tuned"]:
        if not per_param[f"{name}.node"]:
            raise ValueError(f"tuned parameter {name!r} needs {name}.node")
        params.append(TunedParameter(
            node=per_param[f"{name}.node"], name=name, lower=per_param[f"{name}.lower"],
            upper=per_param[f"{name}.upper"], initial=per_param[f"{name}.initial"],
            omega=per_param[f"{name}.omega"], integer=per_param[f"{name}.integer"]))
    return params
