"""The tuner node's tests' helpers: the node as a process, and the test's side
of the graph (a stand-in node owning gamma, a /throughput publisher)."""

from __future__ import annotations

import subprocess
import sys
import time

from rcl_interfaces.msg import SetParametersResult


def tuner_process(state_file, extra=()):
    """``esc_tuner_node`` as a process tuning the stand-in's gamma every 60 s of
    sim time; ``extra`` overrides its parameters (a value None: the default)."""
    params = {
        "tuned": "[gamma]", "gamma.node": "stand_in", "gamma.lower": "0.0", "gamma.upper": "20.0",
        "gamma.initial": "8.0", "dt_s": "60.0", "warmup_s": "0.0", "gain": "0.01", "nominal_windows": "1",
        "state_file": str(state_file), **dict(extra),
    }
    cmd = [sys.executable, "-m", "esc_tuner_node.node", "--ros-args"]
    for k, v in params.items():
        if v is not None:  # None: leave the parameter at its default
            cmd += ["-p", f"{k}:={v}"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


class Floor:
    """The test's side of the graph: a node owning ``gamma`` (rejecting values
    above 15) and a /throughput publisher; collects /esc/state."""

    def __init__(self, ctx):
        import rclpy

        from fc_ros.qos import ESC_STATE_QOS, THROUGHPUT_QOS
        from msgs_schema.msg import EscState, Throughput

        self.node = rclpy.create_node("stand_in", context=ctx)
        self.node.declare_parameter("gamma", 0.0)
        self.node.add_on_set_parameters_callback(
            lambda ps: SetParametersResult(successful=all(p.value <= 15.0 for p in ps), reason="too high"))
        self.executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS)
        self.states = []
        self.node.create_subscription(EscState, "/esc/state", self.states.append, ESC_STATE_QOS)
        self.Throughput = Throughput

    def spin_until(self, cond, timeout_s=20.0):
        deadline = time.monotonic() + timeout_s
        while not cond():
            assert time.monotonic() < deadline, "timed out"
            self.executor.spin_once(timeout_sec=0.05)

    def window(self, t_end, completed, rate=None, length_s=60.0, run_id=""):
        from fc_ros.time import to_msg

        msg = self.Throughput(window_start=to_msg(t_end - length_s), window_end=to_msg(t_end), completed=completed,
                              rate_per_hour=float(completed * 60 if rate is None else rate), run_id=run_id)
        self.pub.publish(msg)

    def step(self, t_end, completed, run_id=""):
        """Publish a window and wait for the tuner's state stamped at its end."""
        self.window(t_end, completed, run_id=run_id)
        self.spin_until(lambda: self.states and self.states[-1].header.stamp.sec == int(t_end))
        return self.states[-1]

    def gamma(self):
        return self.node.get_parameter("gamma").value


def drain(proc) -> str:
    """What the tuner printed so far (it keeps running)."""
    import os
    import select

    out = []
    fd = proc.stdout.fileno()
    os.set_blocking(fd, False)
    while select.select([fd], [], [], 0.2)[0]:
        chunk = proc.stdout.read()
        if not chunk:
            break
        out.append(chunk)
    return "".join(out)
