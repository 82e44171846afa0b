"""The node graph as separate processes: start, watch, stop. No rclpy.

Each node runs as ``python -P -m <module> --ros-args -p name:=value ...``
with its output in ``<logs>/<name>.log``, on the DDS domain of the environment
the graph is given (one isolated domain per run, loopback-only discovery).
``-P``: a node imports what this interpreter imports (site-packages, or
PYTHONPATH), never a checkout that happens to be the working directory.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path


def isolated_env(domain_id: int | None = None) -> dict[str, str]:
    """This process's environment on a DDS domain of its own, loopback only.

    ``domain_id`` None picks one at random in 1..200 (233 and above fail).
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id if domain_id is not None else random.SystemRandom().randint(1, 200))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def ros_value(value) -> str:
    """A Python value as a ``-p name:=value`` YAML literal."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return str(value)


@dataclass
class NodeProcess:
    """One node of the graph: a module run with parameters."""

    name: str
    module: str
    params: Mapping[str, object] = field(default_factory=dict)
    extra_args: tuple[str, ...] = ()
    proc: subprocess.Popen | None = None
    log_path: Path | None = None

    def command(self) -> list[str]:
        cmd = [sys.executable, "-P", "-m", self.module, *self.extra_args]
        if self.params:
            cmd.append("--ros-args")
            for key, value in self.params.items():
                cmd += ["-p", f"{key}:={ros_value(value)}"]
        return cmd

    def start(self, env: Mapping[str, str], log_dir: Path) -> None:
        self.log_path = log_dir / f"{self.name}.log"
        log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.command(), env=dict(env), stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()

    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGINT, then SIGKILL after ``timeout_s``; returns the exit code."""
        if self.proc is None or self.proc.poll() is not None:
            return self.returncode()
        self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()

    def log_tail(self, lines: int = 15) -> str:
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])


class NodeDied(Exception):
    """A node exited before the run was over. The message names it."""

    def __init__(self, node: NodeProcess):
        code = node.returncode()
        super().__init__(
            f"{node.name} exited with code {code} (log: {node.log_path})\n"
            + "\n".join(f"  | {line}" for line in node.log_tail().splitlines()))
        self.node = node


class Graph:
    """The processes of one run, started in order and stopped in reverse."""

    def __init__(self, nodes: list[NodeProcess], env: Mapping[str, str], log_dir: Path):
        self.nodes = nodes
        self.env = env
        self.log_dir = log_dir

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for node in self.nodes:
            node.start(self.env, self.log_dir)

    def check(self, finished: set[str] = frozenset()) -> None:
        """Raise NodeDied for a node that exited, unless it is in ``finished``
        and exited with 0."""
        for node in self.nodes:
            code = node.returncode()
            if code is not None and not (node.name in finished and code == 0):
                raise NodeDied(node)

    def stop(self) -> dict[str, int | None]:
        return {node.name: node.stop() for node in reversed(self.nodes)}

    def wait_for(self, name: str, timeout_s: float) -> int | None:
        node = next(n for n in self.nodes if n.name == name)
        deadline = time.monotonic() + timeout_s
        while node.returncode() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        return node.returncode()
