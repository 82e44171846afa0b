"""The simulator node's run without ROS (fc_sim_node.runner): its states,
start-up waits, sync-point holds, pacing, stops and summary, through a fake
port and a fake wall clock."""

from __future__ import annotations

import functools

import pytest
from helpers.floors import SMALL
from helpers.planners import greedy_plan

from fc_digout.plan import CostWeights
from fc_sim_node import lifecycle
from fc_sim_node.floor import build_floor
from fc_sim_node.runner import PACE_POLL_S, POLL_S, SERVE_PERIOD_S, RunError, Runner, State
from fc_sim_node.simulation import SimConfig
from fc_sim_node.sync import CLOCK_HOLD_S, Facts

PLANNER = functools.partial(greedy_plan, weights=CostWeights(gamma=2.0))
PARAMS = {"planner_service": "/plan_digout", "startup_timeout_s": 5.0, "wait_for_subscribers": 1,
          "aged_floor_file": "", "checkpoint_file": "", "lockstep": False, "duration_s": 600.0,
          "clock_period_s": 60.0, "sync_period_s": 300.0, "floor_view_period_s": 0.0, "real_time_factor": 0.0,
          "sync_timeout_s": 30.0, "planner_timeout_s": 10.0, "hold": False}


class Port:
    """Records what the run does; the facts are set by the test."""

    def __init__(self, clock):
        self.clock, self.log = clock, []
        self.ready, self.subs, self.esc_stamp_s, self.hold, self.read = True, 1, -1.0, False, True

    def planner_ready(self):
        return self.ready

    def subscribers(self):
        return self.subs

    def facts(self):
        return Facts(self.esc_stamp_s, self.subs, self.hold)

    def resumed(self, resumed):
        self.log.append(("resumed", resumed.sim.now))

    def info(self, message):
        self.log.append(("info", message))

    def publish_windows(self, reports, stations):
        self.log.extend(("window", r.t_end) for r in reports)

    def publish_clock(self, t_s):
        self.log.append(("clock", t_s))

    def publish_view(self, t_s, sim):
        self.log.append(("view", t_s))

    def save_checkpoint(self, sim, loop):
        self.log.append(("checkpoint", loop["next_sync"]))

    def synced(self, t_sync):
        self.log.append(("synced", t_sync))

    def report_sync(self, message, error):
        self.log.append(("error" if error else "warn", round(self.clock.now - self.clock.t0, 6), message))

    def tuner(self):
        return "/esc_tuner_node (/esc/state)"

    def publish_summary(self, sim, incomplete, run_wall_s):
        self.log.append(("summary", incomplete))

    def summary_read(self):
        return self.read

    def wait_acked(self):
        self.log.append(("acked",))

    def ok(self):
        return True


class Clock:
    def __init__(self):
        self.now = self.t0 = 1000.0

    def __call__(self):
        return self.now


def _runner(**params):
    clock = Clock()
    port = Port(clock)
    p = {**PARAMS, **params}
    config = SimConfig(robots=10, seed=3, rho=2.0, aging_s=0.0, window_s=60.0)
    run = Runner(port, lambda: p, build_floor(SMALL, "small.yaml"), config, PLANNER, resuming=False, run={},
                 aged={}, clock=clock)
    return run, port, clock, p


def _steps(run, clock, n=100_000, advance=0.0):
    """Step ``n`` times or until done, the wall clock moving by each step's wait (or ``advance``)."""
    waits = []
    for _ in range(n):
        if run.state is State.DONE:
            break
        wait = run.step()
        waits.append(wait)
        clock.now += wait if wait else advance
    return waits


def _kinds(port, *kinds):
    return [e for e in port.log if e[0] in kinds]


def test_a_fast_run_ticks_to_its_end_publishes_its_summary_and_is_done():
    run, port, clock, _ = _runner()
    waits = _steps(run, clock, advance=0.001)
    assert run.state is State.DONE and run.finished and run.incomplete() is None
    assert _kinds(port, "clock") == [("clock", 0.0)] + [("clock", 60.0 * i) for i in range(1, 11)]
    assert [e[1] for e in _kinds(port, "window")] == [60.0 * i for i in range(1, 11)]
    assert port.log[-2:] == [("summary", None), ("acked",)]
    served = [w for w in waits if w == 0.0]
    assert 1 <= len(served) < len(waits) and all(w in (None, 0.0) for w in waits), "fast: served, never waited"


def test_callbacks_are_served_every_serve_period_between_ticks():
    run, port, clock, _ = _runner(duration_s=6000.0, clock_period_s=1.0)
    run.step()  # started
    waits = _steps(run, clock, n=2000, advance=SERVE_PERIOD_S / 4)
    served = [i for i, w in enumerate(waits) if w == 0.0]
    assert [b - a for a, b in zip(served, served[1:])] == [4] * (len(served) - 1)


def test_the_start_waits_for_the_planner_then_the_subscribers_each_within_the_timeout():
    run, port, clock, _ = _runner()
    port.ready, port.subs = False, 0
    assert run.step() == POLL_S and run.sim is not None and run.state is State.STARTING
    clock.now += 4.0
    port.ready = True
    assert run.step() == POLL_S, "now waiting for the subscribers"
    clock.now += 5.5
    with pytest.raises(RunError, match=r"^1 subscribers on /throughput did not appear within 5 s$"):
        run.step()
    run, port, clock, _ = _runner()
    port.ready = False
    run.step()
    clock.now += 5.01
    with pytest.raises(RunError, match=r"^planner service /plan_digout not available within 5 s$"):
        run.step()


def test_aging_here_waits_for_the_planner_before_building():
    clock = Clock()
    port = Port(clock)
    port.ready = False
    config = SimConfig(robots=10, seed=3, rho=2.0, aging_s=600.0)
    run = Runner(port, lambda: PARAMS, build_floor(SMALL, "small.yaml"), config, PLANNER, resuming=False, run={},
                 aged={}, clock=clock)
    assert port.log == [("info", "aging the floor for 600 sim s (planner /plan_digout)")]
    assert run.step() == POLL_S and run.sim is None
    clock.now += 6.0
    with pytest.raises(lifecycle.CannotStart, match="aging the floor needs the planner, and /plan_digout did not "
                                                    r"come within 5 s \(aging_s:=0 starts without it\)"):
        run.step()


def test_lockstep_holds_each_sync_point_until_released_and_checkpoints_first(tmp_path):
    run, port, clock, _ = _runner(lockstep=True, checkpoint_file=str(tmp_path / "ckpt"))
    _steps(run, clock, n=50, advance=0.001)
    assert run.state is State.HELD and run.sim.now == 300.0
    assert _kinds(port, "checkpoint") == [("checkpoint", 300.0)]
    clock.now += 1.0
    run.step()
    assert _kinds(port, "clock")[-1] == ("clock", 300.0), "/clock again while held"
    port.esc_stamp_s, port.hold = 300.0, True
    run.step()
    assert run.state is State.HELD, "hold keeps it"
    port.hold = False
    run.step()
    assert run.state is State.RUNNING and _kinds(port, "synced") == [("synced", 300.0)]
    port.esc_stamp_s = 600.0
    (tmp_path / "ckpt").write_text("")  # the run's end removes its checkpoint
    _steps(run, clock, advance=0.001)
    assert run.finished and not (tmp_path / "ckpt").exists()
    assert _kinds(port, "synced") == [("synced", 300.0), ("synced", 600.0)], "the run's end is a sync point too"
    assert _kinds(port, "checkpoint") == [("checkpoint", 300.0), ("checkpoint", 600.0)]


def test_a_silent_tuner_is_warned_about_every_planner_timeout_and_stops_the_run_at_sync_timeout():
    run, port, clock, _ = _runner(lockstep=True, sync_timeout_s=30.0, planner_timeout_s=10.0)
    while run.state is not State.HELD:
        run.step()
    t_held = clock.now
    with pytest.raises(RunError) as err:
        for _ in range(10_000):
            clock.now += run.step() or 0.0
    why = "tuner /esc_tuner_node (/esc/state) sent no state for sync point t=300 s"
    assert str(err.value) == f"{why} within 30 s (sync_timeout_s); stopping the run"
    reports = [(kind, round(t - (t_held - clock.t0)), m) for kind, t, m in _kinds(port, "warn", "error")]
    assert reports == [("warn", 10, f"{why}, after 10 s"), ("warn", 20, f"{why}, after 20 s"), ("error", 30, why)]
    clocks = [e for e in _kinds(port, "clock") if e[1] == 300.0]
    assert len(clocks) == pytest.approx(30.0 / CLOCK_HOLD_S + 1, abs=2), "/clock every CLOCK_HOLD_S"


def test_a_stop_ends_the_run_where_it_is_with_its_summary():
    run, port, clock, _ = _runner(duration_s=6000.0)
    _steps(run, clock, n=20, advance=0.001)
    run.stop("SIGINT")
    run.stop("SIGTERM")
    port.read = False  # a stop does not wait for the summary's readers
    _steps(run, clock, n=5)
    assert run.state is State.DONE and not run.finished
    summary = _kinds(port, "summary")
    assert summary == [("summary", f"stopped by SIGINT at t={run.sim.now:g} s, before the end of the run "
                                   "(duration_s 6000): the run is incomplete")]


def test_a_stop_before_the_run_starts_publishes_nothing():
    run, port, clock, _ = _runner()
    port.subs = 0
    run.step()
    run.stop("SIGTERM")
    assert run.step() is None and run.state is State.DONE
    assert not _kinds(port, "summary", "clock")
    assert not run.before_sim and run.incomplete().startswith("stopped by SIGTERM at t=0 s")


def test_a_stop_before_the_simulation_exists_is_told_apart():
    run, port, clock, _ = _runner()
    run.stop("SIGINT")
    assert run.before_sim
    assert run.step() is None and run.state is State.DONE and run.sim is None


def test_the_end_waits_for_the_summarys_readers_within_the_startup_timeout():
    run, port, clock, _ = _runner(duration_s=60.0)
    port.read = False
    waits = _steps(run, clock, advance=0.001)
    assert run.state is State.DONE and port.log[-1] == ("acked",)
    assert sum(w for w in waits if w) == pytest.approx(5.0, abs=2 * POLL_S)


def test_live_mode_waits_for_each_instant_and_reanchors_at_a_new_rate():
    run, port, clock, p = _runner(real_time_factor=60.0)
    run.step()  # started at wall 1000
    start = clock.now
    waits = []
    while not _kinds(port, "window"):
        waits.append(run.step())
        clock.now += waits[-1] or 0.0
    assert clock.now - start == pytest.approx(1.0) and max(waits) == PACE_POLL_S, "60 sim s at 60x: 1 wall s"
    p["real_time_factor"] = 6.0
    run.parameters_set({"real_time_factor": 6.0})
    t0 = clock.now
    while len(_kinds(port, "window")) < 2:
        clock.now += run.step() or 0.0
    assert clock.now - t0 == pytest.approx(10.0)


def test_a_tunable_set_at_run_time_reaches_the_simulation_once_it_exists():
    run, _, _, _ = _runner()
    run.parameters_set({"rho": 3.0})
    assert run.sim is None, "before the simulation exists nothing is set (a resume sets its own values)"
    run.step()
    run.parameters_set({"rho": 3.0, "hold": True})
    assert run.sim.rho == 3.0
