"""The parameters this graph tunes out of the box: where each lives, its range,
its theta_0 and its dither frequency (the paper's, Section V-A).

The ranges here are the global defaults; a map may carry its own (the
``tuning:`` section of its YAML, docs/esc.md "Tuning ranges"), which the
harness passes in as ``ranges``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from esc_tuner_node.esc import (
    GAMMA_RANGE,
    PAPER_OMEGA_GAMMA_RAD_S,
    PAPER_OMEGA_RAD_S,
    PAPER_OMEGA_RHO_RAD_S,
    RHO_RANGE,
    TunedParameter,
)


@dataclass(frozen=True)
class Builtin:
    """Defaults of one tuned parameter. ``omega`` is its frequency when tuned
    with others; a parameter tuned alone uses the paper's single omega.

    ``initial_normalised``, when set, makes the default theta_0 that fraction
    of whatever range is in use (``initial`` is its value on the default
    range); otherwise the default theta_0 is ``initial`` in raw units.
    """

    node: str
    lower: float
    upper: float
    initial: float
    omega: float
    integer: bool = False
    initial_normalised: float | None = None

    def initial_in(self, lower: float, upper: float) -> float:
        """The default theta_0 (raw) on the range [lower, upper]."""
        if self.initial_normalised is None:
            return self.initial
        return lower + self.initial_normalised * (upper - lower)


GAMMA0_NORMALISED = 0.4
"""Default initial dig cost, normalised: the paper's protocol (8 on [0, 20])."""

_GAMMA0 = GAMMA_RANGE[0] + GAMMA0_NORMALISED * (GAMMA_RANGE[1] - GAMMA_RANGE[0])
BUILTIN = {
    "gamma": Builtin("planner_node", *GAMMA_RANGE, _GAMMA0, PAPER_OMEGA_GAMMA_RAD_S,
                     initial_normalised=GAMMA0_NORMALISED),
    "rho": Builtin("fc_sim_node", *RHO_RANGE, 2.0, PAPER_OMEGA_RHO_RAD_S),
}


def omega_for(name: str, n_tuned: int) -> float:
    """Default dither frequency of ``name`` when ``n_tuned`` parameters are tuned
    (the single-parameter omega for a name that is not built in)."""
    return BUILTIN[name].omega if n_tuned > 1 and name in BUILTIN else PAPER_OMEGA_RAD_S


def builtin_ranges(ranges: Mapping[str, Sequence[float]] = {}) -> dict[str, tuple[float, float]]:
    """[lower, upper] of every built-in parameter: from ``ranges`` where it names
    one (e.g. a map's ``Floor.tuning_ranges``), the global default otherwise.

    Raises ValueError for a name that is not built in or a pair that is not
    two numbers with lower < upper.
    """
    unknown = sorted(set(ranges) - set(BUILTIN))
    if unknown:
        raise ValueError(f"no built-in parameter {unknown[0]!r} to give a range; choose from {sorted(BUILTIN)}")
    out = {}
    for name, b in BUILTIN.items():
        pair = ranges.get(name, (b.lower, b.upper))
        if len(pair) != 2:
            raise ValueError(f"range of {name} must be [lower, upper], got {pair!r}")
        lower, upper = float(pair[0]), float(pair[1])
        if not lower < upper:
            raise ValueError(f"range of {name} needs lower < upper, got [{lower:g}, {upper:g}]")
        out[name] = (lower, upper)
    return out


def default_initial(name: str, ranges: Mapping[str, Sequence[float]] = {}) -> float:
    """The default theta_0 (raw) of built-in ``name`` on its range in ``ranges``
    (see builtin_ranges): gamma 0.4 of its range, rho 2.0."""
    return BUILTIN[name].initial_in(*builtin_ranges(ranges)[name])


def builtin_parameters(names: Sequence[str], initial: Mapping[str, float | None] = {},
                       ranges: Mapping[str, Sequence[float]] = {}) -> list[TunedParameter]:
    """TunedParameters for built-in ``names`` on ``ranges`` (see builtin_ranges:
    a map's ranges where given, the global defaults otherwise), theta_0 from
    ``initial`` where given and not None, else :func:`default_initial`.

    Raises ValueError for a name that is not built in, a bad range, or an
    initial value outside its range (the message names the range).
    """
    unknown = [n for n in names if n not in BUILTIN]
    if unknown:
        raise ValueError(f"no built-in defaults for {unknown}; choose from {sorted(BUILTIN)}")
    box = builtin_ranges(ranges)
    params = []
    for n in names:
        b, (lower, upper) = BUILTIN[n], box[n]
        theta0 = initial.get(n)
        theta0 = b.initial_in(lower, upper) if theta0 is None else float(theta0)
        if not lower <= theta0 <= upper:
            raise ValueError(f"initial {n} {theta0:g} is outside its tuning range [{lower:g}, {upper:g}]")
        params.append(TunedParameter(node=b.node, name=n, lower=lower, upper=upper, initial=theta0,
                                     omega=omega_for(n, len(names)), integer=b.integer))
    return params
