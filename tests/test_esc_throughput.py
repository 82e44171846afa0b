"""interval_throughput: which windows make an interval's mean throughput."""

import math

import pytest

from esc_tuner_node.throughput import interval_throughput


def _w(t_start, t_end, completed):
    return {"t_start": t_start, "t_end": t_end, "completed": completed}


def test_windows_inside_the_interval_give_its_mean():
    m = interval_throughput([_w(300.0, 360.0, 10), _w(360.0, 600.0, 30)], 300.0, 600.0)
    assert m == (40 * 3600.0 / 300.0, 300.0)
    assert m.covers(300.0)


def test_a_window_straddling_either_end_counts_for_neither_interval():
    windows = [_w(240.0, 360.0, 50), _w(360.0, 540.0, 20), _w(540.0, 660.0, 70)]
    m = interval_throughput(windows, 300.0, 600.0)
    assert m == (20 * 3600.0 / 180.0, 180.0)
    assert not m.covers(300.0)


def test_ends_match_to_within_a_microsecond():
    m = interval_throughput([_w(300.0 - 1e-7, 600.0 + 1e-7, 6)], 300.0, 600.0)
    assert m.rate_per_hour == pytest.approx(72.0)
    assert interval_throughput([_w(300.0 - 1e-5, 600.0, 6)], 300.0, 600.0).covered_s == 0.0


def test_no_window_gives_nan_and_no_coverage():
    m = interval_throughput([], 0.0, 300.0)
    assert math.isnan(m.rate_per_hour) and m.covered_s == 0.0 and not m.covers(300.0)


def test_whole_run_by_default():
    assert interval_throughput([_w(0.0, 60.0, 1), _w(60.0, 120.0, 3)]).rate_per_hour == 120.0
