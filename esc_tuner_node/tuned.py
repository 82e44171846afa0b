"""The tunable parameters (fc_tunables) as the tuner uses them: their
ranges, theta_0 and dither frequencies as :class:`TunedParameter`.

The ranges there are the global defaults; a map may carry its own (the
``tuning:`` section of its YAML, docs/esc.md "Tuning ranges"), which the
harness passes in as ``ranges``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from esc_tuner_node.esc import PAPER_OMEGA_RAD_S, TunedParameter
from fc_tunables import TUNABLES

DEFAULT_TUNED = ("gamma", "rho")
"""The parameters tuned when none are named: the paper's two."""


def omega_for(name: str, n_tuned: int) -> float:
    """Default dither frequency of ``name`` when ``n_tuned`` parameters are tuned
    (the single-parameter omega for a name that is not a tunable)."""
    return TUNABLES[name].omega if n_tuned > 1 and name in TUNABLES else PAPER_OMEGA_RAD_S


def builtin_ranges(ranges: Mapping[str, Sequence[float]] = {}) -> dict[str, tuple[float, float]]:
    """[lower, upper] of every tunable: from ``ranges`` where it names one
    (e.g. a map's ``Floor.tuning_ranges``), the registry's default otherwise.

    Raises ValueError for a name that is not a tunable, a pair that is not
    two numbers with lower < upper, or a range beyond what the owner accepts.
    """
    unknown = sorted(set(ranges) - set(TUNABLES))
    if unknown:
        raise ValueError(f"no tunable parameter {unknown[0]!r} to give a range; choose from {sorted(TUNABLES)}")
    out = {}
    for name, t in TUNABLES.items():
        pair = ranges.get(name, t.tuning)
        if len(pair) != 2:
            raise ValueError(f"range of {name} must be [lower, upper], got {pair!r}")
        lower, upper = float(pair[0]), float(pair[1])
        if not lower < upper:
            raise ValueError(f"range of {name} needs lower < upper, got [{lower:g}, {upper:g}]")
        if not t.accepted[0] <= lower < upper <= t.accepted[1]:
            raise ValueError(f"range of {name} [{lower:g}, {upper:g}] goes beyond what {t.owner} accepts, "
                             f"[{t.accepted[0]:g}, {t.accepted[1]:g}]")
        out[name] = (lower, upper)
    return out


def default_initial(name: str, ranges: Mapping[str, Sequence[float]] = {}) -> float:
    """The default theta_0 (raw) of tunable ``name`` on its range in ``ranges``
    (see builtin_ranges): gamma 0.4 of its range, rho 2.0, alpha 1.0."""
    return TUNABLES[name].initial_in(*builtin_ranges(ranges)[name])


def builtin_parameters(names: Sequence[str], initial: Mapping[str, float | None] = {},
                       ranges: Mapping[str, Sequence[float]] = {}) -> list[TunedParameter]:
    """TunedParameters for tunable ``names`` on ``ranges`` (see builtin_ranges:
    a map's ranges where given, the registry's otherwise), theta_0 from
    ``initial`` where given and not None, else :func:`default_initial`.

    Raises ValueError for a name that is not a tunable, a bad range, or an
    initial value outside its range (the message names the range).
    """
    unknown = [n for n in names if n not in TUNABLES]
    if unknown:
        raise ValueError(f"no tunable parameter {unknown}; choose from {sorted(TUNABLES)}")
    box = builtin_ranges(ranges)
    params = []
    for n in names:
        t, (lower, upper) = TUNABLES[n], box[n]
        theta0 = initial.get(n)
        theta0 = t.initial_in(lower, upper) if theta0 is None else float(theta0)
        if not lower <= theta0 <= upper:
            raise ValueError(f"initial {n} {theta0:g} is outside its tuning range [{lower:g}, {upper:g}]")
        params.append(TunedParameter(node=t.owner, name=n, lower=lower, upper=upper, initial=theta0,
                                     omega=omega_for(n, len(names)), integer=t.integer))
    return params
