"""RQ1 (does the dither show in throughput?) and RQ2 (with what delay?).

Reads ``RUN_DIR/summary.json`` written by the harness, never a live graph::

    python -m esc_tuner_node.analysis rq1 RUN_DIR [--param gamma] [--out FILE.png] [--omega RAD_S]
    python -m esc_tuner_node.analysis rq2 RUN_DIR [--param gamma] [--out FILE.png] [--max-lag-min 20]

Series (:func:`aligned_series`): throughput is ``windows[].rate_per_hour``;
the parameter is ``esc_updates[].parameters[PARAM].applied_raw``, held from
its update time ``t`` until the next update (zero-order hold) and sampled at
each window's ``t_start``, i.e. the value in force during that window. Only
windows starting at or after the first ESC update are used (before it the
applied value is not recorded). Windows must be (nearly) uniform.

RQ1 (:func:`rq1`): periodograms (Hann window, linear detrend) of both series.
The dither bin is the bin nearest ``omega / 2 pi`` if given, else the peak of
the parameter's spectrum above DC. The throughput peak is its largest value
within one bin of it; the noise floor is the median of the throughput PSD
over all bins from the second up, excluding DC, the first bin (drift) and
the dither bin +-3 (the Hann main lobe). Reported as dB above that floor.

RQ2 (:func:`rq2`): normalised cross-correlation of the linearly detrended
series, ``r(lag) = sum y[n] x[n - lag] / (N std_x std_y)``; positive lag
means throughput follows the parameter. The peak of ``|r|`` is searched over
lags in ``[0, max_lag_min]`` only: a response cannot precede its cause, and a
window shorter than half the dither period (52 min in the paper) holds one
peak of the periodic correlation of a sinusoidal dither (a negative
correlation at lag d would reappear as a positive one half a period later).

Each command writes a PNG (Agg backend) and prints its figure as one JSON
line on stdout. A missing or invalid run dir, an unknown parameter or an
unwritable PNG path prints one ``error:`` line on stderr and exits with 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy import signal

_MIN_SAMPLES = 16
_LOBE_BINS = 3


class RunError(ValueError):
    """A run directory or its summary cannot be analysed."""


def load_summary(run_dir: Path) -> dict[str, Any]:
    """``run_dir/summary.json`` as a dict; RunError if missing or not JSON."""
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise RunError(f"no summary.json in {run_dir}")
    try:
        summary = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RunError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(summary, dict) or not summary.get("windows") or not summary.get("esc_updates"):
        raise RunError(f"{path}: needs non-empty 'windows' and 'esc_updates'")
    return summary


def aligned_series(summary: dict[str, Any], param: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t_end_s, throughput_per_h, parameter_raw)`` on the window grid.

    Raises RunError for an unknown parameter, malformed records, a
    non-uniform window grid or fewer than 16 windows after the first update.
    """
    try:
        updates = sorted(summary["esc_updates"], key=lambda u: u["t"])
        names = sorted(updates[0]["parameters"])
    except (KeyError, TypeError) as exc:
        raise RunError(f"malformed esc_updates: {exc!r}") from exc
    if param not in names:
        raise RunError(f"unknown parameter {param!r}; the run tuned {names}")
    try:
        t_up = np.array([float(u["t"]) for u in updates])
        x_up = np.array([float(u["parameters"][param]["applied_raw"]) for u in updates])
        windows = sorted(summary["windows"], key=lambda w: w["t_start"])
        t_start = np.array([float(w["t_start"]) for w in windows])
        t_end = np.array([float(w["t_end"]) for w in windows])
        y = np.array([float(w["rate_per_hour"]) for w in windows])
    except (KeyError, TypeError, ValueError) as exc:
        raise RunError(f"malformed summary: {exc!r}") from exc
    keep = t_start >= t_up[0]
    if keep.sum() < _MIN_SAMPLES:
        raise RunError(f"only {int(keep.sum())} windows after the first ESC update, need {_MIN_SAMPLES}")
    t_start, t_end, y = t_start[keep], t_end[keep], y[keep]
    steps = np.diff(t_end)
    if np.any(np.abs(steps - np.median(steps)) > 0.05 * np.median(steps)):
        raise RunError("windows are not uniformly spaced")
    x = x_up[np.searchsorted(t_up, t_start, side="right") - 1]
    return t_end, y, x


def _window_s(t_s: np.ndarray) -> float:
    return float(np.median(np.diff(t_s)))


def rq1(t_s: np.ndarray, y: np.ndarray, x: np.ndarray,
        omega: float | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(figure, plot_data)``: the throughput peak at the dither frequency in dB above the floor."""
    fs_hz = 1.0 / _window_s(t_s)
    f_hz, p_x = signal.periodogram(x, fs=fs_hz, window="hann", detrend="linear")
    _, p_y = signal.periodogram(y, fs=fs_hz, window="hann", detrend="linear")
    if omega is None:
        k_d = 1 + int(np.argmax(p_x[1:]))
    else:
        k_d = int(np.argmin(np.abs(f_hz - omega / (2 * math.pi))))
    k_peak = max(1, k_d - 1) + int(np.argmax(p_y[max(1, k_d - 1):k_d + 2]))
    bins = np.arange(len(f_hz))
    band = (bins >= 2) & (np.abs(bins - k_d) > _LOBE_BINS)
    if band.sum() < 3:
        raise RunError("too few frequency bins outside the dither peak for a noise floor")
    floor_y, floor_x = float(np.median(p_y[band])), float(np.median(p_x[band]))
    figure = {
        "analysis": "rq1", "n_samples": int(len(y)), "window_s": 1.0 / fs_hz,
        "dither_freq_hz": float(f_hz[k_d]), "dither_period_min": float(1.0 / f_hz[k_d] / 60.0),
        "throughput_peak_freq_hz": float(f_hz[k_peak]),
        "throughput_peak_db": float(10 * np.log10(p_y[k_peak] / floor_y)),
        "param_peak_db": float(10 * np.log10(p_x[k_d] / floor_x)),
        "floor_band_hz": [float(f_hz[2]), float(f_hz[-1])],
    }
    return figure, {"f_hz": f_hz, "p_x": p_x, "p_y": p_y, "floor_x": floor_x, "floor_y": floor_y}


def rq2(t_s: np.ndarray, y: np.ndarray, x: np.ndarray,
        max_lag_min: float = 20.0) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(figure, plot_data)``: the lag (min) of the peak ``|r|`` in [0, max_lag_min]."""
    if not max_lag_min > 0:
        raise RunError(f"--max-lag-min must be > 0, got {max_lag_min}")
    window_s = _window_s(t_s)
    xd, yd = signal.detrend(x), signal.detrend(y)
    scale = len(x) * np.std(xd) * np.std(yd)
    if scale == 0:
        raise RunError("the parameter or the throughput is constant: no correlation")
    r = signal.correlate(yd, xd, mode="full") / scale
    lag_min = signal.correlation_lags(len(yd), len(xd), mode="full") * window_s / 60.0
    search = (lag_min >= 0) & (lag_min <= max_lag_min)
    k = np.flatnonzero(search)[int(np.argmax(np.abs(r[search])))]
    figure = {
        "analysis": "rq2", "n_samples": int(len(y)), "window_s": window_s,
        "peak_lag_min": float(lag_min[k]), "peak_r": float(r[k]),
        "lag_window_min": [0.0, float(max_lag_min)],
    }
    return figure, {"lag_min": lag_min, "r": r}


def _plot(fig_data: dict[str, Any], d: dict[str, Any], param: str, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if fig_data["analysis"] == "rq1":
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        f_mhz = d["f_hz"][1:] * 1e3
        for ax, p, floor, label in ((axes[0], d["p_x"], d["floor_x"], param),
                                    (axes[1], d["p_y"], d["floor_y"], "throughput")):
            ax.semilogx(f_mhz, 10 * np.log10(p[1:] / floor))
            ax.axvline(fig_data["dither_freq_hz"] * 1e3, color="r", ls="--", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel(f"{label} PSD [dB re floor]")
        axes[0].set_title(f"RQ1: throughput peak {fig_data['throughput_peak_db']:.1f} dB "
                          f"at {fig_data['dither_period_min']:.1f} min period")
        axes[1].set_xlabel("frequency [mHz]")
    else:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        near = np.abs(d["lag_min"]) <= 3 * fig_data["lag_window_min"][1]
        ax.plot(d["lag_min"][near], d["r"][near])
        ax.axvspan(*fig_data["lag_window_min"], color="0.9")
        ax.axvline(fig_data["peak_lag_min"], color="r", ls="--", lw=0.8)
        ax.set_xlabel(f"lag of throughput behind {param} [min]")
        ax.set_ylabel("normalised cross-correlation")
        ax.set_title(f"RQ2: peak r={fig_data['peak_r']:.2f} at {fig_data['peak_lag_min']:.1f} min")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (0 ok, 2 bad input)."""
    ap = argparse.ArgumentParser(prog="python -m esc_tuner_node.analysis", description=__doc__.split("\n")[0])
    ap.add_argument("command", choices=("rq1", "rq2"))
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--param", default="gamma", help="tuned parameter name (default gamma)")
    ap.add_argument("--out", type=Path, help="PNG path (default RUN_DIR/<command>_<param>.png)")
    ap.add_argument("--omega", type=float, help="rq1: dither frequency in rad/s (default: the parameter's PSD peak)")
    ap.add_argument("--max-lag-min", type=float, default=20.0, help="rq2: largest lag searched (min)")
    args = ap.parse_args(argv)
    try:
        if not args.run_dir.is_dir():
            raise RunError(f"run dir {args.run_dir} does not exist")
        t_s, y, x = aligned_series(load_summary(args.run_dir), args.param)
        if args.command == "rq1":
            fig_data, plot_data = rq1(t_s, y, x, args.omega)
        else:
            fig_data, plot_data = rq2(t_s, y, x, args.max_lag_min)
        out = args.out or args.run_dir / f"{args.command}_{args.param}.png"
        _plot(fig_data, plot_data, args.param, out)
    except (RunError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({**fig_data, "param": args.param, "png": str(out)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
