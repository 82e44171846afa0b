"""The simulator node's ROS parameters, and what the node and fc-run derive
from them (the scenario's events, the settings an aged floor must share)."""

from __future__ import annotations

from fc_ros.params import ParamSpec, tunable_spec
from fc_sim_node.config import BLOCK_CONFLICTS, INITIAL_FLOORS, MODEL_OPTIONS, PUTAWAY_NAMES
from fc_sim_node.simulation import ScenarioEvent, SimConfig
from fc_tunables import TUNABLES

PARAMS = (
    ParamSpec("map", "MAP1", "Map name (MAP1, MAP2, MAP1_N1) or path to a map YAML", read_only=True),
    ParamSpec("robots", 300, "Number of robots", 1, 100_000, read_only=True),
    ParamSpec("seed", 1, "Random seed of the run", 0, 2**31 - 1, read_only=True),
    ParamSpec("duration_s", 28_800.0, "Sim seconds to run; 0 runs until stopped", 0.0, 1e8, read_only=True),
    tunable_spec(TUNABLES["rho"]),
    ParamSpec("real_time_factor", 1.0, "Sim seconds per wall second; 0 runs as fast as possible", 0.0, 1e6),
    ParamSpec("lockstep", False, "Hold sim time at each sync point until /esc/state for it arrives", read_only=True),
    ParamSpec("sync_period_s", 300.0, "Sim seconds between lockstep sync points", 1.0, 86_400.0, read_only=True),
    ParamSpec("sync_timeout_s", 60.0, "Wall seconds to wait at a sync point before stopping with an error",
              0.1, 86_400.0),
    ParamSpec("window_s", 60.0, "Sim seconds per throughput window", 1.0, 3600.0, read_only=True),
    ParamSpec("clock_period_s", 1.0, "Sim seconds between /clock messages", 0.01, 3600.0, read_only=True),
    ParamSpec("planner_service", "/plan_digout", "PlanDigout service to ask for digouts", read_only=True),
    ParamSpec("planner_timeout_s", 10.0, "Wall seconds to wait for a plan before asking again", 0.1, 3600.0),
    ParamSpec("planner_outage_s", 120.0, "Wall seconds without a plan after which the run stops", 0.1, 86_400.0),
    ParamSpec("checkpoint_file", "", "File to save the simulation to at each sync point, and resume from",
              read_only=True),
    ParamSpec("startup_timeout_s", 60.0, "Wall seconds to wait for the planner and the subscribers at start",
              0.1, 86_400.0, read_only=True),
    ParamSpec("run_id", "", "Run id stamped on /throughput; /esc/state of another run id is ignored "
              "('': stamps none, takes any)", read_only=True),
    ParamSpec("hold", False, "Lockstep: hold sim time at the next sync point while true (fc-run sets it "
              "while a respawned recorder subscribes)"),
    ParamSpec("wait_for_subscribers", 0, "Start once /throughput has this many subscribers", 0, 100, read_only=True),
    ParamSpec("logout_fraction", 0.0, "Fraction of stations that log off (RQ4); 0 = none", 0.0, 1.0, read_only=True),
    ParamSpec("logout_time_s", -1.0, "When they log off; < 0 draws it uniformly in 150-250 min", -1.0, 1e8,
              read_only=True),
    ParamSpec("login_time_s", -1.0, "When they log back on; < 0 never", -1.0, 1e8, read_only=True),
    ParamSpec("floor_view_period_s", 0.0, "Sim seconds between /floor_markers messages; 0 = off",
              0.0, 86_400.0, read_only=True),
    ParamSpec("unladen_in_lanes", True, "Model: unladen robots drive between blocks through the lanes",
              read_only=True),
    ParamSpec("shuffle_helpers", True, "Model: a helper robot does a shuffled put-away's shifts", read_only=True),
    ParamSpec("zipf_s", 0.5, "Model: skew of pod demand (Zipf exponent over pod popularity)", 0.0, 5.0,
              read_only=True),
    ParamSpec("putaway", SimConfig.putaway, "Model: where put-away lowers a pod: edge cell, deepest reachable "
              "cell, or by popularity (fast movers near the edge)", read_only=True, choices=PUTAWAY_NAMES),
    ParamSpec("block_conflicts", SimConfig.block_conflicts, "Model: a plan and put-aways share a block where "
              "their cells do not meet (cells), or keep out of each other's block (block)", read_only=True,
              choices=BLOCK_CONFLICTS),
    ParamSpec("aging_s", 0.0, "Model: sim seconds the floor has worked at the run's settings before t = 0 (the "
              "run goes on from the floor, fleet and requests that work left). Without aged_floor_file the node "
              "ages it at start-up, asking the planner, before it answers its services; fc-run ages it ahead "
              "(4 h unless --sim aging_s)", 0.0, 1e6, read_only=True),
    ParamSpec("aged_floor_file", "", "The run's start, aged aging_s ahead at this run's settings (a checkpoint "
              "file; fc-run writes it); '' = none", read_only=True),
    ParamSpec("require_full_run", False, "A run a signal stops before duration_s exits 3, an error (fc-run sets "
              "it); false: it exits 0 with the summary of what it ran", read_only=True),
    ParamSpec("initial_floor", SimConfig.initial_floor, "Model: pods at start stand as the put-away policy "
              "stows them (stowed) or at random cells (random)", read_only=True, choices=INITIAL_FLOORS),
)


AGED_FLOOR_KEYS = ("map", "robots", "seed", "window_s", "logout_fraction", "logout_time_s", "login_time_s",
                   *MODEL_OPTIONS)
"""The simulator parameters an aged floor file must have been aged at (not
rho: it was the run's initial rho, and a respawned simulator is started
with the value the tuner set since)."""


def aged_floor_settings(p: dict) -> dict:
    """The settings an aged floor for parameters ``p`` is aged at (``AGED_FLOOR_KEYS``)."""
    return {k: p[k] for k in AGED_FLOOR_KEYS}


RUN_KEYS = (*AGED_FLOOR_KEYS, "duration_s", "lockstep", "sync_period_s", "clock_period_s")
"""The settings a checkpoint must share with the run that resumes it."""


def run_settings(p: dict) -> dict:
    """The settings of parameters ``p`` a checkpoint is saved with and resumed at (``RUN_KEYS``)."""
    return {k: p[k] for k in RUN_KEYS}


def scenario_events(p: dict) -> list[ScenarioEvent]:
    """Station logout/login events from the node's parameters."""
    if p["logout_fraction"] <= 0.0:
        return []
    t_out = p["logout_time_s"]
    events = [ScenarioEvent("logout", p["logout_fraction"], t_out if t_out >= 0 else None)]
    if p["login_time_s"] >= 0:
        events.append(ScenarioEvent("login", 1.0, p["login_time_s"]))
    return events
