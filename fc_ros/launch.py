"""The ``main()`` every node shares: init, build, spin, shut down cleanly."""

from __future__ import annotations

import faulthandler
import re
import signal
import sys
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from fc_ros.params import check_overrides

_SOURCE_LOCATION = re.compile(r", at \S+:\d+")
"""The C source locations rcl appends to its error messages."""
WAKE_PERIOD_S = 0.25
"""Longest wait of ``spin_until_shutdown`` before it looks at the context again."""

STOP_REPORT_S = 20.0
"""Wall seconds a node's stop (destroy, shutdown) may take before its threads' stacks go to stderr."""


class StartupError(Exception):
    """A node refused to start (bad parameter, unreadable map, ...)."""


def spin_until_shutdown(node: Node, events: bool = False) -> None:
    """Serve ``node``'s callbacks until its context shuts down (Ctrl-C, SIGTERM).

    ``events``: on rclpy's EventsExecutor (experimental in Jazzy; it
    dispatches in C++), for a node that moves many messages: a message
    costs a tenth of the CPU it costs on the
    SingleThreadedExecutor (docs/architecture.md "Executors").

    Each wait is bounded by ``WAKE_PERIOD_S``: rclpy 7.1.6 can miss the
    wake-up of a wait when a signal shuts the context down (seen about once
    in 15 runs under load, the node then never exits), so the loop looks at
    the context again at least that often. Work never waits for the period.
    """
    executor: Executor = EventsExecutor(context=node.context) if events \
        else SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    while node.context.ok():
        executor.spin_once(timeout_sec=WAKE_PERIOD_S)


def spin_events(node: Node) -> None:
    """:func:`spin_until_shutdown` on the EventsExecutor."""
    spin_until_shutdown(node, events=True)


def _own_stop_signals(on_stop: Callable[[str], None]) -> Callable[[Node], None]:
    """Take SIGINT and SIGTERM from rclpy (whose handler shuts the context
    down at once). Until the node exists either raises KeyboardInterrupt;
    then the first calls ``on_stop(<signal name>)`` and the node winds down
    itself, context alive; a second raises KeyboardInterrupt. Returns the
    function that hands the node over."""
    seen: list[str] = []
    built: list[Node] = []

    def handler(signum, _frame):
        if not built or seen:
            raise KeyboardInterrupt
        seen.append(signal.Signals(signum).name)
        on_stop(seen[0])

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
    return built.append


N = TypeVar("N", bound=Node)


def run_node(name: str, make: Callable[[], N], spin: Callable[[N], None] = spin_until_shutdown,
             args: list[str] | None = None, on_stop: Callable[[N, str], None] | None = None) -> int:
    """Run one node until Ctrl-C, SIGTERM or ``spin`` returns.

    With ``on_stop``, the first SIGINT or SIGTERM after the node is made
    calls ``on_stop(node, signal name)`` instead of shutting the context
    down, so that ``spin`` can end the node's work with the context still
    up (publish what it has); a second one stops it as without.

    Returns the process exit code: 0 on a normal end, 2 when the node refused
    to start (the reason goes to stderr, one line, prefixed by ``name``):
    arguments rcl cannot parse (``-p gamma:=[1,``), a ``-p`` value of the
    wrong type or out of range, a ``-p`` name the node does not declare
    (:func:`fc_ros.params.check_overrides`, run once ``make`` has declared
    everything), or a StartupError or ValueError from ``make``, or a
    StartupError from ``spin`` (a start-up step that completes once spinning).
    """
    node: N | None = None

    def stop(sig: str) -> None:  # called only once the node is made (_own_stop_signals)
        assert on_stop is not None and node is not None
        on_stop(node, sig)

    faulthandler.enable()  # a crash (a segfault) prints every thread's stack on stderr
    handover = None if on_stop is None else _own_stop_signals(stop)
    try:
        # Without on_stop, rclpy turns SIGINT and SIGTERM into a clean shutdown.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.ALL if on_stop is None
                   else SignalHandlerOptions.NO)
    except RuntimeError as err:  # rclpy's RCLError: arguments it cannot parse
        print(f"{name}: {_SOURCE_LOCATION.sub('', str(err))}", file=sys.stderr)
        return 2
    try:
        try:
            node = make()
            check_overrides(node)
            if handover is not None:
                handover(node)
        except (ParameterException, StartupError, ValueError) as err:
            print(f"{name}: {err}", file=sys.stderr)
            return 2
        except RuntimeError:  # rclpy's RCLError: a signal shut the context down while the node was made
            if rclpy.ok():
                raise
            return 0
        try:
            spin(node)
        except StartupError as err:  # found once spinning (an initial value its node refused)
            print(f"{name}: {err}", file=sys.stderr, flush=True)
            return 2
        except RuntimeError:  # rclpy's RCLError when a signal shuts the context mid-wait
            if node.context.ok():
                raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # Should the stop itself hang (seen once under heavy load), say where, on stderr.
        faulthandler.dump_traceback_later(STOP_REPORT_S)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    return 0
