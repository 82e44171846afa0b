"""The ESC law step by step against hand-computed numbers, resume, bad inputs."""

import json
import math

import pytest

from esc_tuner_node.esc import EscSettings, ExtremumSeeker, TunedParameter

# Hand values for gamma in [0, 10], theta_0 = 4 (0.4 normalised), omega 0.002,
# dt 300 s, tau_h 2520 s, tau_l 1440 s, k 3e-4, a 0.1, y_nom 100:
H = 2520.0 / 2820.0                 # h = 1 / (1 + dt/tau_h)
ALPHA_L = 300.0 / 1740.0            # (dt/tau_l) / (1 + dt/tau_l)
YHP_1200 = H * 0.02                 # y 100 -> 102: 0.017872340425531916
XI_1200 = 0.01740493638165285       # YHP_1200 * sin(0.002 * 900)
LP_1200 = 0.0030008511002849745     # ALPHA_L * XI_1200
THETA_1200 = 0.4002700765990257     # 0.4 + 3e-4 * LP_1200 * 300
YHP_1500 = 0.007034857401539113     # H * (YHP_1200 + 1.01 - 1.02)
XI_1500 = 0.004751787155167415      # YHP_1500 * sin(0.002 * 1200)
LP_1500 = 0.0033027366269888433     # ALPHA_L * XI_1500 + (1 - ALPHA_L) * LP_1200
THETA_1500 = 0.4005673228954547     # THETA_1200 + 3e-4 * LP_1500 * 300


def gamma(**kw):
    args = dict(node="planner_node", name="gamma", lower=0.0, upper=10.0, initial=4.0, omega=0.002)
    args.update(kw)
    return TunedParameter(**args)


def seeker(**settings):
    return ExtremumSeeker([gamma()], EscSettings(nominal_throughput=100.0, **settings))


@pytest.mark.parametrize("dt_s", [300.0, 450.0])
def test_filter_coefficients_are_the_paper_formulas_of_the_real_interval(dt_s):
    # The law's defaults (tau_h 42 min, tau_l 24 min) and its filters, measured from one step:
    # y_hp = h * (0 + dy) and xi_lp = alpha_l * xi when both start at 0.
    s = ExtremumSeeker([gamma()], EscSettings(nominal_throughput=100.0, warmup_s=0.0))
    s.update(300.0, 100.0)                 # first y: y_hp and xi_lp stay 0
    st = s.update(300.0 + dt_s, 102.0)[0]
    assert st.high_passed / 0.02 == pytest.approx(1 / (1 + dt_s / 2520), rel=1e-12)
    assert st.gradient / st.demodulated == pytest.approx((dt_s / 1440) / (1 + dt_s / 1440), rel=1e-12)


def test_warmup_holds_theta0_without_dither_then_dithers():
    s = seeker()
    assert s.in_warmup() and s.applied() == [4.0]
    st = s.update(300.0, 90.0)[0]
    assert (st.applied_raw, st.dither, st.amplitude, st.high_passed) == (4.0, 0.0, 0.0, 0.0)
    st = s.update(600.0, 95.0)[0]          # interval [300, 600) still warm-up
    assert not s.in_warmup()
    assert st.dither == pytest.approx(0.1 * math.sin(1.2))
    assert st.applied_raw == pytest.approx(4.932039085967226)
    assert st.theta_hat == pytest.approx(0.4) and st.gradient == 0.0


def test_hand_computed_steps():
    s = seeker()
    s.update(300.0, 90.0)
    s.update(600.0, 95.0)
    st = s.update(900.0, 100.0)[0]         # first measured y initialises y_prev
    assert (st.high_passed, st.demodulated, st.gradient, st.theta_hat) == (0.0, 0.0, 0.0, 0.4)
    st = s.update(1200.0, 102.0)[0]
    assert st.high_passed == pytest.approx(YHP_1200, rel=1e-12)
    assert st.demodulated == pytest.approx(XI_1200, rel=1e-12)
    assert st.gradient == pytest.approx(LP_1200, rel=1e-12)
    assert st.theta_hat == pytest.approx(THETA_1200, rel=1e-12)
    st = s.update(1500.0, 101.0)[0]
    assert st.high_passed == pytest.approx(YHP_1500, rel=1e-12)
    assert st.demodulated == pytest.approx(XI_1500, rel=1e-12)
    assert st.gradient == pytest.approx(LP_1500, rel=1e-12)
    assert st.theta_hat == pytest.approx(THETA_1500, rel=1e-12)
    applied = THETA_1500 + 0.1 * math.sin(0.002 * 1500)
    assert st.applied == pytest.approx(applied, rel=1e-12)
    assert s.applied() == [pytest.approx(10 * applied, rel=1e-12)]


def test_hold_closes_an_interval_without_a_law_step():
    s = seeker(warmup_s=0.0)
    s.update(300.0, 100.0)
    s.update(600.0, 102.0)
    before = s.to_dict()["state"]
    st = s.hold(900.0)[0]
    after = s.to_dict()["state"]
    assert after.pop("t_k_s") == 900.0 and before.pop("t_k_s") == 600.0
    assert after == before
    assert st.dither == pytest.approx(0.1 * math.sin(0.002 * 900))
    st = s.update(1200.0, 103.0)[0]         # differenced against y = 1.02 of [300, 600)
    assert st.high_passed == pytest.approx(H * (before["y_hp"] + 0.01), rel=1e-12)
    with pytest.raises(ValueError, match="must be after"):
        s.hold(1200.0)


def test_phase_delay_shifts_the_demodulation():
    s = seeker(phase_delay_s=240.0)
    for t_s, y in ((300.0, 90.0), (600.0, 95.0), (900.0, 100.0)):
        s.update(t_s, y)
    st = s.update(1200.0, 102.0)[0]
    assert st.demodulated == pytest.approx(YHP_1200 * math.sin(0.002 * (900 - 240)), rel=1e-12)
    assert st.gradient == pytest.approx(ALPHA_L * st.demodulated, rel=1e-12)


def test_nominal_throughput_with_one_window_is_the_first_positive_measurement():
    s = ExtremumSeeker([gamma()], EscSettings(nominal_windows=1))
    s.update(300.0, 50.0)
    s.update(600.0, 60.0)                  # warm-up values are not used
    assert s.nominal_throughput is None
    s.update(900.0, 0.0)                   # discarded while y_nom is unknown
    assert s.nominal_throughput is None
    s.update(1200.0, 80.0)
    assert s.nominal_throughput == 80.0
    st = s.update(1500.0, 81.6)[0]
    assert st.high_passed == pytest.approx(H * 0.02, rel=1e-12)


def test_nominal_throughput_is_the_median_of_the_first_windows_after_warm_up():
    s = ExtremumSeeker([gamma()], EscSettings(nominal_windows=5))
    for t_s, y in ((300.0, 50.0), (600.0, 60.0)):          # warm-up
        s.update(t_s, y)
    before = s.states()[0]
    for t_s, y in ((900.0, 300.0), (1200.0, 0.0), (1500.0, 1.0), (1800.0, 310.0), (2100.0, 290.0)):
        st = s.update(t_s, y)[0]
        assert s.nominal_throughput is None     # collecting: the law does not step
        assert st.theta_hat == before.theta_hat and st.high_passed == 0.0
    assert s.update(2400.0, 305.0)[0].high_passed == 0.0   # the fifth positive window: the first step
    assert s.nominal_throughput == 300.0        # median of 300, 1, 310, 290, 305: the odd window is ignored
    assert s.update(2700.0, 306.0)[0].high_passed == pytest.approx(H * 1.0 / 300.0, rel=1e-12)


def test_a_resumed_tuner_completes_the_median_where_it_left_off():
    ref = ExtremumSeeker([gamma()], EscSettings(nominal_windows=3))
    for k, y in enumerate((50.0, 60.0, 100.0, 120.0), start=1):
        ref.update(300.0 * k, y)
    resumed = ExtremumSeeker.from_dict(json.loads(json.dumps(ref.to_dict())))
    for s in (ref, resumed):
        s.update(1500.0, 110.0)
    assert ref.nominal_throughput == resumed.nominal_throughput == 110.0
    assert ref.to_dict() == resumed.to_dict()


def test_two_parameters_share_y_hp_and_demodulate_at_their_own_omega():
    rho = TunedParameter("fc_sim_node", "rho", 0.5, 5.0, 1.0, 0.0028)
    s = ExtremumSeeker([rho, gamma(omega=0.0007)], EscSettings(nominal_throughput=100.0, warmup_s=0.0))
    s.update(300.0, 100.0)
    a, b = s.update(600.0, 102.0)
    assert a.high_passed == b.high_passed == pytest.approx(H * 0.02)
    assert a.demodulated == pytest.approx(H * 0.02 * math.sin(0.0028 * 300))
    assert b.demodulated == pytest.approx(H * 0.02 * math.sin(0.0007 * 300))


def test_integer_parameter_is_applied_rounded_in_raw_units():
    q = TunedParameter("fc_sim_node", "queue_limit", 0.5, 5.0, 2.0, 0.002, integer=True)
    assert [q.to_raw(x) for x in (0.0, 0.1, 0.5, 0.6, 1.0)] == [1.0, 1.0, 3.0, 3.0, 5.0]
    with pytest.raises(ValueError, match="never changes the rounded value"):
        ExtremumSeeker([q], EscSettings())          # 0.1 * 4.5 = 0.45 < 0.5
    s = ExtremumSeeker([q], EscSettings(warmup_s=0.0, amplitude=0.2))
    assert s.applied()[0] == 2.0
    st = s.states()[0]
    assert st.theta_hat == pytest.approx(1.5 / 4.5)   # continuous state kept


def test_resume_from_dict_continues_identically():
    ref = ExtremumSeeker([gamma()], EscSettings(adaptive_dither=True))
    ys = [100 + 3 * math.sin(0.01 * k) + (k % 7) * 0.2 for k in range(120)]
    for k in range(60):
        ref.update(300.0 * (k + 1), ys[k])
    resumed = ExtremumSeeker.from_dict(json.loads(json.dumps(ref.to_dict())))
    assert resumed.to_dict() == ref.to_dict()
    for k in range(60, 120):
        assert resumed.update(300.0 * (k + 1), ys[k]) == ref.update(300.0 * (k + 1), ys[k])


@pytest.mark.parametrize("t_s, y, match", [
    (300.0, float("nan"), "throughput must be finite"),
    (300.0, -1.0, "throughput must be >= 0"),
    (float("inf"), 1.0, "t_s must be finite"),
    (0.0, 1.0, "must be after the interval start"),
    (-5.0, 1.0, "must be after the interval start"),
])
def test_bad_update_inputs_raise_and_leave_state_unchanged(t_s, y, match):
    s = seeker()
    before = s.to_dict()
    with pytest.raises(ValueError, match=match):
        s.update(t_s, y)
    assert s.to_dict() == before


@pytest.mark.parametrize("kw, match", [
    (dict(lower=1.0, upper=1.0), "need lower < upper"),
    (dict(initial=11.0), "outside"),
    (dict(omega=0.0), "omega must be > 0"),
    (dict(upper=float("nan")), "must be finite"),
    (dict(lower=0.2, upper=0.8, initial=0.5, integer=True), "no integer"),
])
def test_bad_parameters_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        gamma(**kw)


@pytest.mark.parametrize("kw, match", [
    (dict(gain=0.0), "gain must be > 0"),
    (dict(tau_h_s=-1.0), "tau_h_s must be > 0"),
    (dict(amplitude=0.6), "amplitude"),
    (dict(warmup_s=-1.0), "warmup_s must be >= 0"),
    (dict(nominal_throughput=0.0), "nominal_throughput must be > 0"),
    (dict(dither_min_fraction=0.0), "dither_min_fraction"),
])
def test_bad_settings_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        EscSettings(**kw)


def test_bad_parameter_sets_and_state_dicts_raise():
    with pytest.raises(ValueError, match="at least one"):
        ExtremumSeeker([])
    with pytest.raises(ValueError, match="duplicate"):
        ExtremumSeeker([gamma(), gamma(omega=0.001)])
    with pytest.raises(ValueError, match="distinct dither frequencies"):
        ExtremumSeeker([gamma(), gamma(name="other")])
    state = seeker().to_dict()
    del state["state"]["xi_lp"]
    with pytest.raises(ValueError, match="malformed ESC state"):
        ExtremumSeeker.from_dict(state)
