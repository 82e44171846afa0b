"""Discrete dither-based extremum-seeking control (the paper's Section IV-B/C).

Pure Python, no ROS. One :class:`ExtremumSeeker` tunes one or more parameters
to maximise a measured throughput.

Timing and pairing
------------------
Update ``k`` happens at ``t_k``. The applied value ``theta_k`` is in force over
``[t_k, t_{k+1})``; the measurement ``y_k`` paired with it is the *mean*
throughput over that same interval, so it is only available at ``t_{k+1}``.
Hence :meth:`ExtremumSeeker.update` is called at ``t_{k+1}`` and consumes
``(t_s=t_{k+1}, throughput=y_k)``. It runs one step of the law for interval
``k`` and returns the state for the *next* interval, whose raw values
(:meth:`ExtremumSeeker.applied`) must be set at once. An interval with no
valid measurement is closed with :meth:`ExtremumSeeker.hold` instead. The law uses the real
interval ``dt_k = t_{k+1} - t_k`` in its coefficients (equal to ``dt_s`` on
the nominal schedule). ``t_0`` is the ``t_start_s`` given at construction.

The law, per parameter ``i`` (all values normalised, see below)::

    theta_k    = proj(theta_hat_k + a sin(omega_i t_k))          applied
    y_hp_k     = h (y_hp_{k-1} + y_k - y_{k-1}),  h = 1/(1 + dt/tau_h)
    xi_k       = y_hp_k sin(omega_i (t_k - tau))                 demodulated
    xi_lp_k    = alpha_l xi_k + (1 - alpha_l) xi_lp_{k-1},
                 alpha_l = (dt/tau_l) / (1 + dt/tau_l)
    theta_hat_{k+1} = proj(theta_hat_k + gain xi_lp_k dt)

with ``proj`` the clip to [0, 1]; ``y_hp`` is shared by all parameters (IV-C).
Initial conditions: ``theta_hat_0 = theta_0``, ``y_hp = 0``, ``xi_lp = 0`` and
``y_{-1} = y_0`` (the first measurement initialises ``y_prev``, so the first
``y_hp`` is 0 and the first step leaves ``theta_hat`` where it is).

Warm-up: an interval that starts before ``t_start_s + warmup_s`` is warm-up.
During warm-up the parameters hold ``theta_0`` exactly (no dither: the floor
is not in steady state and the response to a dither would be meaningless) and
the measurement is discarded. The dither starts with the first interval that
begins at or after the end of warm-up, and that interval's measurement is the
law's first ``y``. The dither phase is in absolute time, ``sin(omega t)``.

Normalisation: each parameter maps ``[lower, upper]`` to [0, 1]; the dither
amplitude ``a`` is a fraction of that range (default 0.10). Throughput is
divided by a nominal level ``y_nom``: ``settings.nominal_throughput`` if set,
else the median of the first ``settings.nominal_windows`` positive
post-warm-up measurements (the paper's throughput "normalised to about 1";
``y_nom`` only sets the loop gain, as the high-pass removes the DC level, and
a median is not thrown by one odd window as a single sample is). Until
``y_nom`` is known, measurements are only collected for it (the law holds,
the dither runs, zero measurements are discarded); the law's first step is
the interval that completes the median.
With this scaling the paper's ``gain = 0.0003`` moves ``theta_hat`` by about
0.3-0.5 of the range in 8 h on a smooth map.

Integer parameters are applied rounded (half up) in raw units after
projection, clamped to the integers inside ``[lower, upper]``; the law keeps
the continuous value.

Adaptive dither (``settings.adaptive_dither``, beyond the paper): the
amplitude becomes ``a * e_i``, with an envelope ``e_i`` driven by the
gradient estimate ``g_i = 2 xi_lp_i / (a e_i)`` (about ``dJ/dtheta``):
target ``clip(|g_i| / dither_gradient_ref, dither_min_fraction, 1)``; the
envelope rises to a larger target at once and decays towards a smaller one
with time constant ``dither_tau_s``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

from esc_tuner_node.checks import clip01, dataclass_fields, finite, json_number, json_object

PAPER_OMEGA_RAD_S = 0.002
"""Dither frequency of the paper's single-parameter runs (period ~52 min)."""

_TIME_EPS_S = 1e-3


@dataclass(frozen=True)
class TunedParameter:
    """One tuned parameter: ``node``'s parameter ``name`` in [lower, upper].

    ``initial`` is theta_0 in raw units; ``omega`` the dither frequency
    (rad/s). Raises ValueError on an empty or non-finite range, an initial
    value outside it, a non-positive omega, or an integer parameter whose
    range holds no integer.
    """

    node: str
    name: str
    lower: float
    upper: float
    initial: float
    omega: float
    integer: bool = False

    def __post_init__(self) -> None:
        label = f"parameter {self.node}/{self.name}"
        lower = finite(self.lower, f"{label}: lower")
        upper = finite(self.upper, f"{label}: upper")
        if not lower < upper:
            raise ValueError(f"{label}: need lower < upper, got [{lower}, {upper}]")
        if not lower <= finite(self.initial, f"{label}: initial") <= upper:
            raise ValueError(f"{label}: initial {self.initial} outside [{lower}, {upper}]")
        if not finite(self.omega, f"{label}: omega") > 0:
            raise ValueError(f"{label}: omega must be > 0 rad/s, got {self.omega}")
        if self.integer and math.ceil(lower) > math.floor(upper):
            raise ValueError(f"{label}: integer parameter with no integer in [{lower}, {upper}]")

    def normalise(self, raw: float) -> float:
        """Raw value to [0, 1] over [lower, upper] (not clipped)."""
        return (raw - self.lower) / (self.upper - self.lower)

    def to_raw(self, normalised: float) -> float:
        """Normalised value (clipped to [0, 1]) to raw units, rounded if integer."""
        raw = self.lower + clip01(normalised) * (self.upper - self.lower)
        if not self.integer:
            return raw
        return float(min(math.floor(self.upper), max(math.ceil(self.lower), math.floor(raw + 0.5))))


MAX_NOMINAL_WINDOWS = 100
"""Most measurements the nominal throughput's median may wait for."""


@dataclass(frozen=True)
class EscSettings:
    """Settings of the law; defaults are the paper's (Section V-A).

    ``dt_s`` is the nominal update period (the caller's schedule);
    ``amplitude`` is a fraction of each parameter's range; ``gain`` is the
    integrator gain k in normalised units per second; ``phase_delay_s`` is
    the demodulation phase compensation tau. Raises ValueError on any
    non-positive period, time constant, gain or amplitude (amplitude must be
    <= 0.5), negative warm-up or delay, a non-positive nominal throughput,
    or ``nominal_windows`` (the measurements the nominal throughput is the
    median of, when not given) not an integer in [1, MAX_NOMINAL_WINDOWS].
    """

    dt_s: float = 300.0
    tau_h_s: float = 42 * 60.0
    tau_l_s: float = 24 * 60.0
    gain: float = 0.0003
    amplitude: float = 0.10
    phase_delay_s: float = 0.0
    warmup_s: float = 600.0
    nominal_throughput: float | None = None
    nominal_windows: int = 5
    adaptive_dither: bool = False
    dither_min_fraction: float = 0.2
    dither_gradient_ref: float = 0.2
    dither_tau_s: float = 3600.0

    def __post_init__(self) -> None:
        for name in ("dt_s", "tau_h_s", "tau_l_s", "gain", "amplitude",
                     "dither_gradient_ref", "dither_tau_s"):
            if not finite(getattr(self, name), f"settings.{name}") > 0:
                raise ValueError(f"settings.{name} must be > 0, got {getattr(self, name)}")
        for name in ("phase_delay_s", "warmup_s"):
            if not finite(getattr(self, name), f"settings.{name}") >= 0:
                raise ValueError(f"settings.{name} must be >= 0, got {getattr(self, name)}")
        if self.amplitude > 0.5:
            raise ValueError(f"settings.amplitude is a fraction of the range, <= 0.5, got {self.amplitude}")
        if not 0 < finite(self.dither_min_fraction, "settings.dither_min_fraction") <= 1:
            raise ValueError(f"settings.dither_min_fraction must be in (0, 1], got {self.dither_min_fraction}")
        if self.nominal_throughput is not None and not finite(
                self.nominal_throughput, "settings.nominal_throughput") > 0:
            raise ValueError(f"settings.nominal_throughput must be > 0, got {self.nominal_throughput}")
        if isinstance(self.nominal_windows, bool) or not isinstance(self.nominal_windows, int) \
                or not 1 <= self.nominal_windows <= MAX_NOMINAL_WINDOWS:
            raise ValueError(f"settings.nominal_windows must be an integer in [1, {MAX_NOMINAL_WINDOWS}], "
                             f"got {self.nominal_windows!r}")


@dataclass(frozen=True)
class ParameterState:
    """One parameter after an update (normalised unless ``_raw``).

    ``theta_hat``, ``dither``, ``amplitude``, ``applied``, ``applied_raw``
    describe the interval that starts now; ``high_passed`` (y_hp, shared),
    ``demodulated`` (xi) and ``gradient`` (xi_lp, about (a/2) dJ/dtheta) are
    the law's values for the interval just measured (0 during warm-up).
    """

    name: str
    node: str
    lower: float
    upper: float
    omega: float
    theta_hat: float
    dither: float
    amplitude: float
    applied: float
    applied_raw: float
    high_passed: float
    demodulated: float
    gradient: float


class TunerBase:
    """What every tuner shares (the ESC law here, the others in
    :mod:`esc_tuner_node.tuners`): its parameters, checked non-empty and
    unique by ``node/name`` (ValueError), its settings, the interval clock,
    warm-up, input checks and the nominal throughput (module docstring,
    "Normalisation"). Subclasses give :meth:`states` and :meth:`_learn`."""

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings, t_start_s: float) -> None:
        params = tuple(params)
        if not params:
            raise ValueError("need at least one tuned parameter")
        keys = [(p.node, p.name) for p in params]
        if len(set(keys)) != len(keys):
            raise ValueError(f"duplicate parameters in {keys}")
        self.params = params
        self.settings = settings
        self._t_start_s = finite(t_start_s, "t_start_s")
        self._t_k = self._t_start_s
        self._y_nom = settings.nominal_throughput
        self._y_samples: list[float] = []  # measurements towards y_nom's median

    @property
    def t_s(self) -> float:
        """Start time t_k of the interval now in force."""
        return self._t_k

    @property
    def nominal_throughput(self) -> float | None:
        """y_nom, or None while it is not known yet."""
        return self._y_nom

    def in_warmup(self) -> bool:
        """True while the interval now in force is warm-up (theta_0 held)."""
        return self._t_k < self._t_start_s + self.settings.warmup_s - _TIME_EPS_S

    def states(self) -> list[ParameterState]:
        raise NotImplementedError

    def applied(self) -> list[float]:
        """Raw values to set now (integer parameters rounded), in ``params`` order."""
        return [s.applied_raw for s in self.states()]

    def update(self, t_s: float, throughput: float) -> list[ParameterState]:
        """One step at ``t_s = t_{k+1}`` with ``throughput`` = mean over [t_k, t_s).

        Returns :meth:`states` for the new interval. Raises ValueError when
        ``t_s`` is not finite or not after the current t_k, ``throughput``
        is not finite or negative, or the step would overflow (a value of the
        tuner that is not finite is refused, never projected or stored). The
        state is unchanged then; the caller may :meth:`hold` the interval instead.
        """
        t_s = self._checked_time(t_s)
        y = finite(throughput, "throughput")
        if y < 0:
            raise ValueError(f"throughput must be >= 0, got {y}")
        y_nom, samples = self._y_nom, self._y_samples
        if y_nom is None and not self.in_warmup() and y > 0:
            samples = [*samples, y]
            if len(samples) == self.settings.nominal_windows:
                y_nom, samples = statistics.median(samples), []
        if not self.in_warmup() and y_nom is not None:
            self._learn(t_s - self._t_k, y / y_nom)
        self._y_nom, self._y_samples, self._t_k = y_nom, samples, t_s
        return self.states()

    def hold(self, t_s: float) -> list[ParameterState]:
        """Close the interval [t_k, t_s) without a measurement (e.g. windows missing).

        The tuner does not learn: its state keeps its values (the next
        measurement is differenced against the last measured one) and the
        dither phase moves on with time. Returns :meth:`states` for the new
        interval. Raises ValueError like :meth:`update` for a bad ``t_s``.
        """
        self._t_k = self._checked_time(t_s)
        return self.states()

    recenters: ClassVar[bool] = False
    """Whether :meth:`recenter` can move the tuner's estimate (a tuner with a
    centre point: the ESC law, SPSA)."""

    def recenter(self, name: str, raw: float) -> list[ParameterState]:
        """Restart the estimate of parameter ``name`` at ``raw`` (raw units,
        projected onto its range): a bumpless transfer from an operator's
        value. Filters and the dither phase keep their state. Returns
        :meth:`states`. Raises ValueError for a tuner that cannot
        (``recenters`` false), a name it does not tune or a value that is
        not finite."""
        if not self.recenters:
            raise ValueError(f"{type(self).__name__} has no estimate to recenter")
        names = [p.name for p in self.params]
        if name not in names:
            raise ValueError(f"{name!r} is not tuned")
        index = names.index(name)
        self._recenter(index, clip01(self.params[index].normalise(finite(raw, f"{name} value"))))
        return self.states()

    def _recenter(self, index: int, x: float) -> None:
        """Set parameter ``index``'s estimate to normalised ``x`` (in [0, 1])."""
        raise NotImplementedError

    def _learn(self, dt_s: float, y_n: float) -> None:
        """Learn from the normalised throughput ``y_n`` of the interval of
        ``dt_s`` seconds just measured: computed aside, stored only when valid
        (ValueError otherwise, the state unchanged)."""
        raise NotImplementedError

    def _checked_time(self, t_s: float) -> float:
        t_s = finite(t_s, "update time t_s")
        if not t_s > self._t_k:
            raise ValueError(f"update time t_s={t_s} must be after the interval start t_k={self._t_k}")
        return t_s

    def _nominal_state(self) -> dict[str, Any]:
        """The nominal throughput's part of a state file."""
        return {"y_nom": self._y_nom, "y_samples": list(self._y_samples)}

    def _load_nominal(self, st: dict[str, Any]) -> None:
        """Check and take :meth:`_nominal_state`'s fields of ``st`` (``y_samples``
        may be missing: a state written before the median); ValueError naming the field."""
        y_nom = None if st["y_nom"] is None else json_number(st["y_nom"], "state.y_nom")
        if y_nom is not None and not y_nom > 0:
            raise ValueError(f"state.y_nom (the nominal throughput) must be > 0, got {y_nom}")
        raw = st.get("y_samples", [])
        if not isinstance(raw, list):
            raise ValueError(f"state.y_samples must be a list of numbers, got {raw!r}")
        samples = [json_number(v, f"state.y_samples[{i}]") for i, v in enumerate(raw)]
        if any(v <= 0 for v in samples):
            raise ValueError(f"state.y_samples must be > 0 (positive measurements), got {samples}")
        if samples and (y_nom is not None or len(samples) >= self.settings.nominal_windows):
            raise ValueError(f"state.y_samples: {len(samples)} measurements, but the nominal throughput "
                             f"{'is known' if y_nom is not None else 'takes ' + str(self.settings.nominal_windows)}")
        self._y_nom, self._y_samples = y_nom, samples


class ExtremumSeeker(TunerBase):
    """The discrete ESC law for ``params`` (see the module docstring).

    Raises ValueError for no parameters, two parameters with the same
    ``node/name`` or the same omega (their demodulations would cross-talk),
    or an integer parameter whose raw dither amplitude is below 0.5 (the
    rounded value would never move, so the law would see no gradient).
    """

    def __init__(self, params: Sequence[TunedParameter], settings: EscSettings = EscSettings(),
                 t_start_s: float = 0.0) -> None:
        super().__init__(params, settings, t_start_s)
        params = self.params
        if len({p.omega for p in params}) != len(params):
            raise ValueError("tuned parameters need distinct dither frequencies omega")
        for p in params:
            if p.integer and settings.amplitude * (p.upper - p.lower) < 0.5:
                raise ValueError(f"integer parameter {p.node}/{p.name}: dither amplitude "
                                 f"{settings.amplitude * (p.upper - p.lower):g} < 0.5 never changes the rounded value")
        self._theta_hat = [p.normalise(p.initial) for p in params]
        self._xi = [0.0] * len(params)
        self._xi_lp = [0.0] * len(params)
        self._envelope = [1.0] * len(params)
        self._y_hp = 0.0
        self._y_prev: float | None = None

    def states(self) -> list[ParameterState]:
        """The state of every parameter for the interval now in force."""
        out = []
        for i, p in enumerate(self.params):
            amplitude = 0.0 if self.in_warmup() else self.settings.amplitude * self._envelope[i]
            dither = amplitude * math.sin(p.omega * self._t_k)
            applied = clip01(self._theta_hat[i] + dither)
            out.append(ParameterState(
                name=p.name, node=p.node, lower=p.lower, upper=p.upper, omega=p.omega,
                theta_hat=self._theta_hat[i], dither=dither, amplitude=amplitude,
                applied=applied, applied_raw=p.to_raw(applied), high_passed=self._y_hp,
                demodulated=self._xi[i], gradient=self._xi_lp[i]))
        return out

    def _learn(self, dt_s: float, y_n: float) -> None:
        """One step of the law on normalised ``y_n``: computed aside, stored only when every value is finite."""
        s = self.settings
        y_prev = y_n if self._y_prev is None else self._y_prev
        y_hp = self._high_pass(y_n, y_prev, 1.0 / (1.0 + dt_s / s.tau_h_s))
        alpha_l = (dt_s / s.tau_l_s) / (1.0 + dt_s / s.tau_l_s)
        beta = dt_s / (s.dither_tau_s + dt_s)
        xi, xi_lp, steps, envelope = [], [], [], list(self._envelope)
        for i, p in enumerate(self.params):
            xi.append(y_hp * self._demodulator(p, self._t_k))
            xi_lp.append(alpha_l * xi[i] + (1.0 - alpha_l) * self._xi_lp[i])
            steps.append(self._theta_hat[i] + s.gain * xi_lp[i] * dt_s)
            if s.adaptive_dither:
                gradient = 2.0 * xi_lp[i] / (s.amplitude * envelope[i])
                target = min(1.0, max(s.dither_min_fraction, abs(gradient) / s.dither_gradient_ref))
                e = envelope[i]
                envelope[i] = target if target > e else e + beta * (target - e)
        if not all(math.isfinite(v) for v in (y_n, y_hp, *xi, *xi_lp, *steps, *envelope)):
            raise ValueError(f"law step at t={self._t_k:g} s overflows (normalised throughput {y_n:g}, "
                             f"high-passed {y_hp:g}, low-passed {xi_lp})")
        self._y_hp, self._y_prev = y_hp, y_n
        self._xi, self._xi_lp, self._envelope = xi, xi_lp, envelope
        self._theta_hat = [clip01(step) for step in steps]

    recenters = True

    def _recenter(self, index: int, x: float) -> None:
        self._theta_hat[index] = x

    def _high_pass(self, y_n: float, y_prev: float, h: float) -> float:
        """Backward-Euler high-pass of the normalised throughput."""
        return h * (self._y_hp + y_n - y_prev)

    def _demodulator(self, p: TunedParameter, t_k_s: float) -> float:
        """Demodulation signal for the interval that started at ``t_k_s``."""
        return math.sin(p.omega * (t_k_s - self.settings.phase_delay_s))

    def to_dict(self) -> dict[str, Any]:
        """Full JSON-able state; :meth:`from_dict` resumes it exactly."""
        return {
            "version": 1,
            "params": [asdict(p) for p in self.params],
            "settings": asdict(self.settings),
            "state": {
                "t_start_s": self._t_start_s, "t_k_s": self._t_k,
                "theta_hat": list(self._theta_hat), "xi": list(self._xi),
                "xi_lp": list(self._xi_lp), "envelope": list(self._envelope),
                "y_hp": self._y_hp, "y_prev": self._y_prev, **self._nominal_state(),
            },
        }

    @classmethod
    def from_dict(cls, d: object, names: Sequence[str] | None = None) -> ExtremumSeeker:
        """Rebuild from :meth:`to_dict`; ``names``, when given, are the parameter
        names the caller tunes, in order, and the state must be for those.

        Every field is checked before anything is built: the same keys as
        :meth:`to_dict` writes (fields with a default may be missing), JSON
        types (a number is never a bool), finite numbers, the parameters' and
        settings' own checks, vectors with one value per parameter, theta_hat
        in [0, 1] (normalised), the dither envelope in (0, 1], ``y_nom`` > 0
        and ``y_prev`` >= 0 (or null, ``y_prev`` only with ``y_nom``), and
        ``t_k_s`` not before ``t_start_s``. Raises ValueError ("malformed ESC
        state: <field>: ...") naming the first field that fails.
        """
        try:
            return cls._restored(d, names)
        except ValueError as err:
            raise ValueError(f"malformed ESC state: {err}") from None

    @classmethod
    def _restored(cls, d: object, names: Sequence[str] | None) -> ExtremumSeeker:
        d = json_object(d, "", {"version", "params", "settings", "state"})
        if d["version"] != 1:
            raise ValueError(f"version: unsupported ESC state version {d['version']!r}")
        if not isinstance(d["params"], list):
            raise ValueError(f"params must be a list, got {d['params']!r}")
        params = []
        for i, raw in enumerate(d["params"]):
            kwargs = dataclass_fields(TunedParameter, raw, f"params[{i}]")
            try:
                params.append(TunedParameter(**kwargs))
            except ValueError as err:
                raise ValueError(f"params[{i}]: {err}") from None
        if names is not None and [p.name for p in params] != list(names):
            raise ValueError(f"params: the state tunes {[p.name for p in params]}, not {list(names)}")
        settings = EscSettings(**dataclass_fields(EscSettings, d["settings"], "settings"))
        st = json_object(d["state"], "state", _STATE_KEYS, {"y_samples"})
        t_start_s, t_k_s = json_number(st["t_start_s"], "state.t_start_s"), json_number(st["t_k_s"], "state.t_k_s")
        if t_k_s < t_start_s:
            raise ValueError(f"state.t_k_s {t_k_s} is before state.t_start_s {t_start_s}")
        n = len(params)
        vectors = {}
        for key in ("theta_hat", "xi", "xi_lp", "envelope"):
            if not isinstance(st[key], list) or len(st[key]) != n:
                raise ValueError(f"state.{key} must be a list of {n} numbers, one per parameter, got {st[key]!r}")
            vectors[key] = [json_number(v, f"state.{key}[{i}]") for i, v in enumerate(st[key])]
        for i, v in enumerate(vectors["theta_hat"]):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"state.theta_hat[{i}] must be in [0, 1] (normalised), got {v}")
        for i, v in enumerate(vectors["envelope"]):
            if not 0.0 < v <= 1.0:
                raise ValueError(f"state.envelope[{i}] must be in (0, 1], got {v}")
        y_hp = json_number(st["y_hp"], "state.y_hp")
        y_prev = None if st["y_prev"] is None else json_number(st["y_prev"], "state.y_prev")
        seeker = cls(params, settings, t_start_s)
        seeker._load_nominal(st)
        if y_prev is not None and (y_prev < 0 or seeker._y_nom is None):
            raise ValueError(f"state.y_prev must be >= 0 and come with state.y_nom, "
                             f"got {y_prev} with {seeker._y_nom}")
        seeker._t_k = t_k_s
        seeker._theta_hat, seeker._xi = vectors["theta_hat"], vectors["xi"]
        seeker._xi_lp, seeker._envelope = vectors["xi_lp"], vectors["envelope"]
        seeker._y_hp, seeker._y_prev = y_hp, y_prev
        return seeker


_STATE_KEYS = {"t_start_s", "t_k_s", "theta_hat", "xi", "xi_lp", "envelope", "y_hp", "y_prev", "y_nom", "y_samples"}


Plant = Callable[[float, list[float]], float]
"""``plant(t_k_s, applied_raw) -> mean throughput over [t_k, t_k + dt)``."""


def simulate(seeker: ExtremumSeeker, plant: Plant, t_end_s: float) -> list[list[ParameterState]]:
    """Drive ``seeker`` against ``plant`` on its nominal schedule until ``t_end_s``.

    Returns the states returned by every update. Used by the validation tests
    and the benchmark; ``plant`` may keep its own state (e.g. a dead time).
    """
    dt_s = seeker.settings.dt_s
    t0_s = seeker.t_s
    n = int(math.floor((t_end_s - t0_s) / dt_s + 1e-9))
    trace = []
    for k in range(1, n + 1):
        y = plant(seeker.t_s, seeker.applied())
        trace.append(seeker.update(t0_s + k * dt_s, y))
    return trace
