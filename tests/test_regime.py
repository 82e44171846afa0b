"""The regime report: its counters in the simulator, the sampler, the trend test and
``python -m fc_harness.regime`` (tiny floors; the CLI runs on a local Ray)."""

import copy
import functools
import json
import math
import random

import pytest
import yaml
from helpers.floors import GOOD
from helpers.planners import greedy_plan

from fc_digout.plan import FREE, CostWeights
from fc_harness import regime
from fc_sim_node.floor import build_floor
from fc_sim_node.regime import RegimeSampler, interval_measures, storage_counts
from fc_sim_node.simulation import SimConfig, Simulation
from fc_sim_node.storage import NOT_STORED

SMALL = copy.deepcopy(GOOD)
SMALL["blocks"].update(rows=3, cols=4)
SMALL["floor"].update(width_cells=22, height_cells=19)
SMALL["stations"]["list"] = [{"id": f"S{i}", "position": [3 + 5 * i, 0]} for i in range(4)]
BIG_BLOCKS = copy.deepcopy(SMALL)   # 4 x 4 blocks: inner cells at depth 1
BIG_BLOCKS["blocks"].update(size_cells=4, rows=2, cols=3)
BIG_BLOCKS["floor"].update(width_cells=22, height_cells=20)


def sim_on(doc, gamma=2.0, **fields):
    planner = functools.partial(greedy_plan, weights=CostWeights(gamma=gamma))
    return Simulation(build_floor(doc, "small.yaml"), SimConfig(**{"aging_s": 0.0, **fields}), planner)


def crowded():
    """The golden congested case: 60 robots on the small floor, rho 6."""
    return sim_on(SMALL, gamma=0.0, robots=60, seed=5, rho=6.0, deadlock_timeout_s=30.0)


# --- the counters ------------------------------------------------------------------------------------------------

def test_crossing_waits_are_counted_on_a_crowded_floor_and_match_the_queues():
    sim = crowded()
    m = sim.metrics
    sim.run_until(0.0)   # the requests issued at start are dispatched at 0
    area, last_t = 0.0, 0.0
    while sim.next_event_time() <= 1200.0:
        t = sim.next_event_time()
        area += m.crossing_waiting * (t - last_t)   # the integrand held since the last event time
        sim.run_until(t)
        last_t = t
        assert m.crossing_waiting == sum(len(seg.waiters) for seg in sim.lanes.segments)
    totals = m.regime_totals()
    assert totals.crossing_waits > 50 and m.deadlock_recoveries > 0
    assert totals.crossing_wait_s == pytest.approx(area, rel=1e-9) and area > 0
    # each wait lasts at most the back-off timeout, so the area is bounded by it
    assert 0 < totals.crossing_wait_s <= totals.crossing_waits * 30.0 + 1e-6
    assert totals.robots_waiting_at_crossings == m.crossing_waiting


def test_the_first_dispatches_by_hand():
    """The requests issued at 0 are dispatched at 0, one per block (a plan locks its block), so each of
    those waited nothing; the others wait for their block."""
    sim = sim_on(SMALL, robots=30, seed=1, rho=1.0)
    blocks = [sim.storage.pod_block[req.pod] for req in sim.stations.pending]
    assert len(blocks) == 8 and all(req.t_issued == 0.0 for req in sim.stations.pending)
    sim.run_until(0.0)
    m = sim.metrics
    assert m.dispatches == len(set(blocks)) == m.plans_started < len(blocks)
    assert m.dispatch_wait_s == 0.0
    sim.run_until(60.0)
    assert m.dispatches > len(set(blocks)) and m.dispatch_wait_s > 0.0


@pytest.mark.source
def test_dispatch_wait_is_issue_to_plan_start_per_request():
    sim = crowded()
    seen = []
    start = sim.digouts._start_plan

    def recording(req):
        ok = start(req)
        if ok:
            seen.append(sim.now - req.t_issued)
        return ok

    sim.digouts._start_plan = recording
    windows = []
    for t in range(60, 1201, 60):
        sim.run_until(t - 1e-7)          # just before the window at t closes
        windows.append(sim.metrics.regime_window())
        sim.run_until(float(t))
    totals = sim.metrics.regime_totals()
    assert len(seen) == totals.dispatches == sim.metrics.plans_started > 100
    assert all(w >= 0 for w in seen) and max(seen) > 0
    assert totals.dispatch_wait_s == pytest.approx(sum(seen))
    # the open window's counters add up to the run's (reset at each window close)
    assert sum(w.dispatches for w in windows) + sim.metrics.regime_window().dispatches == totals.dispatches
    assert sum(w.crossing_waits for w in windows) + sim.metrics.regime_window().crossing_waits == totals.crossing_waits
    assert sum(w.crossing_wait_s for w in windows) + sim.metrics.regime_window().crossing_wait_s == pytest.approx(
        totals.crossing_wait_s)


def test_sampling_changes_no_event():
    def trace_of(sample_every):
        events = []
        sim = Simulation(build_floor(SMALL, "small.yaml"), SimConfig(robots=40, seed=3, rho=4.0),
                         functools.partial(greedy_plan, weights=CostWeights(gamma=1.0)),
                         trace=lambda t, kind, a, b: events.append((t, kind, a, b)))
        sampler = RegimeSampler(sim) if sample_every else None
        t = 0.0
        windows = []
        while t < 900.0:
            t = min(t + (sample_every or 900.0), 900.0)
            windows += sim.run_until(t)
            if sampler:
                sampler.sample()
        summary = sim.summary()
        summary.pop("planner_ms")
        return events, windows, summary

    assert trace_of(7.0) == trace_of(None)


# --- the sampler -------------------------------------------------------------------------------------------------

def test_storage_counts_and_target_depths_match_a_direct_count():
    sim = sim_on(BIG_BLOCKS, robots=20, seed=4, rho=3.0)
    f, st = sim.floor, sim.storage
    n = f.size
    edge_per_block = n * n - (n - 2) ** 2
    sampler = RegimeSampler(sim)
    for t in range(60, 1801, 60):
        sim.run_until(float(t))
        s = sampler.sample()
        # from where the pods are (pod_block, pod_cell), not from the occupancy grid the sampler reads
        stored = [(b, k) for b, k in zip(st.pod_block, st.pod_cell) if b != NOT_STORED]
        on_edge = sum(1 for _, k in stored if k // n in (0, n - 1) or k % n in (0, n - 1))
        assert s["free_edge_cells"] == f.n_blocks * edge_per_block - on_edge
        assert s["free_inner_cells"] == f.n_blocks * (n - 2) ** 2 - (len(stored) - on_edge)
        assert s["free_edge_cells"] + s["free_inner_cells"] == sum(occ.count(FREE) for occ in st.occ)
        assert storage_counts(st, f)["reserved_cells"] == s["reserved_cells"]
        depths = [min(divmod(st.pod_cell[q.pod], n)[0], divmod(st.pod_cell[q.pod], n)[1],
                      n - 1 - st.pod_cell[q.pod] // n, n - 1 - st.pod_cell[q.pod] % n)
                  for q in sim.stations.pending if st.pod_block[q.pod] != NOT_STORED]
        assert s["pending"] == len(sim.stations.pending) and s["pending_stored"] == len(depths)
        if depths:
            assert s["target_depth_mean"] == pytest.approx(sum(depths) / len(depths))
            assert s["target_depth0_share"] == pytest.approx(depths.count(0) / len(depths))
            assert s["target_depth1_share"] == pytest.approx(depths.count(1) / len(depths))
        # the dispatcher's rule: a pod on its way in blocks only the requests whose plan needs its cells
        blocked = sum(1 for q in sim.stations.pending
                      if (b := st.pod_block[q.pod]) == NOT_STORED or st.locked[b] or q.id in st.awaiting_inbound[b]
                      or st.retry_at[b] > sim.now)
        assert s["pending_blocked"] == blocked
        assert sum(s[f"robots_{k}"] for k in ("idle", "fetch", "in_block", "dig_trip", "to_station", "at_station",
                                              "put_away")) == 20


def test_cell_depth_rings():
    five = build_floor(dict(SMALL, blocks=dict(SMALL["blocks"], size_cells=5, rows=2, cols=3, storage_density=0.8),
                            floor=dict(SMALL["floor"], width_cells=24, height_cells=19),
                            stations=dict(SMALL["stations"], list=[{"id": "A", "position": [3, 0]}])), "five.yaml")
    assert [five.depth[k] for k in range(5)] == [0, 0, 0, 0, 0]
    assert [five.depth[k] for k in (6, 7, 12, 18)] == [1, 1, 2, 1]
    four = build_floor(BIG_BLOCKS, "four.yaml")
    assert [four.depth[k] for k in (5, 6, 9, 10)] == [1, 1, 1, 1]
    assert four.neighbours[0] == (4, 1) and four.neighbours[5] == (1, 9, 4, 6)


def test_interval_measures_over_the_whole_run_equal_the_summary():
    sim = crowded()
    sampler = RegimeSampler(sim)
    first = sampler.sample()
    samples = [first]
    for t in (130.0, 400.0, 1000.0, 1800.0):   # uneven intervals
        sim.run_until(t)
        samples.append(sampler.sample())
    s = sim.summary()
    whole = interval_measures(first, samples[-1], sim.floor.lane_capacity, sim.stations.queue_limit)
    assert whole["throughput_per_h"] == pytest.approx(s["rate_per_hour"])
    assert whole["lane_occupancy"] == pytest.approx(s["lane_occupancy"])
    assert whole["station_utilisation"] == pytest.approx(s["station_utilisation"])
    assert whole["retrieval_time_s"] == pytest.approx(s["mean_retrieval_time_s"])
    assert whole["queue_fill"] == pytest.approx(s["mean_requests_outstanding"] / (4 * sim.stations.queue_limit))
    for name, share in s["robot_state_share"].items():
        assert whole[f"share_{name}"] == pytest.approx(share)
    assert whole["direct_lift_share"] == pytest.approx(s["direct_lifts"] / s["plans_started"])
    assert whole["digs_per_plan"] == pytest.approx(s["digs"] / (s["plans_started"] - s["direct_lifts"]))
    # the per-interval throughputs, weighted by their spans, add up to the whole
    spans = [(b["t_s"] - b["t0_s"], b["throughput_per_h"]) for b in samples[1:]]
    assert sum(d * r for d, r in spans) / sum(d for d, _ in spans) == pytest.approx(s["rate_per_hour"])
    assert samples[-1]["crossing_waits_per_min"] > 0 and samples[-1]["crossing_wait_robots"] > 0


# --- the trend test ----------------------------------------------------------------------------------------------

def _series(drift_per_h, noise, hours=8.0, every_h=1 / 6, seed=1):
    rng = random.Random(seed)
    t = [every_h * (k + 1) for k in range(round(hours / every_h))]
    return t, [1000.0 * (1 + drift_per_h * x) * (1 + rng.gauss(0, noise)) for x in t]


def test_trend_flags_a_drifting_series_and_passes_a_flat_noisy_one():
    t, y = _series(drift_per_h=0.03, noise=0.01)
    drifting = regime.trend(t, y, 0.0)
    assert not drifting["stationary"]
    lo, hi = drifting["ci95_pct_per_h"]
    assert lo < drifting["slope_pct_per_h"] < hi and 2.0 < drifting["slope_pct_per_h"] < 3.5
    assert drifting["last_vs_first_pct"] > 10
    for seed in range(1, 6):
        flat = regime.trend(*_series(drift_per_h=0.0, noise=0.01, seed=seed), 0.0)
        assert flat["stationary"], flat
        assert abs(flat["slope_pct_per_h"]) < 0.5 and flat["ci95_pct_per_h"][0] < 0 < flat["ci95_pct_per_h"][1]


def test_trend_slow_drift_and_step_and_edge_cases():
    # 1.5 %/h of drift is not stationary even without noise; a 5 % step half-way is caught by last vs first
    assert not regime.trend(*_series(0.015, 0.0), 0.0)["stationary"]
    t = [k / 6 for k in range(1, 49)]
    step = regime.trend(t, [1000.0 if x < 4 else 1050.0 for x in t], 0.0)
    assert not step["stationary"] and step["last_vs_first_pct"] == pytest.approx(5.0)
    assert regime.trend(t, [0.0] * len(t), 0.0)["stationary"]
    few = regime.trend([1.0, 2.0], [3.0, 3.0], 0.0)
    assert not few["stationary"] and math.isnan(few["slope_pct_per_h"])
    assert regime.trend(t, [math.nan] + [500.0] * 47, 0.0)["n"] == 47


def test_bottleneck_names_the_ranked_resource_nearest_one():
    def sample(t):
        return {"t_s": t, "t0_s": t - 60.0, "t_h": t / 3600, "station_utilisation": 0.6, "idle_share": 0.1,
                "lane_occupancy": 0.05, "queue_fill": 1.0, "pending_blocked_share": 1.0,
                "blocked_of_outstanding": 0.3, "crossing_wait_robots": 0.2, "dispatch_wait_s": 12.0}

    row = {"samples": [dict(sample(0.0), t0_s=0.0)] + [sample(60.0 * k) for k in range(1, 20)]}
    b = regime.bottleneck(row, warmup_min=5.0)
    assert b["binding"] == "robots" and b["utilisation"]["robots"] == pytest.approx(0.9)
    assert b["utilisation"]["queue_limit"] == 1.0  # listed, not ranked
    row["samples"] = [dict(s, station_utilisation=0.95) for s in row["samples"]]
    assert regime.bottleneck(row, warmup_min=5.0)["binding"] == "stations"


# --- the command -------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "tiny.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    return str(path)


@pytest.mark.parametrize("argv, message", [
    (["--map", "NO_SUCH_MAP"], "NO_SUCH_MAP"),
    (["--gamma", "1,x"], "--gamma '1,x': not a comma-separated list of numbers"),
    (["--gamma", "1,-2"], "gamma must be finite and >= 0"),
    (["--hours", "0.1", "--warmup-min", "6"], "must exceed --warmup-min 6"),
    (["--hours", "1", "--warmup-min", "50", "--every-min", "5"], "fewer than 3 samples after the warm-up"),
    (["--seeds", "a,b"], "--seeds 'a,b'"),
    (["--robots", "100000"], "robots"),
    (["--sim", "nope=1"], "no such SimConfig field"),
])
def test_bad_input_exits_2_before_anything_runs(tmp_path, tiny_map, capsys, argv, message):
    base = ["--map", tiny_map, "--robots", "5", "--out", str(tmp_path / "out")]
    with pytest.raises(SystemExit) as exit_:
        regime.main(base + argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def report(tmp_path_factory, tiny_map, local_ray):
    out = tmp_path_factory.mktemp("regime")
    argv = ["--map", tiny_map, "--robots", "8", "--rho", "2", "--gamma", "0,5", "--seeds", "1,2", "--hours", "0.5",
            "--every-min", "2", "--warmup-min", "4", "--jobs", "2", "--out", str(out)]
    regime.main(argv)
    return out, argv


def test_the_command_writes_json_md_png_and_resumes(report, capsys):
    out, argv = report
    data = json.loads((out / "tiny_8_rho2_regime.json").read_text())
    assert sorted(r["name"] for r in data["runs"]) == [f"regime_tiny_8_rho2_g{g}_s{s}" for g in (0, 5) for s in (1, 2)]
    for r in data["runs"]:
        assert [s["t_s"] for s in r["samples"]] == [120.0 * k for k in range(16)]
        assert set(r["trend"]) >= {"throughput_per_h", "free_edge_cells", "free_inner_cells",
                                   "throughput_stationary", "storage_stationary"}
        assert r["bottleneck"]["binding"] in regime.RANKED
        assert r["trend"]["throughput_per_h"]["n"] == 13   # intervals starting at or after 4 min
    assert set(data["hourly"]) == {"0", "5"}
    md = (out / "tiny_8_rho2_regime.md").read_text()
    assert "## gamma = 0 (2 seeds" in md and "## gamma = 5 (2 seeds" in md and "## Trend tests" in md
    assert "## Bottleneck" in md and md.count("| g5 s2 |") == 5   # 3 trend rows, flags, bottleneck
    assert (out / "tiny_8_rho2_regime.png").stat().st_size > 10_000
    assert len(list((out / "runs").glob("regime_*.json"))) == 4
    capsys.readouterr()
    regime.main(argv)   # everything saved: nothing runs again
    printed = capsys.readouterr().out
    assert "4 runs, 4 already done, 0 to run" in printed and "wrote" in printed


def test_the_figure_has_a_labelled_panel_per_measure_and_a_line_per_gamma(report):
    out, _ = report
    rows = json.loads((out / "tiny_8_rho2_regime.json").read_text())["runs"]
    fig = regime.plot(rows, None, "tiny", 4.0)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == [p[0] for p in regime.PANELS]
    for ax, (_, ylabel, quantities, _) in zip(axes, regime.PANELS):
        assert ax.get_xlabel() == "sim time (h)" and ax.get_ylabel() == ylabel
        labelled = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
        for _, qlabel, _ in quantities:
            want = [f"{qlabel}, gamma={g}" if qlabel else f"gamma={g}" for g in (0, 5)]
            assert [lab for lab in labelled if lab in want] == want
        assert len(labelled) == 2 * len(quantities)
        legend = ax.get_legend()
        assert legend is not None and [t.get_text() for t in legend.get_texts()] == labelled
        assert len(ax.get_lines()) == 3 * len(quantities) * 2   # a mean and two seeds per gamma and quantity
    # the throughput line of a gamma is the mean of its seeds' series
    ax = axes[0]
    mean_line = next(line for line in ax.get_lines() if line.get_label() == "gamma=5")
    seeds = [r for r in rows if r["gamma"] == 5]
    i = 5
    want = sum(r["samples"][i + 1]["throughput_per_h"] for r in seeds) / len(seeds)
    assert mean_line.get_ydata()[i] == pytest.approx(want)
    regime.pyplot().close(fig)
