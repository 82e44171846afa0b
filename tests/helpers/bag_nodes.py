"""Helpers of the bag tests that run the recorder and the player as processes."""

import subprocess
import sys
import time

from fc_bag.reader import Bag


def spawn_module(module, *args):
    """The installed ``module`` as a process (``-P``: never the checkout's copy)."""
    return subprocess.Popen([sys.executable, "-P", "-m", module, *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(condition, process, what, timeout_s=20.0):
    """Poll ``condition()`` until it holds; fail with ``what`` after ``timeout_s`` or if ``process`` exits."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def log_times(bag_dir, topic):
    """Log times of the ``topic`` messages the recorder has flushed to its open bag so far."""
    return [m.log_time_ns for m in Bag(bag_dir).messages([topic])]
