"""Checkpoints: a simulation saved mid-run and restored continues event for
event as the run that was not interrupted; files that are not a checkpoint
of this run are refused."""

from __future__ import annotations

import dataclasses
import functools
import pickle

import pytest
from helpers.planners import greedy_plan
from helpers.sim import CASES

from fc_digout.plan import CostWeights
from fc_sim_node import checkpoint, invariants
from fc_sim_node.floor import build_floor
from fc_sim_node.simulation import SimConfig, Simulation

PLANNER = functools.partial(greedy_plan, weights=CostWeights(gamma=2.0))


def _sim(name: str, trace=None) -> tuple[Simulation, float]:
    doc, fields, _gamma, _rho, end = CASES[name]
    return Simulation(build_floor(doc, "small.yaml"), SimConfig(**fields), PLANNER, trace=trace), end


@pytest.mark.parametrize("name", ["logout_login_rho", "dense_shuffled_putaway", "congested_deadlock_backoff"])
def test_a_restored_simulation_continues_event_for_event(name):
    straight: list = []
    sim, end = _sim(name, trace=lambda *e: straight.append(e))
    sim.run_until(end / 3)
    sim.set_rho(3.0)
    data = checkpoint.dumps(sim)
    n = len(straight)
    later = [dataclasses.asdict(w) for w in sim.run_until(end)]

    resumed: list = []
    again = checkpoint.loads(data, sim.floor, PLANNER, trace=lambda *e: resumed.append(e))
    assert again.now == pytest.approx(end / 3) and again.rho == 3.0
    assert [dataclasses.asdict(w) for w in again.run_until(end)] == later
    assert resumed == straight[n:]
    strip = ("planner_ms",)  # wall time
    assert {k: v for k, v in again.summary().items() if k not in strip} == \
        {k: v for k, v in sim.summary().items() if k not in strip}
    invariants.check(again)


def test_a_checkpoint_leaves_the_planner_and_trace_out_and_keeps_them_on_the_original():
    calls: list = []
    sim, _ = _sim("logout_login_rho", trace=lambda *e: calls.append(e))
    sim.run_until(300.0)
    data = checkpoint.dumps(sim)
    assert sim.digouts.planner is PLANNER and sim.trace is not None
    assert b"greedy_plan" not in data and b"helpers.planners" not in data
    other = functools.partial(greedy_plan, weights=CostWeights(gamma=0.0))
    assert checkpoint.loads(data, sim.floor, other).digouts.planner is other


def test_checkpoint_files_refuse_another_run_another_format_and_garbage(tmp_path):
    sim, _ = _sim("logout_login_rho")
    sim.run_until(600.0)
    path = tmp_path / "sim.ckpt"
    run = {"map": "small", "seed": 3}
    checkpoint.save(path, sim, run, {"loop": {"next_sync": 900.0}})
    again, state = checkpoint.load(path, sim.floor, PLANNER, run)
    assert again.now == 600.0 and state == {"loop": {"next_sync": 900.0}}
    with pytest.raises(checkpoint.CheckpointError, match="saved by a run with seed=3, this one has 4"):
        checkpoint.load(path, sim.floor, PLANNER, {**run, "seed": 4})
    path.write_bytes(b'{"format": "something else"}\n' + checkpoint.dumps(sim))
    with pytest.raises(checkpoint.CheckpointError, match="not a 'fc_sim_node checkpoint 1' file"):
        checkpoint.load(path, sim.floor, PLANNER, run)
    header = path.read_bytes().split(b"\n", 1)[0].replace(b"something else", checkpoint.FORMAT.encode())
    for body in (b"garbage", checkpoint.dumps(sim)[:1000], pickle.dumps((1, eval))):
        path.write_bytes(header.replace(b'"format"', b'"run": {"map": "small", "seed": 3}, "format"') + b"\n" + body)
        with pytest.raises(checkpoint.CheckpointError, match="not a simulator checkpoint"):
            checkpoint.load(path, sim.floor, PLANNER, run)
