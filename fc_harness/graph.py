"""The node graph as separate processes: start, watch, stop. No rclpy.

Each node runs as ``python -P -m <module> --ros-args -p name:=value ...``
with its output in ``<logs>/<name>.log``, on the DDS domain of the environment
the graph is given (one isolated domain per run, loopback-only discovery).
``-P``: a node imports what this interpreter imports (site-packages, or
PYTHONPATH), never a checkout that happens to be the working directory.

Each node runs in a session of its own (a terminal's Ctrl-C reaches only the
harness, which stops the nodes in order) and, on Linux, gets SIGTERM when the
harness dies, however it dies (``PR_SET_PDEATHSIG``): no node outlives it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path

DISCOVERY_PROFILE = Path(__file__).with_name("fastdds_discovery.xml")
"""FastDDS participant profile of a graph's processes: discovery announcements for the
first 4 s, so that nodes starting one after another find each other at once (the file says why)."""
PROFILE_ENVS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""The variables naming FastDDS's default profile file: FastDDS 2 (Jazzy) reads the first,
FastDDS 3 the second."""
TRANSPORT_ENV = "FASTDDS_BUILTIN_TRANSPORTS"
"""FastDDS's choice of built-in transports. A graph's processes use UDPv4 on loopback only,
unless the variable is set already: with shared memory as well (FastDDS's default), a
node respawned after a SIGKILL could match its peers and yet receive nothing, the segments
of the killed process still held (eProsima/Fast-DDS#5053)."""


def isolated_env(domain_id: int | None = None) -> dict[str, str]:
    """This process's environment on a DDS domain of its own, loopback only, with
    :data:`DISCOVERY_PROFILE` in both :data:`PROFILE_ENVS` unless either is set already
    (a profile of the user's own, kept as it is), and UDPv4 as the only transport
    (:data:`TRANSPORT_ENV`) unless that is set already.

    ``domain_id`` None picks one at random in 1..200 (233 and above fail).
    """
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id if domain_id is not None else random.SystemRandom().randint(1, 200))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    if not any(env.get(name) for name in PROFILE_ENVS):
        env.update(dict.fromkeys(PROFILE_ENVS, str(DISCOVERY_PROFILE)))
    if not env.get(TRANSPORT_ENV):
        env[TRANSPORT_ENV] = "UDPv4"
    return env


_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux), and
    exit at once if it already has (the race between fork and prctl)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the harness's own stop still applies
        return
    if os.getppid() != parent_pid:
        os._exit(1)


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
    respawn_args: tuple[str, ...] = ()  # added when it is started again (the recorder's --append)
    proc: subprocess.Popen | None = None
    log_path: Path | None = None
    respawns: int = 0

    def command(self) -> list[str]:
        cmd = [sys.executable, "-P", "-m", self.module, *self.extra_args, *(self.respawn_args if self.respawns else ())]
        if self.params:
            cmd.append("--ros-args")
            for key, value in self.params.items():
                cmd += ["-p", f"{key}:={ros_value(value)}"]
        return cmd

    def start(self, env: Mapping[str, str], log_dir: Path) -> None:
        self.log_path = log_dir / f"{self.name}.log"
        log = open(self.log_path, "ab" if self.respawns else "wb")  # a respawn's log follows the last one's
        if self.respawns:
            log.write(f"--- fc-run: respawn {self.respawns} ---\n".encode())
            log.flush()
        parent = os.getpid()
        self.proc = subprocess.Popen(self.command(), env=dict(env), stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=lambda: _die_with_parent(parent))
        log.close()

    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def interrupt(self) -> None:
        """SIGINT, and SIGCONT so that a stopped (SIGSTOP) node can take it, as
        systemd does; nothing if it has exited."""
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.send_signal(signal.SIGINT)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGCONT)

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """:meth:`interrupt`, then :meth:`wait`; returns the exit code."""
        self.interrupt()
        return self.wait(timeout_s)

    def wait(self, timeout_s: float = 10.0) -> int | None:
        """Wait for the exit; SIGKILL of its whole process group after ``timeout_s``
        (a hung node, or one that ignores SIGINT); returns the exit code."""
        if self.proc is None or self.proc.poll() is not None:
            return self.returncode()
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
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
        how = "exited with code 0 before the end of the run" if code == 0 else f"exited with code {code}"
        super().__init__(
            f"{node.name} {how} (log: {node.log_path})\n"
            + "\n".join(f"  | {line}" for line in node.log_tail().splitlines()))
        self.node = node


@dataclass(frozen=True)
class Respawn:
    """Restart a node that exits, after ``delay_s``, at most ``max_respawns``
    times (like launch_ros's ``respawn``, ``respawn_delay``, ``respawn_max_retries``).
    A node that refused to start (exit 2: bad parameters, a map or checkpoint
    it cannot read) is not restarted: it would refuse again; nor one that
    stopped the run on purpose (exit 3: the simulator found the planner or
    the tuner gone past its bound, which a restart of the simulator does not
    cure)."""

    delay_s: float = 1.0
    max_respawns: int = 3


class Graph:
    """The processes of one run, started in order and stopped (:meth:`stop`) the first last.

    ``respawn`` maps node names to their :class:`Respawn` policy; a node
    without one ends the run when it exits."""

    def __init__(self, nodes: list[NodeProcess], env: Mapping[str, str], log_dir: Path,
                 respawn: Mapping[str, Respawn] | None = None):
        self.nodes = nodes
        self.env = env
        self.log_dir = log_dir
        self.respawn = dict(respawn or {})

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for node in self.nodes:
            node.start(self.env, self.log_dir)

    def check(self, finished: Collection[str] = frozenset(),
              params_for: Callable[[str], Mapping[str, object]] | None = None,
              before_respawn: Callable[[str], None] | None = None) -> None:
        """Restart a node that exited if its policy allows (with the parameters
        ``params_for(name)`` on top of its own: the values the tuner last set
        on it; ``before_respawn(name)`` called first), else raise NodeDied; a
        node in ``finished`` may exit with 0."""
        for node in self.nodes:
            code = node.returncode()
            if code is None or (node.name in finished and code == 0):
                continue
            policy = self.respawn.get(node.name)
            if policy is None or code in (2, 3) or node.respawns >= policy.max_respawns:
                raise NodeDied(node)
            node.respawns += 1
            print(f"fc-run: {node.name} exited with code {code}; respawning it in {policy.delay_s:g} s "
                  f"({node.respawns} of {policy.max_respawns})", file=sys.stderr, flush=True)
            if before_respawn is not None:
                before_respawn(node.name)
            time.sleep(policy.delay_s)
            if params_for is not None:
                node.params = {**node.params, **params_for(node.name)}
            node.start(self.env, self.log_dir)

    def stop(self) -> dict[str, int | None]:
        """Stop every node but the first together, then the first (the recorder,
        which so records the others' last messages); returns their exit codes."""
        first, rest = self.nodes[:1], self.nodes[:0:-1]
        for node in rest:
            node.interrupt()
        codes = {node.name: node.wait() for node in rest}
        return {**codes, **{node.name: node.stop() for node in first}}

    def wait_for(self, name: str, timeout_s: float) -> int | None:
        node = next(n for n in self.nodes if n.name == name)
        deadline = time.monotonic() + timeout_s
        while node.returncode() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        return node.returncode()
