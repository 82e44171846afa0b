"""The simulator's invariants: what must hold between any two events (tests
and the soak bench check them; a run never does). Pure Python, no ROS."""

from __future__ import annotations

from typing import TYPE_CHECKING

from fc_digout.plan import FREE
from fc_sim_node.digout import plan_cells
from fc_sim_node.fleet import RobotState, StoreGoal
from fc_sim_node.resource import LaneSegment, QueueSpace

if TYPE_CHECKING:
    from fc_sim_node.simulation import Simulation


def check(sim: Simulation) -> None:
    """Raise AssertionError naming the first inconsistency in ``sim``'s state:
    pods (each in one cell or carried, indexes current), lane segments and
    queue spaces (occupancy, capacity but for the deadlock back-off), robot
    states (counts, the idle pool, crews and helpers), put-away reservations
    and plans' cells, and requests (each issued one in one place)."""
    f, st, fleet, stations = sim.floor, sim.storage, sim.fleet, sim.stations
    seen: dict[int, tuple[int, int]] = {}
    for b in range(f.n_blocks):
        for k, p in enumerate(st.occ[b]):
            if p != FREE:
                assert p not in seen, f"pod {p} in two cells"
                seen[p] = (b, k)
                assert (st.pod_block[p], st.pod_cell[p]) == (b, k), f"pod {p} index out of date"
    carried = [p for p in fleet.pod if p >= 0 and p not in seen]
    assert len(set(carried)) == len(carried), "pod carried twice"
    assert len(seen) + len(carried) == st.n_pods, "pod count changed"
    held = [0] * len(sim.lanes.segments)
    for r in range(fleet.n):
        h = fleet.hold[r]
        if type(h) is LaneSegment:
            held[h.index] += 1
            assert r in h.users, f"robot {r} holds segment {h.index} but is not in it"
    segments = sim.lanes.segments
    assert [len(seg.users) for seg in segments] == held, "segment occupancy out of date"
    for seg in segments:
        # one robot per lane cell, but for robots let in by the deadlock back-off
        assert len(seg.users) - sum(fleet.forced[r] for r in seg.users) <= seg.capacity, "lane over capacity"
    assert sum(held) == sim.metrics.lane_robots
    assert fleet.state_counts == [fleet.state.count(s) for s in RobotState], "state counts out of date"
    for r in range(fleet.n):
        if fleet.state[r] == RobotState.AT_STATION:
            assert type(fleet.hold[r]) is QueueSpace, f"robot {r} at a station outside its queue space"
    assert fleet.idle_count == sum(len(v) for v in fleet.idle_at.values())
    # Every robot driving to or working in a block belongs to a live plan's crew or helps a shuffle.
    crew = {r for run in sim.digouts.runs.values() for r in run.crew if r is not None}
    helpers = {g.helper for g in fleet.goal if type(g) is StoreGoal and g.helper >= 0}
    for r in range(fleet.n):
        if fleet.state[r] in (RobotState.FETCH, RobotState.IN_BLOCK):
            assert r in crew or r in helpers, f"robot {r} is {fleet.state[r].name} for no plan or shuffle"
        elif fleet.state[r] == RobotState.IDLE:
            assert r in fleet.idle_at[fleet.node[r]], f"idle robot {r} not in the idle pool"
    # Each put-away on its way holds its cells; they stay free (but a shuffle's line) until it lowers its pod,
    # and no running plan uses them.
    reserved: list[set[int]] = [set() for _ in range(f.n_blocks)]
    inbound = [0] * f.n_blocks
    for g in fleet.goal:
        if type(g) is StoreGoal:
            cells = set(g.cells())
            assert cells.isdisjoint(reserved[g.block]), f"a cell of block {g.block} reserved twice"
            assert all(st.occ[g.block][k] == FREE for k in (g.shift[:1] or g.cells())), "reserved cell taken"
            assert cells.isdisjoint(st.busy[g.block]), f"a plan in block {g.block} uses a reserved cell"
            reserved[g.block] |= cells
            inbound[g.block] += 1
    assert reserved == st.reserved and inbound == st.inbound, "reservations out of date"
    # A running plan holds exactly the cells its moves use; a deferred request waits for a pod on its way in.
    runs = {run.block: run for run in sim.digouts.runs.values()}
    for b in range(f.n_blocks):
        run = runs.get(b)
        want = plan_cells(run.steps) if run is not None and st.cell_conflicts else frozenset()
        assert st.busy[b] == want, f"block {b}: busy cells out of date"
        assert not st.awaiting_inbound[b] or st.inbound[b] > 0, f"block {b}: a request waits for no pod"
    for space in stations.space:
        assert len(space.users) <= space.capacity, "station queue space overfull"
    # Every request issued is pending, being dug out, on its way, or presented.
    live = stations.live_requests()
    assert len({q.id for q in live}) == len(live), "request in two places"
    assert sum(stations.outstanding) == stations.outstanding_total == len(live), "request lost"
    for s in range(len(f.stations)):
        assert stations.outstanding[s] == sum(1 for q in live if q.station == s)
    assert all(st.pod_requested[q.pod] for q in live)
