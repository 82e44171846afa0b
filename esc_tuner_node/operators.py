"""What the tuner does when someone else sets a parameter it tunes
(``manual_override``, docs/esc.md "Operators"). Pure Python, no ROS.

A parameter event names the node whose parameter changed, not who set it, so
a change to one of the last ``OWN_VALUES`` values this tuner sent counts as
its own. Any other value is an operator's, and the policy says what follows:

- ``hold`` holds every update, setting nothing, until :meth:`Overrides.resume`;
- ``recenter`` restarts the estimate (theta_hat) at the operator's value, a
  bumpless transfer (tuners with a centre only: esc, spsa);
- ``ignore`` goes on: the next update sets the tuner's value again.

Under ``hold``, a set the tuner sent before the operator's may land after
it (in flight, or sent again when unanswered): a value the tuner sent and
whose change it had not seen yet, seen after an operator's, is undone by
setting the operator's value again (:meth:`Overrides.put_back`; the caller
sets it and does not count it as sent).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from typing import NamedTuple, Protocol

from esc_tuner_node.tuners import Tuner

OVERRIDE_POLICIES = ("hold", "recenter", "ignore")
"""The values of ``manual_override``; the first is the default."""
OWN_VALUES = 4
"""Values the tuner sent to a parameter lately that still count as its own when their event comes in."""


class Setting(Protocol):
    """A value to set on a node's parameter (a ``ParameterState``, a :class:`Value`)."""

    @property
    def node(self) -> str: ...

    @property
    def name(self) -> str: ...

    @property
    def applied_raw(self) -> float: ...


class Value(NamedTuple):
    """``applied_raw`` for ``node``'s parameter ``name``."""

    node: str
    name: str
    applied_raw: float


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
        self._unseen: dict[tuple[str, str], deque[float]] = {}  # values sent whose change was not seen yet
        self._operators: dict[tuple[str, str], float] = {}   # what operators set while held
        self._put_back: dict[tuple[str, str], float] = {}    # operators' values a late set of the tuner overwrote
        self._echo: dict[tuple[str, str], float] = {}        # operators' values put back, their change not seen yet

    def sent(self, states: Iterable[Setting]) -> None:
        """The tuner is setting ``states`` on their nodes."""
        for s in states:
            key, value = (s.node, s.name), float(s.applied_raw)
            self._sent.setdefault(key, deque(maxlen=OWN_VALUES)).append(value)
            self._unseen.setdefault(key, deque(maxlen=OWN_VALUES)).append(value)

    def changed(self, node: str, name: str, value: float) -> str | None:
        """``node``'s parameter ``name`` changed to ``value``: None when it is not
        tuned here or the value is one this tuner sent, else what follows, as
        a message to log (the policy applied: held, or the tuner recentred)."""
        key = (node, name)
        own = self._sent.get(key)
        if own is None:
            return None
        if self._echo.get(key) == value:  # an operator's value put back
            del self._echo[key]
            return None
        unseen = self._unseen[key]
        if value in unseen:  # a set of this tuner landing now
            while unseen.popleft() != value:
                pass
            theirs = self._operators.get(key)
            if not self.held_by or theirs is None or value == theirs:
                return None
            self._put_back[key] = theirs
            return (f"/{node} {name}: the tuner's {value:g}, sent before the hold, landed after the operator's "
                    f"{theirs:g}: putting {theirs:g} back")
        if value in own:
            return None
        what = f"/{node} {name} set to {value:g} by someone else"
        if self.policy == "hold":
            self.held_by = what
            self._operators[key] = value
            return f"{what}: holding (manual_override hold); call ~/resume to hand it back"
        if self.policy == "recenter":
            self.tuner.recenter(name, value)
            return f"{what}: theta_hat restarts there (manual_override recenter)"
        return f"{what}: the next update sets the tuner's value (manual_override ignore)"

    def put_back(self) -> list[Value]:
        """The operators' values to set again (each once), :meth:`changed` having seen the tuner's land after them."""
        values = [Value(node, name, v) for (node, name), v in self._put_back.items()]
        self._echo.update(self._put_back)
        self._put_back.clear()
        return values

    def resume(self) -> tuple[bool, str]:
        """Hand the parameters back after a hold: (whether it was held, a message)."""
        self._operators.clear()
        self._put_back.clear()
        self._echo.clear()
        held, self.held_by = self.held_by, ""
        if not held:
            return False, "not held"
        return True, f"resumed: the next update sets the tuner's values again (held since {held})"
