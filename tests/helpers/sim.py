"""Simulator test helpers: the greedy planner at a dig cost, a run checked
event by event, the model before the storage options, the golden cases."""

import functools

from fc_digout.plan import CostWeights
from fc_sim_node import invariants
from helpers.floors import DENSE, SMALL
from helpers.planners import greedy_plan

EDGE = dict(putaway="edge", block_conflicts="block", initial_floor="random", aging_s=0.0)
"""SimConfig fields of the model before the storage options: edge put-away on
a random floor, a pod on its way in holding its whole block, no aging."""


def planner(gamma):
    """The greedy test planner (not the A*) at dig cost ``gamma``."""
    return functools.partial(greedy_plan, weights=CostWeights(gamma=gamma))


def run_checked(sim, t_end):
    """Advance event time by event time, checking invariants after each."""
    while sim.next_event_time() <= t_end:
        sim.run_until(sim.next_event_time())
        invariants.check(sim)


# name: (map, SimConfig fields, planner, {time: rho set then}, end time)
CASES = {
    "logout_login_rho": (SMALL, dict(robots=14, seed=3, rho=2.0, events=[
        {"t_s": 900.0, "kind": "logout", "fraction": 0.5}, {"t_s": 1800.0, "kind": "login"}]),
        1.0, {1200.0: 3.5}, 3600.0),
    "failing_planner": (SMALL, dict(robots=20, seed=1, rho=2.0, events=[
        {"t_s": 600.0, "kind": "logout", "fraction": 1.0}, {"t_s": 700.0, "kind": "login", "fraction": 1.0}]),
        None, {}, 1800.0),
    "dense_shuffled_putaway": (DENSE, dict(robots=30, seed=2, rho=3.0), 2.0, {}, 3000.0),
    "congested_deadlock_backoff": (SMALL, dict(robots=60, seed=5, rho=6.0, deadlock_timeout_s=30.0), 0.0, {}, 2400.0),
}
# The same runs in the model before the storage options (edge put-away on a
# random floor, a pod on its way in holding its whole block), and in the
# model before unladen robots used the lanes and shuffles took a helper.
CASES.update({f"edge_{name}": (doc, dict(fields, **EDGE), *rest) for name, (doc, fields, *rest) in list(CASES.items())})
CASES.update({f"legacy_{name}": (doc, dict(fields, unladen_in_lanes=False, shuffle_helpers=False, **EDGE), *rest)
              for name, (doc, fields, *rest) in CASES.items() if not name.startswith("edge_")})
