"""ROS 2 adapter for the extremum-seeking tuner (and the tuners it is compared with).

Every ``dt_s`` of sim time it closes an update interval on the ``/throughput``
windows it takes (:mod:`esc_tuner_node.intake`, :mod:`esc_tuner_node.lockstep`),
steps the tuner ``method`` (:mod:`esc_tuner_node.tuners`), sets the new values
through ``/<node>/set_parameters`` (:mod:`esc_tuner_node.setter`) and, once
every set is answered, publishes ``/esc/state``. It takes windows only once its
initial values are set; a passive tuner (``active:=false``) sets nothing. With
``state_file`` a restarted tuner resumes, and publishes its last states again
once ``/esc/state`` has ``wait_for_subscribers`` subscribers (at most
``wait_for_subscribers_s``; :mod:`esc_tuner_node.resume`). A tuned
parameter set by anyone else follows ``manual_override``
(:mod:`esc_tuner_node.operators`); ``~/resume`` ends a hold. Parameters:
:mod:`esc_tuner_node.params`; what it refuses, at start-up (exit 2) and
after: docs/esc.md.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from std_srvs.srv import Trigger

from esc_tuner_node import messages, resume, state_file
from esc_tuner_node.esc import ParameterState
from esc_tuner_node.intake import RefusalLog, Refused, WindowIntake
from esc_tuner_node.lockstep import Step, UpdateSteps
from esc_tuner_node.operators import Overrides
from esc_tuner_node.params import declare_all, new_tuner
from esc_tuner_node.resume import STATES_KEPT
from esc_tuner_node.setter import ParameterSetter, Results
from fc_bag.fsio import WriteError
from fc_ros.history import History
from fc_ros.launch import StartupError, run_node
from fc_ros.params import check_overrides, start_overrides
from fc_ros.qos import ESC_STATE_QOS, THROUGHPUT_QOS
from fc_ros.run_id import RunFilter
from fc_ros.time import clock_s, to_s
from msgs_schema.msg import EscState, Throughput

STARTING, PUTTING_BACK = "starting", "putting back"
"""What the sets out are for, besides an update: the initial values, or an operator's put back."""


class EscTunerNode(Node):
    """Tunes parameters of other nodes from the throughput they produce."""

    def __init__(self, **kwargs):
        super().__init__("esc_tuner_node", **kwargs)
        p, per_param = declare_all(self)
        check_overrides(self)  # before anything is set on other nodes
        self._p = p
        self._resumed = bool(p["state_file"]) and Path(p["state_file"]).exists()
        if self._resumed:  # with the last /esc/states it saved, as sent
            self._tuner, self._sent = resume.load(p["state_file"], p["method"], p["tuned"])
            self.get_logger().info(f"resuming from {p['state_file']} at t={self._tuner.t_s:g} s")
        else:
            self._tuner, self._sent = new_tuner(p, per_param, start_overrides(self)), History(EscState, STATES_KEPT)
        self._overrides = Overrides(p["manual_override"], self._tuner, p["method"])
        self._steps = UpdateSteps(self._tuner, p["dt_s"], p["active"])
        self._intake = WindowIntake(self._steps.t_k, p["dt_s"], p["pick_capacity"], THROUGHPUT_QOS.depth)
        self._run = RunFilter(p["run_id"], lambda other: self.get_logger().warning(
            f"ignoring /throughput of run {other!r}: this run is {p['run_id']!r} "
            "(another run's simulator on this domain?)"))
        self._pending: Step | str | None = None  # what the sets out are for: STARTING, an update, PUTTING_BACK
        self._results: Results = {}  # the answers to the last sets of this tuner's values
        self._refusals = RefusalLog()
        self._setter = ParameterSetter(self, (tp.node for tp in self._tuner.params),
                                       lambda: self.get_parameter("set_timeout_s").value, self._on_sets_done)
        self._state_pub = self.create_publisher(EscState, "/esc/state", ESC_STATE_QOS)
        # Each /clock message moves sim time on: windows that waited for it are checked then.
        self._clock_jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=False),
            post_callback=lambda _jump: self._take(*self._intake.release(clock_s(self.get_clock()))))
        if not p["active"]:
            self._listen()
            return
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self._pending = STARTING  # theta_0 (or the resumed values) first, so the run starts consistent
        self._send(self._tuner.states())

    def _listen(self) -> None:
        """Take windows; a resumed tuner first publishes its last states again,
        once ``/esc/state`` has its readers (:func:`esc_tuner_node.resume.wait_for_readers`)."""
        if self._resumed and self._steps.t_k > 0:
            resume.wait_for_readers(self, self._state_pub, self._p["wait_for_subscribers"],
                                    self._p["wait_for_subscribers_s"], self._republish, self.get_logger().warning)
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
        pending, self._pending = self._pending, None
        if pending == PUTTING_BACK:
            for ok, reason in results.values():
                if not ok:
                    self.get_logger().warning(f"putting the operator's value back failed: {reason}")
        else:
            self._results = results
            for i, (ok, reason) in sorted(results.items()):
                tp = self._tuner.params[i]
                if not ok and pending == STARTING:
                    raise StartupError(f"setting {tp.node}/{tp.name} failed: {reason}")
                if not ok:
                    self.get_logger().warning(f"set {tp.node}/{tp.name} rejected: {reason}")
            if pending == STARTING:
                self._listen()
                return
            if isinstance(pending, Step):
                self._publish(pending)
        self._maybe_update()
        self._put_back()

    def _put_back(self) -> None:
        """Set again the operators' values a late set of this tuner overwrote while held, once no set is pending."""
        if self._pending is None and (values := self._overrides.put_back()):
            self._pending = PUTTING_BACK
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
    def _on_window(self, msg: Throughput) -> None:
        if not self._run.admits(msg.run_id):
            return
        if (row := messages.window_row(msg)) is None:
            self.get_logger().warning(f"ignoring a bad throughput window ending at t={to_s(msg.window_end):g} s")
            return
        self._take(*self._intake.offer(row, clock_s(self.get_clock())))

    def _take(self, taken: list[Mapping[str, Any]], refused: list[Refused]) -> None:
        """Buffer the windows the intake took, warn about those it refused, run the updates now measured."""
        for said in self._refusals.warnings(refused):
            self.get_logger().warning(said)
        self._steps.offer(taken)
        if taken:
            self._maybe_update()

    def _maybe_update(self) -> None:
        """Close every interval now measured, one at a time: an update's values
        are set first, and its state published once they are answered."""
        while self._pending is None and (step := self._steps.next(self._overrides.held_by)) is not None:
            self._results = {}
            if step.warning:
                self.get_logger().warning(step.warning)
            if step.states is None:
                self._publish(step)
                continue
            self._pending = step
            self._send(step.states)

    def _publish(self, step: Step) -> None:
        """/esc/state for ``step``, with the answers to its sets. A step that saves
        is saved first, with what is published (a tuner killed in between
        publishes it again on restart, :meth:`_republish`)."""
        msg = messages.state_msg(step, self._tuner.states(), self._results, self._run.run_id, self._p["active"],
                                 self._tuner.nominal_throughput)
        if step.save:
            self._sent.append(msg)
            self._save()
        self._state_pub.publish(msg)


def main(args=None) -> int:
    return run_node("esc_tuner_node", EscTunerNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
