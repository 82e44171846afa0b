"""Run a study's runs as Ray tasks: bounded concurrency, saved as they end, resumable.

The one way the experiments (:func:`fc_harness.study.run_all`) and the
sweeps run their runs (:func:`map_tasks`: Ray tasks for calls too fine to save
one by one, the range tool's recordings and replanning). Each :class:`Job` is one Ray task
(``num_cpus=1``, no retries) calling ``job.fn(*job.args)`` on a worker; the
driver keeps at most ``jobs`` tasks in flight, submitting the next as one
ends (``ray.wait``), and writes each result to ``job.path`` as soon as it
arrives (:func:`fc_harness.summary.write_summary`: atomic, so a file is a
whole run or absent). The workers need no shared file system: they only
return results. A job whose file exists and is accepted by ``job.reuse`` is
not run again, so a study interrupted or crashed resumes where it stopped;
when every job is saved Ray is not started at all.

Where the tasks run: ``$RAY_ADDRESS`` (set by ``--address``, see
:func:`add_arguments`) names a running cluster (``ray start --head``);
unset, a new local Ray with ``jobs`` CPUs is started (``address="local"``:
never a cluster found on the machine), quiet (no dashboard, no worker logs,
no usage statistics sent); it needs no network (offline, Ray takes the host
name's address and warns once that it found no external route).
A Ray already initialised in this process (a test's) is used as it is.

Progress goes to stdout, one line per run that ends: runs done, running,
failed and an ETA (mean wall time of the finished runs x runs left /
concurrency). A failed run (an exception in the task, or its worker died)
is reported on stderr with its name, seed and the tail of its traceback,
and the others go on. At the end a summary line; then :func:`run_jobs`
returns every result, or, if any run failed, exits (SystemExit, status 1)
naming the failed runs: the callers' tables need every run, so none is
made from part of a study (rerun the same command to run only the failed
ones). Ctrl-C shuts Ray down (ending the tasks in flight) and exits
with status 130, saying how many runs are saved. A result that cannot be
written (``WriteError``, e.g. a full disk) stops the study the same way
and is raised.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

from fc_harness.summary import clean, write_summary

INSTALL_HINT = "ray is not installed: install the cluster extra: pip install '.[cluster]'"
TAIL_LINES = 8  # lines of a failed run's traceback shown
T = TypeVar("T")


@dataclass(frozen=True)
class Job:
    """One run: ``fn(*args)`` on a worker, its result (a JSON-able dict) saved at ``path``.

    ``fn`` and ``args`` are pickled to the workers, so ``fn`` must be a
    module-level function of a module the workers have installed. ``reuse``
    says whether a saved result (the file's JSON) is this job's. ``seed`` is
    for reports only.
    """

    name: str
    seed: int
    fn: Callable[..., dict]
    args: tuple
    path: Path
    reuse: Callable[[dict], bool]


def add_arguments(ap: argparse.ArgumentParser, jobs: int) -> None:
    """Add ``--jobs`` (default ``jobs``) and ``--address`` to a command's parser."""
    ap.add_argument("--jobs", type=int, default=jobs, help="runs at a time (Ray tasks in flight; default %(default)s)")
    ap.add_argument("--address", default=None,
                    help="Ray cluster to run on (the address `ray start --head` prints, e.g. 10.0.0.5:6379); "
                         "default: $RAY_ADDRESS, else a local Ray with --jobs CPUs")


def use_arguments(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Check ``--jobs`` (>= 1, else ``ap.error``) and make ``--address`` the cluster of later runs
    (it sets ``$RAY_ADDRESS``)."""
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    if args.address:
        os.environ["RAY_ADDRESS"] = args.address


def _ray() -> ModuleType:
    """The ray module; SystemExit with the install hint when it is not installed."""
    try:
        import ray
    except ImportError:
        raise SystemExit(INSTALL_HINT) from None
    return ray


def _execute(fn: Callable[..., dict], args: tuple) -> tuple[dict, float]:
    """The task body: ``fn(*args)`` and its wall time (s)."""
    t0 = time.monotonic()
    result = fn(*args)
    return result, time.monotonic() - t0


@cache
def _task() -> Any:
    return _ray().remote(num_cpus=1, max_retries=0)(_execute)


def _submit(job: Job) -> Any:
    """Start ``job`` as a Ray task; its ObjectRef."""
    return _task().remote(job.fn, job.args)


def connect(jobs: int) -> int:
    """Initialise Ray unless it is (see the module docstring); return the concurrency,
    ``jobs`` bounded by the cluster's CPUs."""
    ray = _ray()
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        quiet = dict(log_to_driver=False, logging_level=logging.WARNING)
        if address:
            ray.init(address=address, **quiet)
        else:
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no report over the network
            ray.init(address="local", num_cpus=jobs, include_dashboard=False, **quiet)
    return max(1, min(jobs, int(ray.cluster_resources().get("CPU", jobs))))


def _saved(job: Job) -> dict | None:
    """The job's saved result, or None (no file, unreadable, or not this job's)."""
    try:
        saved = json.loads(job.path.read_text())
    except (OSError, ValueError):
        return None
    return saved if isinstance(saved, dict) and job.reuse(saved) else None


def _duration(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _tail(err: BaseException) -> str:
    lines = [line for line in str(err).splitlines() if line.strip()]
    return "\n".join("    " + line for line in lines[-TAIL_LINES:])


def run_jobs(jobs: Sequence[Job], concurrency: int, describe: Callable[[dict], str] = lambda r: "") -> dict[str, dict]:
    """Run every job not yet saved, at most ``concurrency`` at a time; return ``{name: result}``
    in the order of ``jobs`` (saved and new). Failures, Ctrl-C and the end: see the module docstring.
    ``describe(result)`` adds to a finished run's progress line."""
    results: dict[str, dict] = {}
    todo: list[Job] = []
    for job in jobs:
        saved = _saved(job)
        if saved is None:
            todo.append(job)
        else:
            results[job.name] = saved
    print(f"{len(jobs)} runs, {len(results)} already done, {len(todo)} to run ({concurrency} at a time)", flush=True)
    if todo:
        _run(todo, connect(concurrency), results, describe)
    return {job.name: results[job.name] for job in jobs}


def map_tasks(fn: Callable[..., Any], items: Sequence[tuple], jobs: int) -> list:
    """``[fn(*args) for args in items]``, each call a Ray task, at most ``jobs`` in flight,
    the results in the order of ``items``; for work too fine to save call by call (nothing
    is saved: a rerun does it all again). Ray as :func:`run_jobs` starts it (not at all for
    no items). Unlike :func:`run_jobs`, the first call that raises ends it all: Ray is shut
    down (which ends the calls in flight) and its error (a RayTaskError carrying the call's
    traceback) is raised, as is KeyboardInterrupt on Ctrl-C."""
    if not items:
        return []
    ray = _ray()
    concurrency = connect(jobs)
    results: list = [None] * len(items)
    try:
        for (i, _), ref, _ in _as_they_end(list(enumerate(items)), lambda call: _task().remote(fn, call[1]),
                                           concurrency):
            results[i] = ray.get(ref)[0]
    except BaseException:
        # Not ray.cancel: a cancel racing with the call's end can abort this process on a RAY_CHECK
        # (seen with Ray 2.61: "Tried to complete task that was not pending"; ray-project/ray#54798).
        ray.shutdown()
        raise
    return results


def _as_they_end(items: Sequence[T], submit: Callable[[T], Any], concurrency: int) -> Iterator[tuple[T, Any, int]]:
    """Submit ``items`` in order, at most ``concurrency`` in flight; yield ``(item, its
    ObjectRef, tasks still in flight)`` as each ends, the next item submitted first."""
    ray = _ray()
    queue = list(reversed(items))  # the next item last
    pending: dict[Any, T] = {}  # ObjectRef -> its item

    def fill() -> None:
        while queue and len(pending) < concurrency:
            item = queue.pop()
            pending[submit(item)] = item

    fill()
    while pending:
        [ref], _ = ray.wait(list(pending), num_returns=1)
        item = pending.pop(ref)
        fill()
        yield item, ref, len(pending)


def _run(todo: list[Job], concurrency: int, results: dict[str, dict], describe: Callable[[dict], str]) -> None:
    """Run ``todo`` on Ray into ``results``; exits as :func:`run_jobs` says."""
    ray = _ray()
    walls: list[float] = []
    failed: list[Job] = []
    t0 = time.monotonic()
    try:
        # the next run starts before a run's line reports what is running
        for job, ref, running in _as_they_end(todo, _submit, concurrency):
            try:
                result, wall_s = ray.get(ref)
            except ray.exceptions.RayError as err:  # the task raised (RayTaskError), or its worker died
                failed.append(job)
                print(f"FAILED {job.name} (seed {job.seed}): {type(err).__name__}\n{_tail(err)}", flush=True,
                      file=sys.stderr)
                note = "failed"
            else:
                result = clean(result)
                write_summary(result, job.path)
                results[job.name] = result
                walls.append(wall_s)
                note = f"{describe(result)} ({wall_s:.0f} s)".strip()
            ended = len(walls) + len(failed)
            left = len(todo) - ended
            eta = _duration(sum(walls) / len(walls) * left / concurrency) if walls else "?"
            print(f"[{ended}/{len(todo)}] {job.name}: {note} | done {len(walls)}, running {running}, "
                  f"failed {len(failed)} | ETA {eta if left else '0m00s'}", flush=True)
    except BaseException as err:
        ray.shutdown()  # ends the runs in flight (see map_tasks: no ray.cancel)
        if isinstance(err, KeyboardInterrupt):
            print(f"interrupted: {len(results)} runs saved ({len(walls)} in this session), {len(todo) - len(walls)} "
                  "not; rerun the same command to resume", file=sys.stderr, flush=True)
            raise SystemExit(130) from None
        raise
    print(f"{len(todo)} runs in {_duration(time.monotonic() - t0)}: {len(walls)} done, {len(failed)} failed",
          flush=True)
    if failed:
        raise SystemExit(f"{len(failed)} runs failed: {', '.join(j.name for j in failed)}; the tables need every "
                         f"run, none written. Rerun the same command to run only those (the others are saved).")
