"""RQ1/RQ2 analysis on synthetic runs with a known dither and a known delay."""

import json
import math

import numpy as np
import pytest

from esc_tuner_node import analysis

OMEGA = 0.002
DELAY_S = 240.0
WINDOW_S = 60.0
HORIZON_S = 8 * 3600.0


def write_run(tmp_path, gain_per_h=7.5, noise_per_h=10.0, seed=0):
    """A run: gamma = 8 + 2 sin(omega t) updated every 300 s from t = 600 s,
    throughput follows it (zero-order held) DELAY_S later, plus Gaussian noise."""
    rng = np.random.default_rng(seed)
    t_up = np.arange(600.0, HORIZON_S, 300.0)
    x_up = 8 + 2 * np.sin(OMEGA * t_up)
    updates = [{"t": float(t), "throughput": 700.0, "throughput_normalised": 1.0,
                "parameters": {"gamma": {"theta_hat": 0.4, "dither": 0.0, "applied": x / 20,
                                         "applied_raw": float(x), "high_passed": 0.0,
                                         "demodulated": 0.0, "gradient": 0.0}}}
               for t, x in zip(t_up, x_up)]

    def gamma_at(t_s):
        i = np.searchsorted(t_up, t_s, side="right") - 1
        return x_up[max(i, 0)]

    windows = []
    for t0 in np.arange(0.0, HORIZON_S, WINDOW_S):
        rate = 700 + gain_per_h * (gamma_at(t0 - DELAY_S) - 8) + rng.normal(0, noise_per_h)
        windows.append({"t_start": float(t0), "t_end": float(t0 + WINDOW_S), "completed": int(rate / 60),
                        "rate_per_hour": float(rate), "rho": 1.0, "queue_limit": 2})
    (tmp_path / "summary.json").write_text(json.dumps(
        {"config": {}, "windows": windows, "esc_updates": updates, "totals": {}}))
    return tmp_path


def run_main(capsys, *argv):
    code = analysis.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_rq1_finds_the_dither_peak_in_throughput(tmp_path, capsys, drawn):
    run = write_run(tmp_path)
    code, out, err = run_main(capsys, "rq1", str(run))
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    fig = json.loads(lines[0])
    bin_hz = 1.0 / (fig["n_samples"] * WINDOW_S)
    assert abs(fig["throughput_peak_freq_hz"] - OMEGA / (2 * math.pi)) <= bin_hz
    assert abs(fig["dither_period_min"] - 2 * math.pi / OMEGA / 60) < 6.0
    assert fig["throughput_peak_db"] > 15.0
    assert (run / "rq1_gamma.png").stat().st_size > 0
    (drawn_fig,) = drawn
    top, bottom = drawn_fig.axes
    assert (top.get_ylabel(), bottom.get_ylabel()) == ("gamma PSD [dB re floor]", "throughput PSD [dB re floor]")
    assert top.get_title().startswith(f"RQ1: throughput peak {fig['throughput_peak_db']:.1f} dB")
    assert bottom.get_xlabel() == "frequency [mHz]"
    for ax in (top, bottom):
        psd, dither = ax.get_lines()[0], [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        assert len(psd.get_xdata()) == fig["n_samples"] // 2   # every bin but 0 Hz
        assert [list(ln.get_xdata()) for ln in dither] == [[fig["dither_freq_hz"] * 1e3] * 2]
    # the throughput spectrum peaks at the dither's bin
    psd = bottom.get_lines()[0]
    assert abs(psd.get_xdata()[np.argmax(psd.get_ydata())] * 1e-3 - OMEGA / (2 * math.pi)) <= bin_hz


def test_rq1_no_response_gives_no_peak(tmp_path, capsys):
    code, out, _ = run_main(capsys, "rq1", str(write_run(tmp_path, gain_per_h=0.0)), "--omega", str(OMEGA))
    assert code == 0
    assert json.loads(out)["throughput_peak_db"] < 10.0


def test_rq2_recovers_the_delay_within_one_sample(tmp_path, capsys, drawn):
    out_png = tmp_path / "xcorr.png"
    code, out, err = run_main(capsys, "rq2", str(write_run(tmp_path)), "--out", str(out_png))
    assert code == 0, err
    fig = json.loads(out)
    assert abs(fig["peak_lag_min"] - DELAY_S / 60) <= WINDOW_S / 60
    assert fig["peak_r"] > 0.5
    assert out_png.stat().st_size > 0 and fig["png"] == str(out_png)
    (ax,) = drawn[0].axes
    assert ax.get_xlabel() == "lag of throughput behind gamma [min]"
    assert ax.get_title() == f"RQ2: peak r={fig['peak_r']:.2f} at {fig['peak_lag_min']:.1f} min"
    curve, peak = ax.get_lines()
    assert list(peak.get_xdata()) == [fig["peak_lag_min"]] * 2
    assert max(curve.get_ydata()) == pytest.approx(fig["peak_r"], abs=1e-9)


def test_rq2_negative_response_is_found_at_the_same_lag(tmp_path, capsys):
    code, out, _ = run_main(capsys, "rq2", str(write_run(tmp_path, gain_per_h=-7.5)))
    fig = json.loads(out)
    assert code == 0 and abs(fig["peak_lag_min"] - 4.0) <= 1.0 and fig["peak_r"] < -0.5


def test_zero_order_hold_samples_the_value_in_force(tmp_path):
    summary = analysis.load_summary(write_run(tmp_path))
    t_end, y, x = analysis.aligned_series(summary, "gamma")
    assert t_end[0] == 660.0                       # first window starting at the first update
    assert x[0] == x[4] == pytest.approx(8 + 2 * math.sin(OMEGA * 600))
    assert x[5] == pytest.approx(8 + 2 * math.sin(OMEGA * 900))


@pytest.mark.parametrize("setup, argv_tail, match", [
    ("none", [], "does not exist"),
    ("empty", [], "no summary.json"),
    ("badjson", [], "not valid JSON"),
    ("run", ["--param", "alpha"], "unknown parameter 'alpha'"),
])
def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys, setup, argv_tail, match):
    run_dir = tmp_path / "run"
    if setup != "none":
        run_dir.mkdir()
    if setup == "badjson":
        (run_dir / "summary.json").write_text("{not json")
    if setup == "run":
        write_run(run_dir)
    code, out, err = run_main(capsys, "rq1", str(run_dir), *argv_tail)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and match in err and len(err.strip().splitlines()) == 1
