"""What the tuner does when someone else sets a parameter it tunes
(``manual_override``, docs/esc.md "Operators"). Pure Python, no ROS.

A parameter event names the node whose parameter changed, not who set it, so
a change to one of the last ``OWN_VALUES`` values this tuner sent counts as
its own. Any other value is an operator's, and the policy says what follows:

- ``hold`` holds every update, setting nothing, until :meth:`Overrides.resume`;
- ``recenter`` restarts the estimate (theta_hat) at the operator's value, a
  bumpless transfer (tuners with a centre only: esc, spsa);
- ``ignore`` goes on: the next update sets the tuner's value again.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

from esc_tuner_node.esc import ParameterState
from esc_tuner_node.tuners import Tuner

OVERRIDE_POLICIES = ("hold", "recenter", "ignore")
"""The values of ``manual_override``; the first is the default."""
OWN_VALUES = 4
"""Values the tuner sent to a parameter lately that still count as its own when their event comes in."""


class Overrides:
    """Operators' sets of ``tuner``'s parameters under ``policy``. ValueError
    for an unknown policy, or recenter with a tuner that has no centre."""

    def __init__(self, policy: str, tuner: Tuner, method: str = ""):
        if policy not in OVERRIDE_POLICIES:
            raise ValueError(f"manual_override must be one of {', '.join(OVERRIDE_POLICIES)}, got {policy!r}")
        if policy == "recenter" and not tuner.recenters:
            raise ValueError(f"manual_override recenter needs a tuner with a centre (esc, spsa), not {method!r}")
        self.policy, self.tuner = policy, tuner
        self.held_by = ""  # why updates hold ('' = not held)
        self._sent: dict[tuple[str, str], deque[float]] = {}  # (node, name) -> values this tuner sent lately

    def sent(self, states: Iterable[ParameterState]) -> None:
        """The tuner is setting ``states`` on their nodes."""
        for s in states:
            self._sent.setdefault((s.node, s.name), deque(maxlen=OWN_VALUES)).append(float(s.applied_raw))

    def changed(self, node: str, name: str, value: float) -> str | None:
        """``node``'s parameter ``name`` changed to ``value``: None when it is not
        tuned here or the value is one this tuner sent, else what follows, as
        a message to log (the policy applied: held, or the tuner recentred)."""
        own = self._sent.get((node, name))
        if own is None or value in own:
            return None
        what = f"/{node} {name} set to {value:g} by someone else"
        if self.policy == "hold":
            self.held_by = what
            return f"{what}: holding (manual_override hold); call ~/resume to hand it back"
        if self.policy == "recenter":
            self.tuner.recenter(name, value)
            return f"{what}: theta_hat restarts there (manual_override recenter)"
        return f"{what}: the next update sets the tuner's value (manual_override ignore)"

    def resume(self) -> tuple[bool, str]:
        """Hand the parameters back after a hold: (whether it was held, a message)."""
        held, self.held_by = self.held_by, ""
        if not held:
            return False, "not held"
        return True, f"resumed: the next update sets the tuner's values again (held since {held})"
