"""The tuners behind one interface, and the factory that picks one by name. Pure Python, no ROS.

Every tuner (:class:`Tuner`) follows the pairing of :mod:`esc_tuner_node.esc`:
:meth:`Tuner.update` is called at ``t_{k+1}`` with the mean throughput of the
interval ``[t_k, t_{k+1})`` just measured and returns the states for the next
interval, whose ``applied_raw`` values are set at once; :meth:`Tuner.hold`
closes an interval with no valid measurement (no step, the tuner's state
unchanged, so the same values are applied again). All of them work on the
normalised parameters (``[lower, upper]`` mapped to [0, 1]), project every
value they apply onto [0, 1], apply integer parameters rounded
(:meth:`TunedParameter.to_raw`), hold ``theta_0`` through the warm-up
(``settings.warmup_s``, measurements discarded), normalise throughput by
``settings.nominal_throughput`` or else the median of the first
``settings.nominal_windows`` positive post-warm-up measurements, and refuse
a NaN, infinite or negative throughput (ValueError, state unchanged). Their state round-trips through JSON
(:meth:`Tuner.to_dict`, :func:`tuner_from_dict`) and resumes exactly.

Methods (:data:`METHODS`; docs/esc.md "Other tuners" gives their constants):
``esc`` the dither law (:class:`esc_tuner_node.esc.ExtremumSeeker`, the
default), ``spsa`` (:mod:`esc_tuner_node.spsa`), ``bo`` (:mod:`esc_tuner_node.bo`),
``bandit`` (:mod:`esc_tuner_node.bandit`), ``fixed`` (theta_0, never moves)
and ``oracle`` (fixed at given values: the regret reference).
"""

from __future__ import annotations

import importlib
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import asdict, replace
from typing import Any, ClassVar, Protocol

from esc_tuner_node.checks import clip01, dataclass_fields, finite, json_number, json_object
from esc_tuner_node.esc import EscSettings, ExtremumSeeker, ParameterState, TunedParameter, TunerBase

DEFAULT_SETTINGS = EscSettings()
"""The paper's settings (the law's defaults), shared by every tuner."""


class Tuner(Protocol):
    """What the node and the in-process harness drive (see the module docstring)."""

    params: tuple[TunedParameter, ...]

    @property
    def t_s(self) -> float:
        """Start time t_k of the interval now in force."""
        ...

    @property
    def nominal_throughput(self) -> float | None:
        """y_nom, or None while it is not known yet."""
        ...

    def states(self) -> list[ParameterState]:
        """The state of every parameter for the interval now in force."""
        ...

    def update(self, t_s: float, throughput: float) -> list[ParameterState]:
        """One step at ``t_s`` with the mean throughput of [t_k, t_s); ValueError on bad input."""
        ...

    def hold(self, t_s: float) -> list[ParameterState]:
        """Close [t_k, t_s) without a measurement; the state does not change."""
        ...

    @property
    def recenters(self) -> bool:
        """Whether :meth:`recenter` can move the estimate."""
        ...

    def recenter(self, name: str, raw: float) -> list[ParameterState]:
        """Restart the estimate of ``name`` at ``raw`` (a tuner with ``recenters``); ValueError otherwise."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Full JSON-able state."""
        ...


class StepTuner(TunerBase, ABC):
    """What the tuners other than ``esc`` share: timing, warm-up, normalisation,
    input checks, the states they report and the JSON frame of their state.

    A subclass proposes the point to apply (:meth:`_point`, normalised, in
    [0, 1]) and its current estimate of the best point (:meth:`_estimate`),
    learns from one normalised measurement of the point it proposed
    (:meth:`_observe`: computed aside, stored only when valid, ValueError
    otherwise) and writes and checks its own part of the state
    (:meth:`_state`, :meth:`_load`). ``seed`` makes any randomness
    reproducible; it is part of the state. Raises ValueError for no
    parameters or two with the same ``node/name``.
    """

    method: ClassVar[str]

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings = DEFAULT_SETTINGS,
                 t_start_s: float = 0.0, seed: int = 0) -> None:
        super().__init__(params, settings, t_start_s)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.seed = seed
        self._theta0 = [p.normalise(p.initial) for p in self.params]

    def states(self) -> list[ParameterState]:
        warm = self.in_warmup()
        point = self._theta0 if warm else [clip01(x) for x in self._point()]
        estimate = self._theta0 if warm else self._estimate()
        gradient = [0.0] * len(self.params) if warm else self._gradient()
        return [ParameterState(
            name=p.name, node=p.node, lower=p.lower, upper=p.upper, omega=p.omega, theta_hat=estimate[i],
            dither=point[i] - estimate[i], amplitude=0.0 if warm else self._amplitude(), applied=point[i],
            applied_raw=p.to_raw(point[i]), high_passed=0.0, demodulated=0.0, gradient=gradient[i])
            for i, p in enumerate(self.params)]

    @abstractmethod
    def _point(self) -> list[float]:
        """The normalised point to apply over the interval now in force (after warm-up)."""

    def _estimate(self) -> list[float]:
        """The current estimate of the best point (reported as ``theta_hat``)."""
        return self._point()

    def _gradient(self) -> list[float]:
        """The last gradient estimate, where the method has one (reported as ``gradient``)."""
        return [0.0] * len(self.params)

    def _amplitude(self) -> float:
        """The probing distance now in force (reported as ``amplitude``)."""
        return 0.0

    def _learn(self, dt_s: float, y_n: float) -> None:
        self._observe(finite(y_n, "normalised throughput"))

    @abstractmethod
    def _observe(self, y_n: float) -> None:
        """Learn from the normalised throughput ``y_n`` measured at :meth:`_point`."""

    @abstractmethod
    def _state(self) -> dict[str, Any]:
        """The method's own part of :meth:`to_dict`'s ``state`` (JSON-able)."""

    @abstractmethod
    def _load(self, state: dict[str, Any]) -> None:
        """Check and take the method's part of ``state`` (it has :meth:`_state`'s keys); ValueError naming the field."""

    def to_dict(self) -> dict[str, Any]:
        """Full JSON-able state; :func:`tuner_from_dict` resumes it exactly."""
        return {
            "version": 1, "method": self.method, "seed": self.seed,
            "params": [asdict(p) for p in self.params],
            "settings": asdict(self.settings),
            "state": {"t_start_s": self._t_start_s, "t_k_s": self._t_k, **self._nominal_state(), **self._state()},
        }

    @classmethod
    def from_dict(cls, d: object, names: Sequence[str] | None = None) -> StepTuner:
        """Rebuild from :meth:`to_dict` (``names``: the parameters the caller tunes,
        in order). Every field is checked first, as :meth:`ExtremumSeeker.from_dict`
        does; raises ValueError ("malformed <method> state: <field>: ...")."""
        try:
            return cls._restored(d, names)
        except ValueError as err:
            raise ValueError(f"malformed {cls.method} state: {err}") from None

    @classmethod
    def _restored(cls, d: object, names: Sequence[str] | None) -> StepTuner:
        d = json_object(d, "", {"version", "method", "seed", "params", "settings", "state"})
        if d["version"] != 1:
            raise ValueError(f"version: unsupported state version {d['version']!r}")
        if d["method"] != cls.method:
            raise ValueError(f"method: the state is for {d['method']!r}, not {cls.method!r}")
        params = _parameters(d["params"], names)
        settings = EscSettings(**dataclass_fields(EscSettings, d["settings"], "settings"))
        tuner = cls(params, settings, 0.0, d["seed"])
        st = json_object(d["state"], "state", {"t_start_s", "t_k_s", *tuner._nominal_state(), *tuner._state()},
                     {"y_samples"})
        t_start_s, t_k_s = json_number(st["t_start_s"], "state.t_start_s"), json_number(st["t_k_s"], "state.t_k_s")
        if t_k_s < t_start_s:
            raise ValueError(f"state.t_k_s {t_k_s} is before state.t_start_s {t_start_s}")
        tuner._load_nominal(st)
        tuner._load(st)
        tuner._t_start_s, tuner._t_k = t_start_s, t_k_s
        return tuner


def _parameters(raw: object, names: Sequence[str] | None) -> list[TunedParameter]:
    """The ``params`` list of a state, each checked; the names must be ``names`` when given."""
    if not isinstance(raw, list):
        raise ValueError(f"params must be a list, got {raw!r}")
    params = []
    for i, item in enumerate(raw):
        try:
            params.append(TunedParameter(**dataclass_fields(TunedParameter, item, f"params[{i}]")))
        except ValueError as err:
            raise ValueError(f"params[{i}]: {err}") from None
    if names is not None and [p.name for p in params] != list(names):
        raise ValueError(f"params: the state tunes {[p.name for p in params]}, not {list(names)}")
    return params


def vector(raw: object, where: str, n: int, lower: float = -math.inf, upper: float = math.inf) -> list[float]:
    """A state field that is a list of ``n`` finite numbers in [lower, upper]."""
    if not isinstance(raw, list) or len(raw) != n:
        raise ValueError(f"{where} must be a list of {n} numbers, got {raw!r}")
    out = [json_number(v, f"{where}[{i}]") for i, v in enumerate(raw)]
    for i, v in enumerate(out):
        if not lower <= v <= upper:
            raise ValueError(f"{where}[{i}] must be in [{lower:g}, {upper:g}], got {v}")
    return out


def count(raw: object, where: str) -> int:
    """A state field that is an integer >= 0 (not a bool)."""
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 0:
        raise ValueError(f"{where} must be an integer >= 0, got {raw!r}")
    return raw


class FixedTuner(StepTuner):
    """Applies theta_0 and never moves: today's passive policy, but setting the values."""

    method = "fixed"

    def _point(self) -> list[float]:
        return self._theta0

    def _observe(self, y_n: float) -> None:
        """Nothing to learn."""

    def _state(self) -> dict[str, Any]:
        return {}

    def _load(self, state: dict[str, Any]) -> None:
        """Nothing to take."""


class OracleTuner(FixedTuner):
    """Fixed at given values (the regret reference): built by :func:`make_tuner`
    with each parameter's ``initial`` replaced by its oracle value."""

    method = "oracle"


def _method_class(method: str) -> Any:
    """The class of ``method`` (already checked), importing only its module (bo's loads Optuna)."""
    if method in ("spsa", "bo", "bandit"):
        module = importlib.import_module(f"esc_tuner_node.{method}")
        return getattr(module, f"{method.capitalize()}Tuner")
    return {"esc": ExtremumSeeker, "fixed": FixedTuner, "oracle": OracleTuner}[method]


METHODS = ("esc", "spsa", "bo", "bandit", "fixed", "oracle")
"""The tuners :func:`make_tuner` builds; ``esc`` is the default."""


def _checked_method(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"unknown tuning method {method!r}; choose from {', '.join(METHODS)}")
    return method


def make_tuner(method: str, params: Sequence[TunedParameter], settings: EscSettings = DEFAULT_SETTINGS,
               seed: int = 0, oracle: Mapping[str, float] | None = None) -> Tuner:
    """The tuner ``method`` for ``params`` (t_start 0).

    ``seed`` seeds the randomised methods (spsa, bo); ``oracle`` gives the
    oracle method its values, raw units by parameter name, one for every
    parameter and inside its range. Raises ValueError naming the valid
    methods for an unknown one, for oracle values missing, for an unknown
    name or a value outside the range, and as the method's constructor does.
    """
    cls = _method_class(_checked_method(method))
    if method == "esc":
        return ExtremumSeeker(params, settings)
    if method == "oracle":
        values = dict(oracle or {})
        missing = [p.name for p in params if p.name not in values]
        if missing:
            raise ValueError(f"method oracle needs a value for every tuned parameter; missing {', '.join(missing)}")
        unknown = sorted(set(values) - {p.name for p in params})
        if unknown:
            raise ValueError(f"oracle value for {unknown[0]!r}, which is not tuned")
        try:
            params = [replace(p, initial=float(values[p.name])) for p in params]
        except ValueError as err:
            raise ValueError(f"oracle: {err}") from None
    tuner: Tuner = cls(params, settings, 0.0, seed)
    return tuner


def tuner_from_dict(d: object, method: str, names: Sequence[str] | None = None) -> Tuner:
    """Resume a state written by ``method``'s ``to_dict`` (``names``: the
    parameters the caller tunes). An ``esc`` state has no ``method`` field (the
    format predates the others). Raises ValueError for an unknown method, a
    state written by another method, or a malformed state."""
    cls = _method_class(_checked_method(method))
    written = d.get("method", "esc") if isinstance(d, dict) else method
    if written != method:
        raise ValueError(f"the state was written by method {written!r}, not {method!r}")
    tuner: Tuner = cls.from_dict(d, names)
    return tuner
