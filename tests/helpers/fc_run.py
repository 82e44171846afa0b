"""fc-run as an operator runs it, in the background, its processes marked so
that a test can find, signal and count them."""

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path


class Run:
    """``fc-run`` in the background, its processes marked in their environment."""

    def __init__(self, out: Path, *args: str):
        self.out = out
        self.mark = uuid.uuid4().hex
        env = {**os.environ, "FC_FAULT_MARK": self.mark}
        self.proc = subprocess.Popen([sys.executable, "-m", "fc_harness.run", "--out", str(out), *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    def processes(self) -> list[int]:
        """Pids of every live process of this run (fc-run and its nodes)."""
        found = []
        for pid in os.listdir("/proc"):
            try:
                environ = Path(f"/proc/{pid}/environ").read_bytes()
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError):
                continue
            if pid.isdigit() and f"FC_FAULT_MARK={self.mark}".encode() in environ and state != "Z":
                found.append(int(pid))
        return found

    def node_pid(self, module: str) -> int:
        (pid,) = subprocess.run(["pgrep", "-P", str(self.proc.pid), "-f", module], capture_output=True,
                                text=True).stdout.split()
        return int(pid)

    def wait_until_under_way(self, t_s: float = 0.0, timeout_s: float = 90.0) -> None:
        """Until the tuner has saved an update at sim time ``t_s`` or later."""
        deadline = time.monotonic() + timeout_s
        while self._tuner_t_s() is None or self._tuner_t_s() < t_s:
            assert time.monotonic() < deadline and self.proc.poll() is None, self.proc.stderr.read()
            time.sleep(0.05)

    def _tuner_t_s(self) -> float | None:
        try:
            return json.loads((self.out / "esc_state.json").read_text())["state"]["t_k_s"]
        except (OSError, ValueError, KeyError):
            return None

    def wait_for_log(self, node: str, text: str, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while text not in (self.out / "logs" / f"{node}.log").read_text():
            assert time.monotonic() < deadline and self.proc.poll() is None, f"{node} never logged {text!r}"
            time.sleep(0.05)

    def finish(self, timeout_s: float = 180.0) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=timeout_s)
        return self.proc.returncode, out, err

    def summary(self) -> dict:
        return json.loads((self.out / "summary.json").read_text())
