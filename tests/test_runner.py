"""fc_harness.runner: the experiments' and sweeps' runs as Ray tasks (one local Ray, 2 CPUs, for the module).

Tiny map, half-hour runs: each takes about a second."""

import dataclasses
import json
import os
import re
import sys
from pathlib import Path

import pytest
import yaml
from helpers.floors import GOOD

from fc_harness import runner, study, sweeps
from fc_harness.inprocess import RunSpec, run

ray = pytest.importorskip("ray")


pytestmark = pytest.mark.usefixtures("local_ray")  # conftest: one local Ray for the module


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    return str(path)


def specs(tiny, n):
    """``n`` runs on the tiny map: seeds 1..n, ESC on odd seeds, fixed on even."""
    base = RunSpec(map=tiny, robots=5, hours=0.5, rho0=1.0, tuned=("rho",))
    return {f"tiny_s{s}": dataclasses.replace(base, seed=s, policy="esc" if s % 2 else "fixed")
            for s in range(1, n + 1)}


def without_wall(summary):
    """A summary without its wall-clock figures (run time, planner time): the rest is deterministic."""
    return {**summary, "config": {k: v for k, v in summary["config"].items() if k != "wall_s"},
            "sim": {k: v for k, v in summary["sim"].items() if k != "planner_ms"}}


@pytest.fixture
def counted(monkeypatch):
    """Tasks submitted, and the most in flight (submitted, not yet returned by ray.wait)."""
    seen = {"submitted": 0, "in_flight": 0, "max_in_flight": 0}
    submit, wait = runner._submit, ray.wait

    def counting_submit(job):
        seen["submitted"] += 1
        seen["in_flight"] += 1
        seen["max_in_flight"] = max(seen["max_in_flight"], seen["in_flight"])
        return submit(job)

    def counting_wait(refs, **kw):
        ready, rest = wait(refs, **kw)
        seen["in_flight"] -= len(ready)
        return ready, rest

    monkeypatch.setattr(runner, "_submit", counting_submit)
    monkeypatch.setattr(ray, "wait", counting_wait)
    return seen


def test_results_equal_the_direct_in_process_runs_and_are_saved(tmp_path, tiny):
    todo = specs(tiny, n=2)
    results = study.run_all(todo, tmp_path, 2)
    assert list(results) == list(todo)
    for name, spec in todo.items():
        assert without_wall(results[name]) == without_wall(run(spec))
        assert json.loads((tmp_path / "runs" / f"{name}.json").read_text()) == results[name]


def test_a_rerun_submits_only_the_runs_not_saved(tmp_path, tiny, counted, capsys):
    todo = specs(tiny, n=3)
    first = dict(list(todo.items())[:2])
    study.run_all(first, tmp_path, 2)
    assert counted["submitted"] == 2
    study.run_all(todo, tmp_path, 2)
    assert counted["submitted"] == 3
    assert "3 runs, 2 already done, 1 to run" in capsys.readouterr().out
    # a saved run of other settings is not this run's: run again
    changed = {name: dataclasses.replace(spec, rho0=1.5) if name == "tiny_s3" else spec
               for name, spec in todo.items()}
    study.run_all(changed, tmp_path, 2)
    assert counted["submitted"] == 4
    # a saved run of another model version (or of none: saved before versions) is run again
    saved = tmp_path / "runs" / "tiny_s1.json"
    stale = json.loads(saved.read_text())
    del stale["config"]["model_version"]
    saved.write_text(json.dumps(stale))
    study.run_all(changed, tmp_path, 2)
    assert counted["submitted"] == 5


@pytest.mark.parametrize("jobs", [1, 2])
def test_no_more_than_jobs_runs_are_in_flight(tmp_path, tiny, counted, capsys, jobs):
    study.run_all(specs(tiny, n=3), tmp_path, jobs)
    assert counted["max_in_flight"] == jobs  # the cluster has 2 CPUs: jobs=1 is the runner's bound
    running = [int(m) for m in re.findall(r"running (\d+)", capsys.readouterr().out)]
    assert running == [min(jobs, 3 - done) for done in (1, 2, 3)]  # after the next run started


def test_progress_lines_say_done_running_failed_and_eta(tmp_path, tiny, capsys):
    study.run_all(specs(tiny, n=3), tmp_path, 2)
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "3 runs, 0 already done, 3 to run (2 at a time)"
    progress = [line for line in out if line.startswith("[")]
    pattern = r"\[(\d)/3\] tiny_s\d: \d+\.\d/h after warm-up \(\d+ s\) \| done (\d), running (\d), failed 0 " \
              r"\| ETA \d+m\d\ds"
    assert [re.fullmatch(pattern, line).group(1, 2) for line in progress] == [("1", "1"), ("2", "2"), ("3", "3")]
    assert progress[-1].endswith("ETA 0m00s")
    assert re.fullmatch(r"3 runs in \d+m\d\ds: 3 done, 0 failed", out[-1])


def test_a_failing_run_is_reported_by_name_and_the_others_finish(tmp_path, tiny, capsys):
    todo = specs(tiny, n=2)
    todo["bad_s7"] = RunSpec(map=tiny, robots=5, hours=0.5, seed=7, tuned=("rho",), sim={"window_s": -1.0})
    with pytest.raises(SystemExit) as exit_:
        study.run_all(todo, tmp_path, 2)
    assert "1 runs failed: bad_s7; the tables need every run, none written" in str(exit_.value.code)
    out, err = capsys.readouterr()
    assert "FAILED bad_s7 (seed 7): RayTaskError" in err and "SimConfig.window_s must be finite and > 0" in err
    assert "failed 1" in out and out.splitlines()[-1].endswith("2 done, 1 failed")
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["tiny_s1.json", "tiny_s2.json"]


def test_a_worker_that_dies_is_a_failed_run(tmp_path, tiny, capsys):
    spec = next(iter(specs(tiny, n=2).values()))
    jobs = [runner.Job("dies", 3, os._exit, (9,), tmp_path / "dies.json", lambda saved: True),
            runner.Job("lives", 1, run, (spec,), tmp_path / "lives.json", lambda saved: True)]
    with pytest.raises(SystemExit, match="1 runs failed: dies;"):
        runner.run_jobs(jobs, 2)
    assert "FAILED dies (seed 3)" in capsys.readouterr().err
    assert (tmp_path / "lives.json").exists() and not (tmp_path / "dies.json").exists()


def test_sweeps_run_on_ray_and_resume(tmp_path, tiny, counted, capsys):
    argv = ["--map", tiny, "--robots", "5", "--rho", "1", "--gamma", "2", "--hours", "0.5", "--seeds", "2",
            "--warmup-min", "1", "--jobs", "2", "--out", str(tmp_path)]
    sweeps.main(argv)
    # a map given by path: the results are in --out, named after the map's file
    rows = json.loads((tmp_path / f"{Path(tiny).stem}_5_point.json").read_text())["runs"]
    assert rows == [sweeps.run_one(tiny, 5, 1.0, 2.0, s, 0.5, 1.0, {}) for s in (1, 2)]
    sweeps.main(argv)
    assert counted["submitted"] == 2 and "2 runs, 2 already done, 0 to run" in capsys.readouterr().out


def test_without_ray_the_cluster_extra_is_named(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    job = runner.Job("x", 1, dict, (), tmp_path / "x.json", lambda saved: True)
    with pytest.raises(SystemExit) as exit_:
        runner.run_jobs([job], 1)
    assert exit_.value.code == "ray is not installed: install the cluster extra: pip install '.[cluster]'"


def test_map_tasks_keeps_the_order_of_its_items_and_raises_the_first_failed_call():
    import time

    # the first call ends last: its result still comes first
    slow_first = [(0, 0.5), (1, 0.0), (2, 0.1), (3, 0.0)]
    assert runner.map_tasks(lambda i, delay: (time.sleep(delay), i * i)[1], slow_first, 2) == [0, 1, 4, 9]
    with pytest.raises(ray.exceptions.RayTaskError, match="ZeroDivisionError"):
        runner.map_tasks(lambda x: 1 / x, [(1,), (0,), (2,)], 2)
    assert not ray.is_initialized()  # shut down, which ended the calls in flight
    assert runner.map_tasks(len, [], 2) == [] and not ray.is_initialized()  # nothing to do: no Ray
    assert runner.connect(2) == 2  # the module's Ray again, for the fixture
