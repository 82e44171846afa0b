"""How a restarted tuner comes back: its state file read, the readers of
``/esc/state`` waited for, its last states published again (docs/esc.md
"Resume after a restart").

A tuner saves its state, with the ``/esc/state`` it is about to publish,
before it publishes it: one killed in between has saved an update that was
never sent, and a recorder respawned just before it missed what its
``/esc/state`` publisher held for late joiners. So a resumed tuner publishes
its last :data:`STATES_KEPT` states again, as they were sent, oldest first,
once ``/esc/state`` has its readers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher

from esc_tuner_node import state_file
from esc_tuner_node.lockstep import Step
from esc_tuner_node.throughput import TIME_EPS_S
from esc_tuner_node.tuners import Tuner
from fc_ros.history import History
from fc_ros.qos import THROUGHPUT_QOS
from fc_ros.time import to_s
from msgs_schema.msg import EscState

STATES_KEPT = THROUGHPUT_QOS.depth
"""/esc/state messages kept in the state file and published again on resume: as far back as the
simulator's windows reach (50 updates, 250 sim min at the default dt_s)."""
SUBSCRIBERS_CHECK_S = 0.05
"""Wall seconds between looks at /esc/state's subscribers while a resumed tuner waits for them."""


def load(path: str | Path, method: str, tuned: list[str]) -> tuple[Tuner, History[EscState]]:
    """The tuner saved in ``path`` and the states it sent last; ValueError
    ``cannot resume from <path>: ...`` for a file that cannot be read, is not
    a state of ``method`` for ``tuned``, or holds a state that does not decode."""
    try:
        tuner, sent = state_file.load(path, method, tuned)
        return tuner, History.load(EscState, sent, STATES_KEPT)
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot resume from {path}: {err}") from err


def replay(sent: History[EscState], t_k: float, index: int) -> tuple[list[EscState], Step | None]:
    """What a tuner resumed at update ``index`` (``t_k``) publishes again:
    the states it ``sent`` last, oldest first, and, when they do not end with
    that update's (a state saved while the update's sets were pending), that
    update to publish after them without its throughput (else None)."""
    again = list(sent)
    if again and again[-1].update_index == index and abs(to_s(again[-1].header.stamp) - t_k) <= TIME_EPS_S:
        return again, None
    return again, Step(t_k, index, math.nan, save=False)


def wait_for_readers(node: Node, pub: Publisher, need: int, timeout_s: float, then: Callable[[], None],
                     warn: Callable[[str], None]) -> None:
    """Call ``then()`` once ``pub`` (``/esc/state``) has ``need`` subscribers
    (``wait_for_subscribers``), at once when it has them, or after
    ``timeout_s`` wall seconds (``wait_for_subscribers_s``) having told
    ``warn`` how many it has; ``node`` serves its callbacks meanwhile."""
    if pub.get_subscription_count() >= need:
        then()
        return
    give_up = time.monotonic() + timeout_s

    def check() -> None:
        have = pub.get_subscription_count()
        if have < need and time.monotonic() < give_up:
            return
        node.destroy_timer(timer)
        if have < need:
            warn(f"{pub.topic_name} has {have} of its {need} subscribers (wait_for_subscribers); "
                 "publishing the saved states again anyway")
        then()

    timer = node.create_timer(SUBSCRIBERS_CHECK_S, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
