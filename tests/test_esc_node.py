"""esc_tuner_node as a process against a stand-in target node and a
throughput publisher in the test: it sets parameters through the standard
service, publishes its state, ignores bad input, and resumes after SIGKILL."""

from __future__ import annotations

import math
import signal
import time

import pytest
from helpers.tuner_node import Floor, drain, tuner_process

pytestmark = pytest.mark.ros


@pytest.fixture
def floor(rclpy_context):
    """A Floor, destroyed after the test: its transient-local history must not
    reach the next test's tuner."""
    f = Floor(rclpy_context)
    yield f
    f.executor.shutdown()
    f.node.destroy_node()


def _plant(gamma):
    """Completions per minute, concave in gamma with its peak at 12."""
    return int(round(100.0 - 0.5 * (gamma - 12.0) ** 2))


def test_tuner_sets_publishes_ignores_bad_input_and_resumes(floor, start_tuner, tmp_path):
    state_file = tmp_path / "esc.json"
    tuner = start_tuner(state_file)
    floor.spin_until(lambda: floor.gamma() == 8.0)  # theta_0 set before listening
    floor.spin_until(lambda: floor.pub.get_subscription_count() >= 1)
    t = 0.0
    for _ in range(6):
        t += 60.0
        state = floor.step(t, _plant(floor.gamma()))
        assert state.parameters[0].set_ok, state.parameters[0].reason
        assert floor.gamma() == pytest.approx(state.parameters[0].applied_raw)
    # NaN and stale windows change nothing and publish nothing: the next state, for the
    # valid window sent after them on the same topic, is the next update and measures it alone.
    n = len(floor.states)
    floor.window(t + 60.0, 0, rate=math.nan)
    floor.window(t - 60.0, 99)
    t += 60.0
    state = floor.step(t, 70)
    assert len(floor.states) == n + 1
    assert state.update_index == floor.states[-2].update_index + 1
    assert state.throughput == pytest.approx(70 * 60.0)
    assert "ignoring" in drain(tuner)

    # SIGKILL, restart: it resumes where it was.
    sent, before = list(floor.states), floor.states[-1]
    tuner.send_signal(signal.SIGKILL)
    tuner.wait(10)
    assert before.parameters[0].applied_raw != 8.0  # so a restart from theta_0 would show
    n = len(floor.states)
    tuner = start_tuner(state_file)
    floor.spin_until(lambda: floor.gamma() == pytest.approx(before.parameters[0].applied_raw))
    # It publishes its last states again, as they were, oldest first: a tuner killed between
    # saving and publishing one would otherwise leave that update without its throughput, and
    # a recorder respawned just before would miss those it had not got from the killed one.
    floor.spin_until(lambda: len(floor.states) >= n + len(sent))
    again = floor.states[n:]
    assert len(again) == len(sent)
    assert [(m.header.stamp, m.update_index, m.throughput, m.parameters) for m in again] == \
        [(m.header.stamp, m.update_index, m.throughput, m.parameters) for m in sent]
    t += 60.0
    floor.spin_until(lambda: floor.pub.get_subscription_count() >= 1)
    after = floor.step(t, _plant(floor.gamma()))
    assert after.update_index == before.update_index + 1
    assert abs(after.parameters[0].theta_hat - before.parameters[0].theta_hat) < 0.05




def test_passive_tuner_sets_nothing(floor, start_tuner, tmp_path):
    start_tuner(tmp_path / "esc.json", extra={"active": "false"})
    floor.spin_until(lambda: floor.pub.get_subscription_count() >= 1)
    for i in range(1, 4):
        floor.step(60.0 * i, 50)
    assert floor.gamma() == 0.0
    assert all(not s.active and s.parameters[0].applied_raw == 8.0 for s in floor.states)
    assert floor.states[-1].throughput == pytest.approx(3000.0)


def test_missing_window_holds_the_update(floor, start_tuner, tmp_path):
    start_tuner(tmp_path / "esc.json", extra={"dt_s": "120.0"})
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1)
    for t in (60.0, 180.0, 240.0):  # the window ending at 120 s never comes
        floor.window(t, 80)
    floor.spin_until(lambda: len(floor.states) >= 2)
    held, updated = floor.states[0], floor.states[1]
    assert held.header.stamp.sec == 120 and math.isnan(held.throughput)
    assert not held.parameters[0].set_ok and "missing" in held.parameters[0].reason
    assert updated.header.stamp.sec == 240 and updated.parameters[0].set_ok
    assert updated.throughput == pytest.approx(80 * 60.0)


def test_a_window_straddling_the_update_time_is_not_counted(floor, start_tuner, tmp_path):
    # Its retrievals were partly made under the previous parameters: the interval is short and holds.
    start_tuner(tmp_path / "esc.json", extra={"dt_s": "120.0"})
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1)
    floor.window(60.0, 80)
    floor.window(120.0, 80)
    floor.window(150.0, 500)  # [90, 150] straddles the update at 120 s
    floor.window(240.0, 80, length_s=90.0)
    floor.spin_until(lambda: len(floor.states) >= 2)
    updated, held = floor.states[0], floor.states[1]
    assert updated.header.stamp.sec == 120 and updated.throughput == pytest.approx(160 * 30.0)
    assert held.header.stamp.sec == 240 and math.isnan(held.throughput)
    assert not held.parameters[0].set_ok and "missing" in held.parameters[0].reason
    assert floor.gamma() == pytest.approx(updated.parameters[0].applied_raw)


def test_rejected_set_is_reported_and_the_tuner_goes_on(floor, start_tuner, tmp_path):
    # theta_0 = 14.5 is accepted; the dither (up to +2) pushes gamma past the stand-in's limit of 15.
    tuner = start_tuner(tmp_path / "esc.json", extra={"gamma.initial": "14.5"})
    floor.spin_until(lambda: floor.gamma() == 14.5 and floor.pub.get_subscription_count() >= 1)
    for i in range(1, 9):
        floor.step(60.0 * i, 90)
    rejected = [s for s in floor.states if not s.parameters[0].set_ok]
    assert rejected and all(s.parameters[0].reason == "too high" for s in rejected)
    assert all(s.parameters[0].applied_raw > 15.0 for s in rejected)
    assert floor.gamma() <= 15.0  # the stand-in kept its last accepted value
    assert len(floor.states) == 8  # every update published, rejected or not
    assert "rejected: too high" in drain(tuner)


def test_no_initial_value_starts_at_the_default_on_the_given_range(floor, start_tuner, tmp_path):
    # A map's range set at start-up and no theta_0: gamma starts at 0.4 of [0.5, 5.5], not at the global 8.
    start_tuner(tmp_path / "esc.json", extra={"gamma.initial": None, "gamma.lower": "0.5", "gamma.upper": "5.5"})
    floor.spin_until(lambda: floor.gamma() != 0.0 and floor.pub.get_subscription_count() >= 1)
    assert floor.gamma() == pytest.approx(2.5)


def test_a_tuner_with_a_run_id_takes_only_its_runs_windows_and_stamps_its_states(floor, start_tuner, tmp_path):
    tuner = start_tuner(tmp_path / "esc.json", {"run_id": "run_a"})
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1)
    first = floor.step(60.0, 80, run_id="run_a")
    assert first.run_id == "run_a" and first.update_index == 1
    floor.window(120.0, 10, run_id="run_b")  # another run's simulator on the domain
    floor.window(120.0, 20)                   # a simulator started without a run id
    second = floor.step(120.0, 81, run_id="run_a")
    assert second.update_index == 2 and second.throughput == pytest.approx(81 * 60.0)
    assert [s.header.stamp.sec for s in floor.states if s.update_index > 0] == [60, 120]
    out = drain(tuner)
    assert "ignoring /throughput of run 'run_b': this run is 'run_a'" in out
    assert out.count("ignoring /throughput of run 'run_b'") == 1, "one warning per foreign run"


def _wait_output(proc, text, timeout_s=20.0) -> str:
    """The tuner's output up to and including ``text``, waiting for it."""
    out, deadline = "", time.monotonic() + timeout_s
    while text not in out:
        assert time.monotonic() < deadline, f"{text!r} not printed; got {out!r}"
        out += drain(proc)
    return out


def _operator_sets(floor, value):
    """Someone other than the tuner sets gamma, as `ros2 param set` does (the owner publishes the event)."""
    from rclpy.parameter import Parameter

    assert floor.node.set_parameters([Parameter("gamma", value=value)])[0].successful


def _started(floor, start_tuner, tmp_path, policy):
    tuner = start_tuner(tmp_path / "esc.json", extra={"manual_override": policy})
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1)
    for i in range(1, 4):
        floor.step(60.0 * i, _plant(floor.gamma()))
    return tuner


def test_an_operators_set_holds_the_tuner_until_it_is_handed_back(floor, start_tuner, tmp_path, rclpy_context):
    tuner = _started(floor, start_tuner, tmp_path, "hold")
    _operator_sets(floor, 4.5)
    assert "/stand_in gamma set to 4.5 by someone else: holding" in _wait_output(tuner, "holding")
    for i in range(4, 7):
        state = floor.step(60.0 * i, _plant(floor.gamma()))
        assert not state.parameters[0].set_ok and "manual override" in state.parameters[0].reason
        assert floor.gamma() == 4.5, "held: the operator's value stays"
    from std_srvs.srv import Trigger

    client = floor.node.create_client(Trigger, "/esc_tuner_node/resume")
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    floor.spin_until(future.done)
    assert future.result().success, future.result().message
    state = floor.step(420.0, _plant(floor.gamma()))
    assert state.parameters[0].set_ok
    assert floor.gamma() == pytest.approx(state.parameters[0].applied_raw) and floor.gamma() != 4.5


def test_recenter_restarts_the_estimate_at_the_operators_value(floor, start_tuner, tmp_path):
    tuner = _started(floor, start_tuner, tmp_path, "recenter")
    before = floor.states[-1].parameters[0]
    assert before.theta_hat == pytest.approx(0.4, abs=0.05)  # near theta_0 = 8 of [0, 20]
    _operator_sets(floor, 4.5)
    _wait_output(tuner, "theta_hat restarts there")
    state = floor.step(240.0, _plant(floor.gamma()))
    p = state.parameters[0]
    assert p.set_ok and p.theta_hat == pytest.approx(4.5 / 20.0, abs=0.01)
    assert floor.gamma() == pytest.approx(p.applied_raw) and abs(p.applied_raw - 4.5) <= 0.1 * 20.0 + 0.1


def test_ignore_lets_the_next_update_overwrite_the_operator(floor, start_tuner, tmp_path):
    tuner = _started(floor, start_tuner, tmp_path, "ignore")
    theta = floor.states[-1].parameters[0].theta_hat
    _operator_sets(floor, 4.5)
    _wait_output(tuner, "manual_override ignore")
    state = floor.step(240.0, _plant(floor.gamma()))
    assert state.parameters[0].set_ok and floor.gamma() == pytest.approx(state.parameters[0].applied_raw)
    assert abs(state.parameters[0].theta_hat - theta) < 0.05, "the estimate did not jump to the operator's value"
    assert floor.gamma() != 4.5


def test_the_tuners_own_sets_are_not_overrides(floor, start_tuner, tmp_path):
    tuner = _started(floor, start_tuner, tmp_path, "hold")
    assert all(s.parameters[0].set_ok for s in floor.states)
    assert "someone else" not in drain(tuner)


def test_recenter_is_refused_for_a_tuner_without_a_centre(tmp_path):
    proc = tuner_process(tmp_path / "esc.json", {"method": "bandit", "manual_override": "recenter"})
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "manual_override recenter needs a tuner with a centre (esc, spsa), not 'bandit'" in out


def test_an_initial_value_its_node_rejects_stops_the_tuner_before_it_listens(floor, tmp_path):
    proc = tuner_process(tmp_path / "esc.json", {"gamma.initial": "18.0"})  # the stand-in takes at most 15
    floor.spin_until(lambda: proc.poll() is not None, timeout_s=60.0)  # the stand-in answers meanwhile
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 2
    assert "esc_tuner_node: setting stand_in/gamma failed: too high" in out
    assert floor.gamma() == 0.0 and not floor.states


def test_a_node_that_never_comes_stops_the_tuner_naming_its_service(tmp_path):
    t0 = time.monotonic()
    proc = tuner_process(tmp_path / "esc.json", {"gamma.node": "nobody", "set_timeout_s": "1.0"})
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "esc_tuner_node: setting nobody/gamma failed: /nobody/set_parameters is not available" in out
    assert time.monotonic() - t0 < 30


def test_a_resumed_tuner_waits_for_its_subscribers_before_publishing_again(floor, start_tuner, tmp_path):
    """With ``wait_for_subscribers`` 2, a resumed tuner publishes its saved states again once
    a second reader of /esc/state (a respawned recorder, in fc-run) has matched it, or, with
    a warning, after ``wait_for_subscribers_s``."""
    import rclpy

    from fc_ros.qos import ESC_STATE_QOS
    from msgs_schema.msg import EscState

    state_file = tmp_path / "esc.json"
    tuner = start_tuner(state_file)
    floor.spin_until(lambda: floor.gamma() == 8.0 and floor.pub.get_subscription_count() >= 1)
    for t in (60.0, 120.0):
        floor.step(t, _plant(floor.gamma()))
    waited = "/esc/state has 1 of its 2 subscribers (wait_for_subscribers)"

    # One reader only: it publishes again after wait_for_subscribers_s, saying so.
    tuner.send_signal(signal.SIGKILL)
    tuner.wait(10)
    n = len(floor.states)
    tuner = start_tuner(state_file, extra={"wait_for_subscribers": "2"})  # wait_for_subscribers_s 10 s
    _spin_or_say(floor, tuner, lambda: len(floor.states) >= n + 2, 60.0)
    tuner.send_signal(signal.SIGINT)
    assert waited in tuner.communicate(timeout=20)[0]

    # A second reader: it publishes again as soon as that one has matched, well before the timeout.
    n, late = len(floor.states), []
    reader = rclpy.create_node("late_reader", context=floor.node.context)
    reader.create_subscription(EscState, "/esc/state", late.append, ESC_STATE_QOS)
    floor.executor.add_node(reader)
    try:
        tuner = start_tuner(state_file, extra={"wait_for_subscribers": "2", "wait_for_subscribers_s": "60.0"})
        _spin_or_say(floor, tuner, lambda: len(floor.states) >= n + 2 and len(late) >= 2, 30.0)
        assert [m.update_index for m in late[-2:]] == [m.update_index for m in floor.states[n:n + 2]] == [1, 2]
        tuner.send_signal(signal.SIGINT)
        assert waited not in tuner.communicate(timeout=20)[0]
    finally:
        floor.executor.remove_node(reader)
        reader.destroy_node()


def _spin_or_say(floor, tuner, cond, timeout_s: float) -> None:
    """``floor.spin_until(cond)``; on a timeout, the failure carries the tuner's output."""
    try:
        floor.spin_until(cond, timeout_s=timeout_s)
    except AssertionError:
        tuner.send_signal(signal.SIGINT)
        raise AssertionError(f"timed out; the tuner said: {tuner.communicate(timeout=20)[0]}") from None
