"""ROS 2 adapter for the extremum-seeking tuner (and the tuners it is compared with).

Listens to ``/throughput``; every ``dt_s`` of sim time it runs one step of the
tuner chosen by ``method`` (:mod:`esc_tuner_node.tuners`; default ``esc``, the
law of :mod:`esc_tuner_node.esc`) on the mean throughput of the interval just
ended (the step rules: :mod:`esc_tuner_node.lockstep`), sets the new values on
their nodes through ``/<node>/set_parameters`` (the service ``ros2 param set``
calls; :mod:`esc_tuner_node.setter`), and, once every set is answered,
publishes ``/esc/state``. A passive tuner (``active:=false``, the fixed
policy) measures and publishes but sets nothing. It listens only once its
initial values (theta_0, or the resumed ones) are set.

Tuned parameters are listed by name in ``tuned`` (default gamma and rho); each
has ``<name>.node``, ``.lower``, ``.upper``, ``.initial``, ``.omega`` and
``.integer`` (and ``.oracle``, the value the ``oracle`` method holds, required
with it): :mod:`esc_tuner_node.params`. With ``state_file`` set, the tuner's
state is saved after each update and a restarted tuner resumes from it
(:mod:`esc_tuner_node.resume`).

Windows it refuses, with a warning, before they reach the law or the state
file: NaN or negative throughput, and those :class:`esc_tuner_node.intake.WindowIntake`
refuses (ending more than one update period after sim time, stale, overlapping
one already taken, more retrievals than ``pick_capacity`` allows). A window
ending after sim time waits until sim time (``/clock``, with
``use_sim_time``) reaches it.

Operators: a tuned parameter set by anyone else (``ros2 param set``, a
Parameters panel) is seen on ``/parameter_events``, logged, and
``manual_override`` says what follows (:mod:`esc_tuner_node.operators`);
``~/resume`` (std_srvs/Trigger) ends a hold.

At start-up it refuses an unknown ``method``, ``oracle`` without an
``<name>.oracle`` for every tuned parameter, a ``state_file`` that is not a
valid state of its ``method`` for its ``tuned`` parameters, ``-p`` names it
does not declare, and (exit 2, once spinning) an initial value its node
rejects or does not answer.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import JumpThreshold, ROSClock
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from std_srvs.srv import Trigger

from esc_tuner_node import messages, resume, state_file
from esc_tuner_node.esc import ParameterState
from esc_tuner_node.intake import Refused, WindowIntake
from esc_tuner_node.lockstep import Step, UpdateSteps
from esc_tuner_node.operators import Overrides
from esc_tuner_node.params import declare_all, law_settings, tuned_parameters
from esc_tuner_node.resume import STATES_KEPT
from esc_tuner_node.setter import ParameterSetter, Results
from esc_tuner_node.tuners import METHODS, Tuner, make_tuner
from fc_bag.fsio import WriteError
from fc_ros.history import History
from fc_ros.launch import StartupError, run_node
from fc_ros.params import check_overrides, start_overrides
from fc_ros.qos import ESC_STATE_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import to_s
from msgs_schema.msg import EscState, Throughput


class EscTunerNode(Node):
    """Tunes parameters of other nodes from the throughput they produce."""

    def __init__(self, **kwargs):
        super().__init__("esc_tuner_node", **kwargs)
        p, per_param = declare_all(self)
        check_overrides(self)  # before anything is set on other nodes
        self._p = p
        self._resumed = False
        self._sent = History(EscState, STATES_KEPT)  # the last /esc/states saved, as sent (_republish)
        self._tuner = self._load_or_create(p, per_param)
        try:
            self._overrides = Overrides(p["manual_override"], self._tuner, p["method"])
        except ValueError as err:
            raise StartupError(str(err)) from err
        self._steps = UpdateSteps(self._tuner, p["dt_s"], p["active"])
        self._intake = WindowIntake(self._steps.t_k, p["dt_s"], p["pick_capacity"], THROUGHPUT_QOS.depth)
        self._run = RunFilter(p["run_id"], lambda other: self.get_logger().warning(
            f"ignoring /throughput of run {other!r}: this run is {p['run_id']!r} "
            "(another run's simulator on this domain?)"))
        self._inflight: Step | None = None  # the update whose sets are pending
        self._putting_back = False  # an operator's value is being set again (Overrides.put_back)
        self._results: Results = {}
        self._stale = 0
        self._setter = ParameterSetter(self, (tp.node for tp in self._tuner.params),
                                       lambda: self.get_parameter("set_timeout_s").value, self._on_sets_done)
        self._state_pub = self.create_publisher(EscState, "/esc/state", ESC_STATE_QOS)
        # Each /clock message moves sim time on: windows that waited for it are checked then.
        self._clock_jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=False),
            post_callback=lambda _jump: self._take(*self._intake.release(self._sim_now())))
        if not p["active"]:
            self._listen()
            return
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self._starting = True  # theta_0 (or the resumed values) first, so the run starts consistent
        self._send(self._tuner.states())

    def _listen(self) -> None:
        """Take windows; a resumed tuner first publishes its last states again,
        once ``/esc/state`` has its readers (:func:`esc_tuner_node.resume.wait_for_readers`)."""
        self._starting = False
        if self._resumed and self._steps.t_k > 0:
            resume.wait_for_readers(self, self._state_pub, self._p["wait_for_subscribers"],
                                    self.get_parameter("set_timeout_s").value, self._republish,
                                    self.get_logger().warning)
        else:
            self._go_on()

    def _republish(self) -> None:
        """The last states again, as they were published (:func:`esc_tuner_node.resume.replay`), then windows."""
        again, unsent = resume.replay(self._sent, self._steps.t_k, self._steps.index)
        for msg in again:
            self._state_pub.publish(msg)
        if unsent is not None:
            self._publish(unsent)
        self._go_on()

    def _go_on(self) -> None:
        self.create_subscription(Throughput, "/throughput", self._on_window, THROUGHPUT_QOS)
        self._put_back()  # an operator who set a value while the start-up sets were out

    # --- tuner state -------------------------------------------------------
    def _load_or_create(self, p: dict, per_param: dict) -> Tuner:
        if p["method"] not in METHODS:
            raise StartupError(f"unknown method {p['method']!r}; choose from {', '.join(METHODS)}")
        path = p["state_file"]
        if path and Path(path).exists():
            try:
                tuner, self._sent = resume.load(path, p["method"], p["tuned"])
            except ValueError as err:
                raise StartupError(str(err)) from err
            self.get_logger().info(f"resuming from {path} at t={tuner.t_s:g} s")
            self._resumed = True
            return tuner
        given = start_overrides(self)
        oracle = {name: per_param[f"{name}.oracle"] for name in p["tuned"]
                  if f"{name}.oracle" in given}  # given at start-up (no default is valid)
        try:
            return make_tuner(p["method"], tuned_parameters(p, per_param), law_settings(p), p["seed"], oracle)
        except ValueError as err:
            raise StartupError(str(err)) from err

    def _save(self) -> None:
        """The state to ``state_file``; a write that fails (a full disk) is logged and the previous state stays."""
        if self._p["state_file"]:
            try:
                state_file.save(self._p["state_file"], self._tuner, self._sent.encoded())
            except WriteError as err:
                self.get_logger().error(f"state not saved: {err}")

    # --- setting parameters on other nodes ------------------------------------
    def _send(self, states: list[ParameterState]) -> None:
        self._overrides.sent(states)
        self._setter.send(states)

    def _on_sets_done(self, results: Results) -> None:
        if self._putting_back:
            self._putting_back = False
            for ok, reason in results.values():
                if not ok:
                    self.get_logger().warning(f"putting the operator's value back failed: {reason}")
            self._maybe_update()
            self._put_back()
            return
        self._results = results
        for i, (ok, reason) in sorted(results.items()):
            tp = self._tuner.params[i]
            if not ok and self._starting:
                raise StartupError(f"setting {tp.node}/{tp.name} failed: {reason}")
            if not ok:
                self.get_logger().warning(f"set {tp.node}/{tp.name} rejected: {reason}")
        if self._starting:
            self._listen()
            return
        if self._inflight is not None:
            step, self._inflight = self._inflight, None
            self._publish(step)
            self._maybe_update()
            self._put_back()

    def _put_back(self) -> None:
        """Set again the operators' values a late set of this tuner overwrote while held, once no set is pending."""
        if self._inflight is None and not self._starting and not self._putting_back and \
                (values := self._overrides.put_back()):
            self._putting_back = True
            self._setter.send(values)

    # --- operators -------------------------------------------------------
    def _on_parameter_event(self, event: ParameterEvent) -> None:
        for param in event.changed_parameters:
            value = messages.event_value(param)
            if (said := self._overrides.changed(event.node.lstrip("/"), param.name, value)) is not None:
                self.get_logger().warning(said)
                if self._overrides.policy == "recenter":
                    self._save()
        self._put_back()

    def _on_resume(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._overrides.resume()
        if response.success:
            self.get_logger().info(response.message)
        return response

    # --- updates -------------------------------------------------------
    def _sim_now(self) -> float | None:
        """The node's time in seconds (sim time with use_sim_time); None before the first /clock."""
        clock = self.get_clock()
        now_ns = clock.now().nanoseconds
        return None if isinstance(clock, ROSClock) and clock.ros_time_is_active and now_ns == 0 else now_ns * 1e-9

    def _on_window(self, msg: Throughput) -> None:
        if not self._run.admits(msg.run_id):
            return
        t_end, t_start = to_s(msg.window_end), to_s(msg.window_start)
        if not math.isfinite(msg.rate_per_hour) or msg.rate_per_hour < 0 or t_end <= t_start:
            self.get_logger().warning(f"ignoring a bad throughput window ending at t={t_end:g} s")
            return
        row = {"t_start": t_start, "t_end": t_end, "completed": msg.completed}
        self._take(*self._intake.offer(row, self._sim_now()))

    def _take(self, taken: list[Mapping[str, Any]], refused: list[Refused]) -> None:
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
        """Close every interval now measured, one at a time: an update's values
        are set first, and its state published once they are answered."""
        while self._inflight is None and not self._putting_back and \
                (step := self._steps.next(self._overrides.held_by)) is not None:
            self._results = {}
            if step.warning:
                self.get_logger().warning(step.warning)
            if step.states is None:
                self._publish(step)
                continue
            self._inflight = step
            self._send(step.states)

    def _publish(self, step: Step) -> None:
        """/esc/state for ``step``, each parameter with the answer to the step's
        set (by default, the step's hold reason). A step that saves is saved
        first, with what is published (a tuner killed in between publishes it
        again on restart, :meth:`_republish`)."""
        states = self._tuner.states()
        default = (not step.hold_reason and self._p["active"], step.hold_reason)
        sets = [self._results.get(i, default) for i in range(len(states))]
        msg = messages.state_msg(step, states, sets, self._run.run_id, self._p["active"],
                                 self._tuner.nominal_throughput)
        if step.save:
            self._sent.append(msg)
            self._save()
        self._state_pub.publish(msg)


def main(args=None) -> int:
    return run_node("esc_tuner_node", EscTunerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
