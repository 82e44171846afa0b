"""ROS 2 adapter for the extremum-seeking tuner (and the tuners it is compared with).

Listens to ``/throughput``; every ``dt_s`` of sim time it runs one step of the
tuner chosen by ``method`` (:mod:`esc_tuner_node.tuners`; default ``esc``, the
law of :mod:`esc_tuner_node.esc`) on the mean throughput of the interval just
ended, sets the new values on their nodes through ``/<node>/set_parameters``
(the service ``ros2 param set`` calls), and, once every set is answered,
publishes ``/esc/state``. A passive tuner (``active:=false``, the fixed
policy) measures and publishes but sets nothing.

Tuned parameters are listed by name in ``tuned`` (default gamma and rho); each
has ``<name>.node``, ``.lower``, ``.upper``, ``.initial``, ``.omega`` and
``.integer`` (and ``.oracle``, the value the ``oracle`` method holds, required
with it). With ``state_file`` set, the tuner's state is saved after each
update and a restarted tuner resumes from it.

Windows it refuses, with a warning, before they reach the law or the state
file: NaN or negative throughput, and those :class:`esc_tuner_node.intake.WindowIntake`
refuses (ending more than one update period after sim time, stale, overlapping
one already taken, more retrievals than ``pick_capacity`` allows). A window
ending after sim time waits until sim time (``/clock``, with
``use_sim_time``) reaches it. Updates that hold (no law step, parameters
unchanged, state still published): an interval its windows do not cover
(:func:`esc_tuner_node.throughput.interval_throughput`: a missing window, or
one that straddles the interval's start), and a step the law refuses because
a value would not be finite (that state is not saved). More than
``lockstep.MAX_HELD_REPLAY`` intervals in a row with no window at all (windows resume
after a gap) are skipped in one hold, with one warning.

Operators: a tuned parameter set by anyone else (``ros2 param set``, a
Parameters panel) is seen on ``/parameter_events``: a change to a value
this tuner did not send (an event names the node whose parameter changed,
not who set it, so a value the tuner itself sent lately counts as its own).
It is logged, and ``manual_override`` says what follows (docs/esc.md
"Operators"): ``hold`` (the default) holds every update, setting nothing,
until ``~/resume`` (std_srvs/Trigger) is called; ``recenter`` restarts the
estimate (theta_hat) at the operator's value and goes on from there, a
bumpless transfer (esc and spsa only: the others have no centre to move);
``ignore`` goes on, so the next update sets the tuner's value again.

At start-up it refuses an unknown ``method``, ``oracle`` without an
``<name>.oracle`` for every tuned parameter, a ``state_file`` that is not a
valid state of its ``method`` for its ``tuned`` parameters, and ``-p`` names
it does not declare.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import deque
from pathlib import Path

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from std_srvs.srv import Trigger

from esc_tuner_node.esc import MAX_NOMINAL_WINDOWS, EscSettings, ParameterState, TunedParameter
from esc_tuner_node.intake import Refused, WindowIntake
from esc_tuner_node.lockstep import Step, UpdateSteps, step_from_record, step_record
from esc_tuner_node.tuned import DEFAULT_TUNED, omega_for
from esc_tuner_node.tuners import METHODS, Tuner, make_tuner, tuner_from_dict
from fc_bag.fsio import WriteError, write_atomic
from fc_ros.launch import StartupError, run_node
from fc_ros.params import ParamSpec, check_overrides, declare, start_overrides, values
from fc_ros.qos import ESC_STATE_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import to_msg, to_s
from fc_tunables import TUNABLES
from msgs_schema.msg import EscParameter, EscState, Throughput

OVERRIDE_POLICIES = ("hold", "recenter", "ignore")
"""What the tuner does when someone else sets a parameter it tunes (``manual_override``)."""
OWN_VALUES = 4
"""Values the tuner sent to a parameter lately that still count as its own when their event comes in."""

PARAMS = (
    ParamSpec("active", True, "Set the parameters (false: the fixed policy, measuring only)", read_only=True),
    ParamSpec("method", "esc", f"Tuner: {', '.join(METHODS)} (docs/esc.md)", read_only=True),
    ParamSpec("seed", 1, "Seed of the randomised tuners (spsa, bo)", 0, 2**31 - 1, read_only=True),
    ParamSpec("tuned", list(DEFAULT_TUNED), "Names of the tuned parameters", read_only=True),
    ParamSpec("dt_s", 300.0, "Update period (sim seconds)", 1.0, 86_400.0, read_only=True),
    ParamSpec("tau_h_s", 2520.0, "High-pass time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("tau_l_s", 1440.0, "Low-pass time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("gain", 0.0003, "Integrator gain k (normalised units per second)", 1e-9, 1.0, read_only=True),
    ParamSpec("amplitude", 0.10, "Dither amplitude as a fraction of each range", 1e-4, 0.5, read_only=True),
    ParamSpec("phase_delay_s", 0.0, "Demodulation phase compensation tau (s)", 0.0, 86_400.0, read_only=True),
    ParamSpec("warmup_s", 600.0, "Sim seconds excluded at the start", 0.0, 86_400.0, read_only=True),
    ParamSpec("nominal_throughput", 0.0, "Throughput scale (per hour); 0: the median of the first "
              "nominal_windows measurements after warm-up", 0.0, 1e9, read_only=True),
    ParamSpec("nominal_windows", 5, "Windows after warm-up whose median is the nominal throughput (when that is 0)",
              1, MAX_NOMINAL_WINDOWS, read_only=True),
    ParamSpec("adaptive_dither", False, "Shrink the dither as the gradient estimate settles", read_only=True),
    ParamSpec("dither_min_fraction", 0.2, "Adaptive dither: smallest amplitude, as a fraction of amplitude",
              0.01, 1.0, read_only=True),
    ParamSpec("dither_gradient_ref", 0.2, "Adaptive dither: gradient magnitude that keeps the full amplitude",
              1e-6, 1e3, read_only=True),
    ParamSpec("dither_tau_s", 3600.0, "Adaptive dither: decay time constant (s)", 1.0, 1e6, read_only=True),
    ParamSpec("run_id", "", "Run id stamped on /esc/state; /throughput of another run id is ignored "
              "('': stamps none, takes any)", read_only=True),
    ParamSpec("state_file", "", "JSON file to save the tuner's state to and resume from", read_only=True),
    ParamSpec("pick_capacity", 0.0, "Stations' pick capacity (per hour): windows with more than twice it are "
              "refused; 0 = no check", 0.0, 1e9, read_only=True),
    ParamSpec("manual_override", "hold", "When someone else sets a tuned parameter: hold (set nothing until "
              "~/resume), recenter (restart theta_hat at their value) or ignore (the next update overwrites it)",
              read_only=True, choices=OVERRIDE_POLICIES),
    ParamSpec("set_timeout_s", 10.0, "Wall seconds to wait for a set_parameters answer", 0.1, 3600.0),
)

CHECK_PERIOD_S = 0.2
"""Wall seconds between checks of unanswered parameter sets."""
RESEND_S = 1.0
"""Wall seconds after which an unanswered parameter set is sent again."""

def tuned_specs(name: str, n_tuned: int, bounds: tuple[float, float] | None = None) -> tuple[ParamSpec, ...]:
    """Per-parameter settings, defaulting to the registry's for a tunable
    (fc_tunables; another name must be given its node and range). ``bounds``:
    the ``lower``/``upper`` in use, on which a tunable's default theta_0 is
    placed (gamma: 0.4 of the range), so a range set at start-up without an
    ``initial`` starts inside it."""
    t = TUNABLES.get(name)
    node, (lower, upper), integer = (t.owner, t.tuning, t.integer) if t else ("", (0.0, 1.0), False)
    initial = t.initial_in(*(bounds or (lower, upper))) if t else 0.0
    where = "" if t is None or t.initial_fraction is None else f" (default: {t.initial_fraction:g} of [lower, upper])"
    omega = omega_for(name, n_tuned)
    return (
        ParamSpec(f"{name}.node", node, f"Node that owns {name}", read_only=True),
        ParamSpec(f"{name}.lower", lower, f"Lower bound of {name}", read_only=True),
        ParamSpec(f"{name}.upper", upper, f"Upper bound of {name}", read_only=True),
        ParamSpec(f"{name}.initial", initial, f"theta_0 of {name}, raw units{where}", read_only=True),
        ParamSpec(f"{name}.omega", omega, f"Dither frequency of {name} (rad/s)", 1e-7, 10.0, read_only=True),
        ParamSpec(f"{name}.integer", integer, f"Apply {name} rounded to an integer", read_only=True),
        ParamSpec(f"{name}.oracle", 0.0, f"Value of {name} the oracle method holds, raw units (required with it)",
                  read_only=True),
    )


def parameter_msg(s: ParameterState, set_ok: bool, reason: str) -> EscParameter:
    return EscParameter(
        node=s.node, name=s.name, lower=s.lower, upper=s.upper, omega=s.omega, theta_hat=s.theta_hat,
        dither=s.dither, amplitude=s.amplitude, applied=s.applied, applied_raw=s.applied_raw, high_passed=s.high_passed,
        demodulated=s.demodulated, gradient=s.gradient, set_ok=set_ok, reason=reason)


class EscTunerNode(Node):
    """Tunes parameters of other nodes from the throughput they produce."""

    def __init__(self, **kwargs):
        super().__init__("esc_tuner_node", **kwargs)
        declare(self, PARAMS)
        p = values(self, PARAMS)
        specs = []
        for name in p["tuned"]:
            bounds = [s for s in tuned_specs(name, len(p["tuned"])) if s.name.endswith((".lower", ".upper"))]
            declare(self, bounds)
            got = values(self, bounds)
            rest = [s for s in tuned_specs(name, len(p["tuned"]), (got[f"{name}.lower"], got[f"{name}.upper"]))
                    if s not in bounds]
            declare(self, rest)
            specs += bounds + rest
        check_overrides(self)  # before anything is set on other nodes
        self._p = p
        self._tuner = self._load_or_create(p, values(self, specs))
        self._steps = UpdateSteps(self._tuner, p["dt_s"], p["active"])  # the step rules (lockstep.py)
        self._intake = WindowIntake(self._steps.t_k, p["dt_s"], p["pick_capacity"], THROUGHPUT_QOS.depth)
        self._run = RunFilter(p["run_id"], lambda other: self.get_logger().warning(
            f"ignoring /throughput of run {other!r}: this run is {p['run_id']!r} "
            "(another run's simulator on this domain?)"))
        # node -> (future, param idx, first sent, request, last sent)
        self._pending: dict[str, tuple[object, list[int], float, SetParameters.Request, float]] = {}
        self._results: dict[int, tuple[bool, str]] = {}
        self._inflight: Step | None = None  # the update whose sets are pending
        self._stale = 0
        self._sent: dict[tuple[str, str], deque[float]] = {}  # (node, name) -> values this tuner set lately
        self._held_by = ""  # manual_override hold: why updates hold ('' = not held)
        if p["manual_override"] == "recenter" and not self._tuner.recenters:
            raise StartupError(f"manual_override recenter needs a tuner with a centre (esc, spsa), "
                               f"not {p['method']!r}")

        self._setters = {
            node: self.create_client(SetParameters, f"/{node}/set_parameters")
            for node in dict.fromkeys(tp.node for tp in self._tuner.params)
        }
        self._state_pub = self.create_publisher(EscState, "/esc/state", ESC_STATE_QOS)
        if p["active"]:
            self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                     qos_profile_parameter_events)
            self.create_service(Trigger, "~/resume", self._on_resume)
            self._apply_initial()
        if self._resumed and self._steps.t_k > 0:
            # The state of the last update, again, as it was published: the process this one
            # replaces may have saved it and died before publishing it, and a simulator in
            # lockstep waits for it.
            self._republish()
        self.create_subscription(Throughput, "/throughput", self._on_window, THROUGHPUT_QOS)
        # Each /clock message moves sim time on: windows that waited for it are checked then.
        self._clock_jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=False),
            post_callback=lambda _jump: self._take(*self._intake.release(self._sim_now())))
        self._last_check = time.monotonic()
        self.create_timer(CHECK_PERIOD_S, self._check_timeouts, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --- tuner state -------------------------------------------------------
    _resumed = False  # set when the tuner resumed from its state_file
    _published: dict | None = None  # the last /esc/state saved with the tuner's state (see _publish)

    def _load_or_create(self, p: dict, per_param: dict) -> Tuner:
        if p["method"] not in METHODS:
            raise StartupError(f"unknown method {p['method']!r}; choose from {', '.join(METHODS)}")
        path = p["state_file"]
        if path and Path(path).exists():
            try:
                saved = json.loads(Path(path).read_text())
                published = saved.pop("published", None) if isinstance(saved, dict) else None
                tuner = tuner_from_dict(saved, p["method"], p["tuned"])
                if published is not None:
                    step_from_record(published, len(tuner.params))  # checked now, used by _republish
                self._published = published
            except (OSError, ValueError) as err:
                raise StartupError(f"cannot resume from {path}: {err}") from err
            self.get_logger().info(f"resuming from {path} at t={tuner.t_s:g} s")
            self._resumed = True
            return tuner
        params = []
        for name in p["tuned"]:
            node = per_param[f"{name}.node"]
            if not node:
                raise StartupError(f"tuned parameter {name!r} needs {name}.node")
            params.append(TunedParameter(
                node=node, name=name, lower=per_param[f"{name}.lower"], upper=per_param[f"{name}.upper"],
                initial=per_param[f"{name}.initial"], omega=per_param[f"{name}.omega"],
                integer=per_param[f"{name}.integer"]))
        settings = EscSettings(
            dt_s=p["dt_s"], tau_h_s=p["tau_h_s"], tau_l_s=p["tau_l_s"], gain=p["gain"], amplitude=p["amplitude"],
            phase_delay_s=p["phase_delay_s"], warmup_s=p["warmup_s"],
            nominal_throughput=p["nominal_throughput"] or None, nominal_windows=p["nominal_windows"],
            adaptive_dither=p["adaptive_dither"],
            dither_min_fraction=p["dither_min_fraction"], dither_gradient_ref=p["dither_gradient_ref"],
            dither_tau_s=p["dither_tau_s"])
        given = start_overrides(self)
        oracle = {name: per_param[f"{name}.oracle"] for name in p["tuned"]
                  if f"{name}.oracle" in given}  # given at start-up (no default is valid)
        return make_tuner(p["method"], params, settings, p["seed"], oracle)

    def _save(self) -> None:
        """The tuner's state and the last /esc/state it published (``published``:
        what a restart publishes again) to ``state_file``, atomically; a write
        that fails (a full disk) is logged and the previous state stays."""
        path = self._p["state_file"]
        if not path:
            return
        try:
            write_atomic(path, json.dumps({**self._tuner.to_dict(), "published": self._published}))
        except WriteError as err:
            self.get_logger().error(f"state not saved: {err}")

    # --- setting parameters on other nodes ------------------------------------
    def _apply_initial(self) -> None:
        """Set theta_0 (or the resumed values) before listening, so the run starts consistent."""
        for node, client in self._setters.items():
            if not client.wait_for_service(timeout_sec=self._p["set_timeout_s"]):
                raise StartupError(f"/{node}/set_parameters is not available")
        self._send(self._tuner.states())
        deadline = time.monotonic() + self._p["set_timeout_s"]
        while self._pending and time.monotonic() < deadline:
            rclpy.spin_once(self, timeout_sec=0.05)
        for i, (ok, reason) in sorted(self._results.items()):
            if not ok:
                tp = self._tuner.params[i]
                raise StartupError(f"setting {tp.node}/{tp.name} failed: {reason}")
        if self._pending:
            raise StartupError(f"no answer from {', '.join(self._pending)} to set_parameters")

    def _send(self, states: list[ParameterState]) -> None:
        self._results = {}
        by_node: dict[str, list[int]] = {}
        for i, s in enumerate(states):
            by_node.setdefault(s.node, []).append(i)
            self._sent.setdefault((s.node, s.name), deque(maxlen=OWN_VALUES)).append(float(s.applied_raw))
        for node, idx in by_node.items():
            req = SetParameters.Request(parameters=[
                ParameterMsg(name=states[i].name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=float(states[i].applied_raw)))
                for i in idx])
            now = time.monotonic()
            self._pending[node] = (self._call(node, req), idx, now, req, now)

    def _call(self, node: str, req: SetParameters.Request):
        future = self._setters[node].call_async(req)
        future.add_done_callback(lambda f, node=node, req=req: self._on_set_done(node, req, f))
        return future

    def _on_set_done(self, node: str, req: SetParameters.Request, future) -> None:
        """The first answer to ``req`` (sent once or more) on ``node``; a late
        answer to an earlier update's set is not this update's."""
        entry = self._pending.get(node)
        if entry is None or entry[3] is not req or future.result() is None:
            return
        del self._pending[node]
        idx = entry[1]
        results = future.result().results
        for i, r in zip(idx, results):
            self._results[i] = (r.successful, r.reason)
            if not r.successful:
                tp = self._tuner.params[i]
                self.get_logger().warning(f"set {tp.node}/{tp.name} rejected: {r.reason}")
        self._finish_if_answered()

    def _check_timeouts(self) -> None:
        """Send again a set unanswered for ``RESEND_S`` (a respawned node never
        saw it; a set is idempotent, and the first answer is taken), and give
        up after ``set_timeout_s``. Time this process itself was not running
        (SIGSTOP, a stalled machine: the 0.2-s check came late) does not
        count: an answer that came in meanwhile is waiting to be taken."""
        now = time.monotonic()
        away, self._last_check = now - self._last_check - CHECK_PERIOD_S, now
        if away > CHECK_PERIOD_S:
            self._pending = {n: (f, idx, sent + away, req, tried + away)
                             for n, (f, idx, sent, req, tried) in self._pending.items()}
        for node, (future, idx, sent, req, tried) in list(self._pending.items()):
            if now - sent > self._p["set_timeout_s"]:
                del self._pending[node]
                self._setters[node].remove_pending_request(future)
                for i in idx:
                    self._results[i] = (False, f"no answer from /{node}/set_parameters")
                self.get_logger().warning(f"/{node}/set_parameters did not answer; the update keeps its state")
            elif now - tried > RESEND_S:
                self._pending[node] = (self._call(node, req), idx, sent, req, now)
        self._finish_if_answered()

    # --- operators -------------------------------------------------------
    def _on_parameter_event(self, event: ParameterEvent) -> None:
        """A tuned parameter changed to a value this tuner did not send lately: someone else set it."""
        node = event.node.lstrip("/")
        for param in event.changed_parameters:
            own = self._sent.get((node, param.name))
            if own is None:
                continue  # not a parameter this tuner tunes
            v = param.value
            value = float(v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.integer_value)
            if value not in own:
                self._overridden(node, param.name, value)

    def _overridden(self, node: str, name: str, value: float) -> None:
        what = f"/{node} {name} set to {value:g} by someone else"
        policy = self._p["manual_override"]
        if policy == "hold":
            self._held_by = what
            self.get_logger().warning(f"{what}: holding (manual_override hold); call ~/resume to hand it back")
        elif policy == "recenter":
            self._tuner.recenter(name, value)
            self._save()
            self.get_logger().warning(f"{what}: theta_hat restarts there (manual_override recenter)")
        else:
            self.get_logger().warning(f"{what}: the next update sets the tuner's value (manual_override ignore)")

    def _on_resume(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = bool(self._held_by)
        response.message = (f"resumed: the next update sets the tuner's values again (held since {self._held_by})"
                            if self._held_by else "not held")
        if self._held_by:
            self.get_logger().info(response.message)
        self._held_by = ""
        return response

    # --- updates -------------------------------------------------------
    def _sim_now(self) -> float | None:
        """The node's time in seconds (sim time with use_sim_time); None before the first /clock."""
        clock = self.get_clock()
        now_ns = clock.now().nanoseconds
        return None if clock.ros_time_is_active and now_ns == 0 else now_ns * 1e-9

    def _on_window(self, msg: Throughput) -> None:
        if not self._run.admits(msg.run_id):
            return
        t_end, t_start = to_s(msg.window_end), to_s(msg.window_start)
        if not math.isfinite(msg.rate_per_hour) or msg.rate_per_hour < 0 or t_end <= t_start:
            self.get_logger().warning(f"ignoring a bad throughput window ending at t={t_end:g} s")
            return
        row = {"t_start": t_start, "t_end": t_end, "completed": msg.completed}
        self._take(*self._intake.offer(row, self._sim_now()))

    def _take(self, taken: list[dict], refused: list[Refused]) -> None:
        """Buffer the windows the intake took, warn about those it refused, run the updates now measured."""
        for r in refused:
            if not r.stale:
                self.get_logger().warning(f"ignoring a throughput window: {r.reason}")
                continue
            self._stale += 1
            if self._stale == 1 or self._stale % 100 == 0:
                self.get_logger().warning(f"ignoring stale throughput windows ({self._stale} so far)")
        self._steps.offer(taken)
        if taken:
            self._maybe_update()

    def _maybe_update(self) -> None:
        """Close every interval now measured, one at a time (esc_tuner_node.lockstep):
        an update's values are set first, and its state published once answered."""
        while self._inflight is None and (step := self._steps.next(self._held_by)) is not None:
            self._results = {}
            if step.warning:
                self.get_logger().warning(step.warning)
            if not step.applies:
                self._publish(step)
                continue
            self._inflight = step
            assert step.states is not None
            self._send(step.states)
            self._finish_if_answered()

    def _finish_if_answered(self) -> None:
        if self._pending or self._inflight is None:
            return
        step, self._inflight = self._inflight, None
        self._publish(step)
        self._maybe_update()

    def _publish(self, step: Step, sets: list[tuple[bool, str]] | None = None) -> None:
        """/esc/state for ``step``; ``sets``: each parameter's (set_ok, reason),
        by default the answers to the step's sets. A step that saves is saved
        first, with what is published (a tuner killed in between publishes it
        again on restart, :meth:`_republish`)."""
        states, y = self._tuner.states(), step.y
        if sets is None:
            default = (not step.hold_reason and self._p["active"], step.hold_reason)
            sets = [self._results.get(i, default) for i in range(len(states))]
        nominal = self._tuner.nominal_throughput
        msg = EscState(run_id=self._run.run_id, update_index=step.index, active=self._p["active"],
                       throughput=float(y),
                       throughput_normalised=float(y / nominal) if nominal and math.isfinite(y) else math.nan)
        msg.header.stamp = to_msg(step.t)
        msg.parameters = [parameter_msg(s, ok, reason) for s, (ok, reason) in zip(states, sets)]
        if step.save:
            self._published = step_record(step, sets)
            self._save()
        self._state_pub.publish(msg)

    def _republish(self) -> None:
        """The saved tuner's last /esc/state again, as it was published (a
        state file without one, or of an earlier interval: its update with
        no throughput)."""
        t_k, index = self._steps.t_k, self._steps.index
        if self._published is not None:
            step, sets = step_from_record(self._published, len(self._tuner.params))
            if step.index == index and abs(step.t - t_k) <= 1e-6:
                self._publish(step, sets)
                return
        self._publish(Step(t_k, index, math.nan, save=False))


def main(args=None) -> int:
    return run_node("esc_tuner_node", EscTunerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
