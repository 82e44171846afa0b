"""Closed-loop validation of the ESC law on analytic plants (no ROS).

Settings are the paper's (dt 5 min, tau_h 42 min, tau_l 24 min, a = 10 %,
k = 3e-4, omega 0.002 rad/s) on normalised units. On the map
J = 1 - (theta - 0.6)^2 the averaged loop has a time constant of about
1 / (k a c) = 9 h, so the horizon is 72 h (864 steps): theta_hat is within
1e-3 of the optimum then, the tolerance is 0.02. Each check is also run on
a broken variant (wrong-sign demodulation, no high-pass) that must fail it.
"""

import math
import random

import pytest

from esc_tuner_node.esc import EscSettings, ExtremumSeeker, TunedParameter, simulate

OPT = 0.6
TOL = 0.02
HORIZON_S = 72 * 3600.0
TAIL = 96          # the last 8 h of updates


def quadratic(opt=OPT, noise=0.0, seed=0):
    rng = random.Random(seed)
    return lambda t_s, th: 1.0 - (th[0] - opt) ** 2 + rng.uniform(-noise, noise)


def dead_time(delay_s, dt_s=300.0, opt=OPT):
    """Mean over [t_k, t_k + dt) of J(theta(t - delay)): a mix of theta_{k-1} and theta_k."""
    last = []

    def plant(t_s, th):
        j = 1.0 - (th[0] - opt) ** 2
        j_prev = last[0] if last else j
        last[:] = [j]
        return (delay_s / dt_s) * j_prev + (1 - delay_s / dt_s) * j
    return plant


class WrongSign(ExtremumSeeker):
    def _demodulator(self, p, t_k_s):
        return -super()._demodulator(p, t_k_s)


class Unfiltered(ExtremumSeeker):
    def _high_pass(self, y_n, y_prev, h):
        return y_n


class PhaseAdvanced(ExtremumSeeker):
    """Compensates the wrong way: sin(omega (t_k + tau))."""

    def _demodulator(self, p, t_k_s):
        return math.sin(p.omega * (t_k_s + self.settings.phase_delay_s))


def run(start, plant, cls=ExtremumSeeker, horizon_s=HORIZON_S, **settings):
    param = TunedParameter("planner_node", "gamma", 0.0, 1.0, start, 0.002)
    return simulate(cls([param], EscSettings(**settings)), plant, horizon_s)


def tail_error(trace, opt=OPT, i=0):
    """Worst |theta_hat - opt| over the last 8 h."""
    return max(abs(states[i].theta_hat - opt) for states in trace[-TAIL:])


@pytest.mark.parametrize("start", [0.1, 0.95])
def test_converges_to_the_optimum_from_both_sides(start):
    trace = run(start, quadratic())
    assert tail_error(trace) < TOL
    assert abs(trace[-1][0].theta_hat - OPT) < 2e-3


@pytest.mark.parametrize("cls", [WrongSign, Unfiltered])
@pytest.mark.parametrize("start", [0.1, 0.95])
def test_broken_variants_fail_the_convergence_check(cls, start):
    assert tail_error(run(start, quadratic(), cls)) > TOL


@pytest.mark.parametrize("start", [0.1, 0.95])
def test_phase_compensation_does_at_least_as_well_under_dead_time(start):
    horizon_s = 24 * 3600.0                  # still converging: differences show
    none = abs(run(start, dead_time(240.0), horizon_s=horizon_s)[-1][0].theta_hat - OPT)
    comp = abs(run(start, dead_time(240.0), horizon_s=horizon_s, phase_delay_s=240.0)[-1][0].theta_hat - OPT)
    wrong = abs(run(start, dead_time(240.0), PhaseAdvanced, horizon_s=horizon_s,
                    phase_delay_s=240.0)[-1][0].theta_hat - OPT)
    assert comp <= none < wrong
    assert tail_error(run(start, dead_time(240.0), phase_delay_s=240.0)) < TOL


def test_two_parameters_converge_together_without_cross_talk():
    def plant(t_s, th):
        return 1.0 - (th[0] - 0.6) ** 2 - (th[1] - 0.4) ** 2

    def go(rho0, gamma0):
        params = [TunedParameter("fc_sim_node", "rho", 0.0, 1.0, rho0, 0.0028),
                  TunedParameter("planner_node", "gamma", 0.0, 1.0, gamma0, 0.0007)]
        return simulate(ExtremumSeeker(params, EscSettings()), plant, HORIZON_S)

    for rho0, gamma0 in ((0.1, 0.9), (0.9, 0.1)):
        trace = go(rho0, gamma0)
        assert tail_error(trace, 0.6, 0) < TOL and tail_error(trace, 0.4, 1) < TOL
    # rho starts at its optimum: gamma's dither and descent must not push it
    trace = go(0.6, 0.1)
    assert max(abs(s[0].theta_hat - 0.6) for s in trace) < 0.01
    assert tail_error(trace, 0.4, 1) < TOL


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("start", [0.1, 0.95])
def test_bounded_noise_does_not_break_convergence(seed, start):
    assert tail_error(run(start, quadratic(noise=0.02, seed=seed))) < 1.5 * TOL


def test_bounded_noise_breaks_the_unfiltered_variant():
    assert tail_error(run(0.1, quadratic(noise=0.02), Unfiltered)) > 1.5 * TOL


@pytest.mark.parametrize("opt", [-0.5, 1.5])
def test_bounds_are_never_left(opt):
    param = TunedParameter("fc_sim_node", "queue_limit", 1.0, 20.0, 4.0, 0.002, integer=True)
    seeker = ExtremumSeeker([param], EscSettings(gain=0.01))
    trace = simulate(seeker, lambda t_s, th: 4.0 - (param.normalise(th[0]) - opt) ** 2, HORIZON_S)
    for (s,) in trace:
        assert 0.0 <= s.theta_hat <= 1.0 and 0.0 <= s.applied <= 1.0
        assert 1.0 <= s.applied_raw <= 20.0 and s.applied_raw == int(s.applied_raw)
    assert trace[-1][0].theta_hat == (0.0 if opt < 0 else 1.0)


def mean_loss(trace):
    """Mean of J* - J over the intervals the trace's states were applied to."""
    return sum((s[0].applied - OPT) ** 2 for s in trace) / len(trace)


def test_adaptive_dither_loses_less_at_the_optimum_and_still_converges_from_far():
    at_opt = run(OPT, quadratic(noise=0.02), adaptive_dither=True)
    assert sum(s[0].amplitude for s in at_opt[-TAIL:]) / TAIL < 0.7 * 0.10
    assert mean_loss(at_opt) < 0.5 * mean_loss(run(OPT, quadratic(noise=0.02)))
    far = run(0.1, quadratic(noise=0.02), adaptive_dither=True)
    assert far[10][0].amplitude == pytest.approx(0.10)      # large gradient: full dither
    assert tail_error(far) < 1.5 * TOL
    assert mean_loss(far) < mean_loss(run(0.1, quadratic(noise=0.02)))
