"""Put-away policies and cell conflicts between plans and put-aways (docs/simulator.md, "Put-away")."""

import copy
import functools
import random

import pytest
from helpers.floors import GOOD
from helpers.planners import greedy_plan

from fc_digout.plan import FREE, CostWeights
from fc_sim_node import checkpoint, invariants
from fc_sim_node.events import EventKind
from fc_sim_node.fleet import StoreGoal
from fc_sim_node.floor import build_floor
from fc_sim_node.request import Request
from fc_sim_node.simulation import SimConfig, Simulation
from fc_sim_node.storage import PUTAWAY_POLICIES, walk_s

# 5 x 5 blocks, so that cells lie in three rings (edge, ring 1, centre).
SMALL = copy.deepcopy(GOOD)
SMALL["blocks"].update(size_cells=5, rows=2, cols=3, storage_density=0.8)
SMALL["floor"].update(width_cells=24, height_cells=19)
SMALL["stations"]["list"] = [{"id": f"S{i}", "position": [3 + 7 * i, 0]} for i in range(3)]


def make_sim(**fields):
    """A small floor's simulation, not aged unless ``aging_s`` is given."""
    floor = build_floor(SMALL, "small.yaml")
    return Simulation(floor, SimConfig(**{"robots": 20, "seed": 4, "rho": 2.0, "aging_s": 0.0, **fields}),
                      functools.partial(greedy_plan, weights=CostWeights(gamma=2.0)))


def hollow(sim, b):
    """Block ``b`` with a free edge cell at (0, 2) joined to the centre by free cells (0,2)-(1,2)-(2,2),
    every other cell full; every other block full, so it is the only block with room. Cells hold
    stand-in ids (100000 + cell), but for the corner of ``b``, which holds pod 7 (returned)."""
    st, n = sim.storage, sim.floor.size
    free = {0 * n + 2, 1 * n + 2, 2 * n + 2}
    for blk in range(sim.floor.n_blocks):
        for k in range(n * n):
            st.occ[blk][k] = FREE if blk == b and k in free else 100_000 + blk * n * n + k
        st.reach[blk] = None
    corner = n * n - 1
    st.occ[b][corner] = 7
    st.pod_block[7], st.pod_cell[7] = b, corner
    return 7


@pytest.mark.parametrize("policy, deep", [("edge", False), ("deepest", True)])
def test_the_deepest_policy_walks_through_free_cells_to_the_deepest_one(policy, deep):
    sim = make_sim(putaway=policy)
    n = sim.floor.size
    hollow(sim, 5)
    goal = sim.storage.policy.choose(sim.storage, sim.storage.home_node[5], None, 0)
    assert isinstance(goal, StoreGoal) and goal.block == 5
    if deep:   # the centre, by the free column from the edge
        assert goal.cell == 2 * n + 2 and goal.path == (2, n + 2, 2 * n + 2)
        assert sim.storage.reserved[5] == {2, n + 2, 2 * n + 2}
    else:
        assert goal.cell == 2 and goal.path == () and sim.storage.reserved[5] == {2}


def test_a_laden_robot_never_passes_a_pod():
    sim = make_sim(putaway="deepest")
    n = sim.floor.size
    hollow(sim, 5)
    sim.storage.occ[5][n + 2] = 10_000   # the way to the centre is blocked
    sim.storage.reach[5] = None
    goal = sim.storage.policy.choose(sim.storage, sim.storage.home_node[5], None, 0)
    assert goal.cell == 2 and goal.path == () and sim.storage.occ[5][2 * n + 2] == FREE


def test_popular_pods_stay_near_the_edge_and_slow_ones_go_deep():
    sim = make_sim(putaway="popularity")
    n, st = sim.floor.size, sim.storage
    hollow(sim, 5)
    by_rank = sorted(range(st.n_pods), key=st.pod_rank.__getitem__)
    fast, slow = by_rank[0], by_rank[-1]
    goal = st.policy.choose(st, st.home_node[5], None, fast)
    assert goal.cell == 2 and goal.path == ()
    st.reserved[5].clear()   # undo the reservation (on_stored would, with the pod lowered)
    st.inbound[5] = 0
    st.reach[5] = None
    goal = st.policy.choose(st, st.home_node[5], None, slow)
    assert goal.cell == 2 * n + 2
    # the classes follow a block's cells per ring: on 5 x 5, 16 edge, 8 ring-1 and 1 centre cell
    depth_for = st.policy.depth_for
    quantile_pod = {q: by_rank[int(q * st.n_pods)] for q in (0.0, 0.63, 0.65, 0.95, 0.97)}
    assert [depth_for(st, quantile_pod[q]) for q in sorted(quantile_pod)] == [0, 0, 1, 1, 2]


def test_the_walk_to_a_deep_cell_costs_time():
    sim = make_sim()
    kin, n = sim.kinematics, sim.floor.size
    assert walk_s((2,), kin) == 0.0
    assert walk_s((2, n + 2, 2 * n + 2), kin) == pytest.approx(kin.stop_to_stop_s(2))
    assert walk_s((2, n + 2, n + 3), kin) == pytest.approx(2 * kin.stop_to_stop_s(1) + kin.turn_s)


def test_every_putaway_name_the_config_accepts_is_a_policy():
    from fc_sim_node.config import PUTAWAY_NAMES

    assert sorted(PUTAWAY_NAMES) == sorted(PUTAWAY_POLICIES)


@pytest.mark.source
@pytest.mark.parametrize("policy", sorted(PUTAWAY_POLICIES))
@pytest.mark.parametrize("conflicts", ["cells", "block"])
def test_invariants_hold_at_every_event_and_deferred_plans_start(policy, conflicts):
    rng = random.Random(f"{policy}{conflicts}")
    sim = make_sim(robots=rng.randint(20, 40), seed=rng.randint(1, 99), rho=rng.choice([2.0, 4.0]),
                   putaway=policy, block_conflicts=conflicts, aging_s=1200.0)
    deferred, started = set(), set()
    start = sim.digouts._start_plan

    def watched(req):
        ok = start(req)
        (started if ok else deferred).add(req.id) if ok or req.id in sim.storage.awaiting_inbound[req.block] \
            else None
        return ok
    sim.digouts._start_plan = watched
    while sim.next_event_time() <= 3000.0:
        sim.run_until(sim.next_event_time())
        invariants.check(sim)
    assert sim.summary()["completed"] > 0
    if conflicts == "cells":   # every deferred request got its plan later, or still waits for a pod on its way
        waiting = {i for ids in sim.storage.awaiting_inbound for i in ids} | {q.id for q in sim.stations.pending}
        assert deferred and deferred <= started | waiting and len(deferred & started) > len(deferred) / 2
    else:
        assert not deferred


def test_pods_go_deep_only_with_a_deep_policy():
    depths = {}
    for policy in ("edge", "deepest"):
        sim = make_sim(robots=30, rho=3.0, putaway=policy)
        seen = []

        def spying(store, sim=sim, seen=seen):
            def spy(r, unused):
                goal = sim.fleet.goal[r]
                if not goal.shift:
                    seen.append(sim.floor.depth[goal.cell])
                store(r, unused)
            return spy
        sim.events.wrap(EventKind.STORED, spying)
        sim.run_until(3600.0)
        depths[policy] = seen
    assert depths["edge"] and set(depths["edge"]) == {0}
    assert max(depths["deepest"]) >= 1 and sum(depths["deepest"]) > 0


def test_a_plan_needing_a_reserved_cell_waits_and_a_direct_lift_does_not():
    sim = make_sim(block_conflicts="cells")
    st, n = sim.storage, sim.floor.size
    corner_pod = hollow(sim, 5)
    goal = st.policy.choose(st, st.home_node[5], None, 0)          # a pod on its way to edge cell 2
    assert goal.cell == 2 and st.inbound[5] == 1
    direct = Request(901, 0, corner_pod, 5, 0.0)
    assert sim.digouts._start_plan(direct)                         # a direct lift runs beside the put-away
    assert st.busy[5] == frozenset({n * n - 1}) and st.locked[5]
    assert all(k not in st.busy[5] for k in st.edge_cells(5))      # no put-away to a cell the plan uses
    sim.digouts._finish(sim.digouts.runs[direct.id])
    assert st.busy[5] == frozenset() and not st.locked[5]
    # a buried target whose plan slides a pod into the reserved edge cell 2: it waits for the pod
    st.occ[5][n + 1], st.occ[5][1] = 8, 100_001
    st.pod_block[8], st.pod_cell[8] = 5, n + 1
    st.occ[5][n + 2] = 100_002            # only edge cell 2 is free: every plan must use it
    st.occ[5][2 * n + 2] = 100_003
    buried = Request(902, 0, 8, 5, 0.0)
    assert not sim.digouts._start_plan(buried)
    assert st.awaiting_inbound[5] == {902} and sim.metrics.plans_deferred == 1 and not st.locked[5]
    # only that request waits: a direct lift in the same block is dispatched
    st.occ[5][4] = 9                      # pod 9 on edge cell 4
    st.pod_block[9], st.pod_cell[9] = 5, 4
    again = Request(903, 0, 9, 5, 0.0)
    sim.stations.pending.clear()           # the run's own first requests name stand-in cells
    for q in (buried, again):
        sim.stations.pending.append(q)
        sim.stations.pending_by_pod[q.pod] = q
        st.demand[5] += 1
    sim.digouts.dispatch()
    assert again.id in sim.digouts.runs and buried in sim.stations.pending


@pytest.mark.parametrize("conflicts, runs", [("block", False), ("cells", True)])
def test_with_block_conflicts_a_pod_on_its_way_in_holds_the_whole_block(conflicts, runs):
    sim = make_sim(block_conflicts=conflicts)
    st = sim.storage
    corner_pod = hollow(sim, 5)
    st.policy.choose(st, st.home_node[5], None, 0)
    q = Request(901, 0, corner_pod, 5, 0.0)
    sim.stations.pending.insert(0, q)
    sim.stations.pending_by_pod[q.pod] = q
    st.demand[5] += 1
    sim.digouts.dispatch()
    assert (q.id in sim.digouts.runs) == runs


def test_a_stowed_floor_is_laid_out_by_its_put_away_policy():
    floors = {(p, i): make_sim(putaway=p, initial_floor=i, aging_s=0.0).storage
              for p in ("edge", "deepest", "popularity") for i in ("random", "stowed")}
    depth = build_floor(SMALL, "small.yaml").depth
    # a random floor is the same whatever the policy, and each block keeps its pods
    assert floors["edge", "random"].occ == floors["deepest", "random"].occ == floors["popularity", "random"].occ
    for key, st in floors.items():
        assert [sorted(p for p in occ if p != FREE) for occ in st.occ] == \
            [sorted(p for p in occ if p != FREE) for occ in floors["edge", "random"].occ], key
    # deepest fills each block from the inside: no free inner cell while a pod stands on the edge
    for occ in floors["deepest", "stowed"].occ:
        assert all(p != FREE for k, p in enumerate(occ) if depth[k] > 0)
    # by popularity the fast movers stand on the edge, the slowest deep
    st = floors["popularity", "stowed"]
    rank_depth = [(st.pod_rank[p], depth[k]) for occ in st.occ for k, p in enumerate(occ) if p != FREE]
    fast = [d for r, d in rank_depth if r < 0.5 * st.n_pods]
    slow = [d for r, d in rank_depth if r >= 0.96 * st.n_pods]
    assert sum(fast) / len(fast) < 0.2 < sum(slow) / len(slow)
    # edge stows on edge cells only while it can, the rest on the deepest free cells
    for occ in floors["edge", "stowed"].occ:
        pods = sum(p != FREE for p in occ)
        edge_full = sum(p != FREE for k, p in enumerate(occ) if depth[k] == 0)
        assert edge_full == min(pods, 16)
        if pods > 16:   # the first pod past the edge takes the centre, the deepest cell
            assert occ[12] != FREE


def _traced(**fields):
    events = []
    sim = make_sim(robots=30, rho=3.0, **fields)
    sim.trace = lambda t, kind, a, b: events.append((t, kind, a, b))
    return sim, events


@pytest.mark.parametrize("aging_s", [1800.0, 1830.5])   # on a window boundary, and off one
def test_an_aged_run_goes_on_as_the_longer_run_would_with_its_clock_shifted(aging_s):
    whole, whole_events = _traced(aging_s=0.0)
    whole.run_until(aging_s)
    del whole_events[:]
    done_before, planner_calls = whole.metrics.completed, whole.metrics.planner_calls
    aged, aged_events = _traced(aging_s=aging_s)
    assert aged.now == 0.0 and aged.metrics.completed == 0 and aged.stations.served == [0, 0, 0]
    assert aged.storage.occ == whole.storage.occ and aged.fleet.state == whole.fleet.state
    assert 0 < aged.fleet.idle_count < 30 and aged.stations.pending     # at work, not a fresh start
    invariants.check(aged)
    whole.run_until(aging_s + 1800.0)
    windows = aged.run_until(1800.0)
    # the same events in the same order, each at its time less aging_s, for the first two minutes (by then
    # everything carried over, crossings, segment ends, crews and back-offs, has been used; later, two events
    # a rounding apart in one run may tie in the other and come in the other order); windows apart: they
    # close on the run's clock
    def early(events, t0):
        return [(round(t - t0, 6), kind, a, b) for t, kind, a, b in events if kind != EventKind.WINDOW and t - t0 < 120]
    assert len(early(aged_events, 0.0)) > 100
    assert early(aged_events, 0.0) == early(whole_events, aging_s)
    # the run's own measurements: windows from 0, totals of the run alone, times since its start
    assert [(w.t_start, w.t_end) for w in windows[:2]] == [(0.0, 60.0), (60.0, 120.0)]
    done = sum(w.completed for w in windows)
    assert aged.metrics.completed == done > 0
    assert aged.summary()["aging"] == {"aging_s": aging_s, "completed": done_before, "planner_calls": planner_calls,
                                       "planner_failures": {}, "last_planner_exception": ""}
    assert "aging" not in whole.summary()
    assert done == pytest.approx(whole.metrics.completed - done_before, rel=0.05)
    assert all(0.0 <= w.mean_retrieval_time_s < 1800.0 for w in windows if w.completed)
    assert sum(aged.fleet.state_shares(aged.now)) == pytest.approx(1.0)
    assert all(0.0 <= st.utilisation <= 1.0 for st in aged.station_states())
    invariants.check(aged)


def test_a_config_names_its_first_difference():
    a = SimConfig(robots=30, seed=4)
    assert a.first_difference(SimConfig(robots=30, seed=4)) == ""
    assert a.first_difference(SimConfig(robots=30, seed=5)) == "seed=4, this run has 5"
    edge = SimConfig(robots=30, seed=4, putaway="edge")
    assert a.first_difference(edge) == "putaway='popularity', this run has 'edge'"


def test_an_aged_start_is_deterministic_and_differs_from_a_fresh_one():
    aged = make_sim(robots=30, rho=3.0, aging_s=900.0)
    assert checkpoint.dumps(make_sim(robots=30, rho=3.0, aging_s=900.0)) == checkpoint.dumps(aged)
    assert make_sim(robots=30, rho=3.0, aging_s=0.0).storage.occ != aged.storage.occ
