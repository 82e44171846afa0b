"""bench/bench_planner.py prints every case under both budget profiles, with
the targets checked, in one run (a tiny run: what it prints, not its speed)."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_planner.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_planner", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def lines(bench, capsys, *args):
    assert bench.main(["--n", "4", "--rows", "4", "--cols", "4", "--density", "0.8", *args]) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_both_profiles_each_case_targets_checked(bench, capsys):
    out = lines(bench, capsys)
    assert [(d["case"], d["profile"]) for d in out] == [
        (case, profile) for case in bench.GAMMAS for profile in ("default", "latency")]
    for d in out:
        assert d["max_expansions"] == 2000 and d["n"] == 4
        assert d["time_budget_s"] == (5.0 if d["profile"] == "default" else 0.04)
        assert d["meets_targets"] == all(d[key] <= limit for key, limit in bench.TARGETS_MS.items())


def test_latency_profile_can_be_skipped_or_set(bench, capsys):
    assert {d["profile"] for d in lines(bench, capsys, "--latency-ms", "0")} == {"default"}
    assert {d["time_budget_s"] for d in lines(bench, capsys, "--latency-ms", "25") if d["profile"] == "latency"} == {
        0.025}


def test_targets_rule(bench):
    assert bench.meets_targets({"median_ms": 2.0, "p99_ms": 50.0})
    assert not bench.meets_targets({"median_ms": 2.1, "p99_ms": 10.0})
    assert not bench.meets_targets({"median_ms": 0.1, "p99_ms": 50.5})
