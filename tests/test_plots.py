"""A run's plots draw what the summary holds: the series, their labels, the
warm-up and the scenario events (fc_harness/plots.py), checked on the
figures themselves rather than on the files' sizes."""

import numpy as np
import pytest

from fc_harness import plots


def _summary(updates=True):
    t_end = np.arange(1, 121) * 60.0  # two hours of 1-min windows
    rate = 3000.0 + 10.0 * np.arange(120)
    windows = [{"t_start": t - 60.0, "t_end": t, "rate_per_hour": r} for t, r in zip(t_end, rate)]
    esc = []
    if updates:
        for k in range(1, 25):
            esc.append({"t": 300.0 * k, "parameters": {
                "gamma": {"applied_raw": 2.0 + 0.1 * k, "theta_hat": 0.4},
                "rho": {"applied_raw": 2.0 - 0.01 * k, "theta_hat": 0.5}}})
    return {"config": {"map": "MAP1", "robots": 300, "policy": "esc", "warmup_s": 600.0,
                       "ranges": {"gamma": [0.5, 5.5], "rho": [0.5, 4.6]}},
            "sim": {"event_times_s": [3600.0]}, "windows": windows, "esc_updates": esc}


def _line(ax, label):
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return line


def test_the_throughput_plot_draws_each_window_its_30_min_mean_the_warm_up_and_the_events(tmp_path, drawn):
    summary = _summary()
    plots.plot_throughput(summary, tmp_path / "t.png")
    (fig,) = drawn
    (ax,) = fig.axes
    rate = [w["rate_per_hour"] for w in summary["windows"]]
    per = _line(ax, "per window")
    assert list(per.get_ydata()) == rate
    assert list(per.get_xdata()) == pytest.approx([w["t_end"] / 3600.0 for w in summary["windows"]])
    mean = _line(ax, "30-min mean")
    assert len(mean.get_ydata()) == len(rate) - 29 and mean.get_ydata()[0] == pytest.approx(np.mean(rate[:30]))
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("sim time (h)", "retrievals per hour")
    assert ax.get_title() == "Throughput: MAP1, 300 robots, esc policy"
    (warmup,) = [p for p in ax.patches if p.get_label() == "warm-up"]
    assert warmup.get_x() == 0.0 and warmup.get_width() == pytest.approx(600.0 / 3600.0)
    assert [[1.0, 1.0]] == [list(ln.get_xdata()) for ln in ax.get_lines() if ln.get_linestyle() == ":"]  # at 1 h
    assert (tmp_path / "t.png").stat().st_size > 0


def test_the_parameters_plot_draws_each_applied_value_and_theta_hat_in_raw_units(tmp_path, drawn):
    summary = _summary()
    plots.plot_parameters(summary, tmp_path / "p.png")
    (fig,) = drawn
    gamma_ax, rho_ax = fig.axes
    assert (gamma_ax.get_ylabel(), rho_ax.get_ylabel()) == ("gamma", "rho")
    applied = _line(gamma_ax, "gamma applied")
    assert list(applied.get_ydata()) == pytest.approx([2.0 + 0.1 * k for k in range(1, 25)])
    assert applied.get_drawstyle() == "steps-post"  # held until the next update
    assert list(_line(gamma_ax, "gamma theta_hat").get_ydata()) == pytest.approx([0.5 + 0.4 * 5.0] * 24)
    assert list(_line(rho_ax, "rho theta_hat").get_ydata()) == pytest.approx([0.5 + 0.5 * 4.1] * 24)
    assert gamma_ax.get_title() == "Parameters set by the tuner" and rho_ax.get_xlabel() == "sim time (h)"


def test_a_run_without_updates_says_so(tmp_path, drawn):
    plots.plot_parameters(_summary(updates=False), tmp_path / "p.png")
    (fig,) = drawn
    assert [t.get_text() for t in fig.axes[0].texts] == ["no tuner updates recorded"]
