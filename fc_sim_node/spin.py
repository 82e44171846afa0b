"""How the simulator node's process drives its run: the executor and the
run's :meth:`~fc_sim_node.runner.Runner.step` in turn, and the exit code
(the node module's docstring lists them)."""

from __future__ import annotations

import sys
import time

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from fc_bag.fsio import WriteError
from fc_digout.plan import PlannerUnavailable
from fc_ros.launch import StartupError
from fc_sim_node import lifecycle
from fc_sim_node.runner import RunError, Runner, State


def spin(node: Node, run: Runner) -> None:
    """Alternate ``node``'s executor and ``run``'s steps until it is done
    (nothing is served before the simulation exists: a parameter set must
    reach it). StartupError when the run cannot start; SystemExit(3) when it
    could not reach its end: an error stopped it, or, with the parameter
    ``require_full_run``, a signal did before ``duration_s``."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while run.state is not State.DONE and node.context.ok():
            wait = run.step()
            if wait is not None and run.sim is None:
                time.sleep(wait)
            elif wait is not None:
                executor.spin_once(timeout_sec=wait)
    except lifecycle.CannotStart as err:
        raise StartupError(str(err)) from err
    except (RunError, PlannerUnavailable, WriteError) as err:
        if node.context.ok() and not run.stop_signal:  # else a signal stopped the run while it waited
            node.get_logger().error(str(err))
            raise SystemExit(3) from err
    except (KeyboardInterrupt, ExternalShutdownException, RuntimeError):
        if node.context.ok():
            raise
    if (run.sim is not None and not run.before_sim and (why := run.incomplete())
            and node.get_parameter("require_full_run").value):
        print(f"fc_sim_node: error: {why}", file=sys.stderr, flush=True)
        raise SystemExit(3)
