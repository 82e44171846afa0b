"""What a Foxglove client costs the run: the same lockstep run through fc-run
without the bridge and with it and a client subscribed to every channel,
in turn, in one process of this script. One JSON line per case.

    python bench/bench_foxglove.py [--cases MAP2:1600:2] [--pairs 5] [--rtf-case MAP1:300:0.25:60]

``with_over_without`` is the ratio of the simulator's own run time
(``run_wall_s``: from the start of sim time to its end) with the client to
without, the median over ``--pairs`` pairs; the issue's target is at most
1.05. ``cpu_with_over_without`` is the same ratio of the CPU time (user +
system) of fc-run (its floor aging, identical in both, included) and every
node, the bridge included (the client, in this process, is not): a figure that a noisy machine moves less. The rtf case
runs paced (``--rtf``) with the client subscribed and reports ``pace``
(sim seconds per wall second over the real-time factor: 1.0 keeps pace).
The client counts the messages and bytes it received.
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

UNKNOWN = re.compile(r"Unknown channel ID: (\d+)")
"""The status a subscription to a channel the server does not (yet) know gets."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client(threading.Thread):
    """Subscribes to every channel the bridge advertises and counts what comes."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        self.port, self.messages, self.bytes, self.done = port, 0, 0, threading.Event()

    def run(self) -> None:
        from websockets.sync.client import connect

        deadline = time.monotonic() + 120.0
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=2.0)
                break
            except OSError:
                if time.monotonic() > deadline or self.done.is_set():
                    return
                time.sleep(0.2)
        with ws:
            self._count(ws)

    def _count(self, ws) -> None:
        subscribed: set[int] = set()
        while not self.done.is_set():
            try:
                raw = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - the bridge stopped with the run
                return
            if isinstance(raw, bytes):
                self.messages += 1
                self.bytes += len(raw)
                continue
            msg = json.loads(raw)
            if msg.get("op") == "advertise":
                new = [c["id"] for c in msg["channels"] if c["id"] not in subscribed]
                subscribed.update(new)
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c, "channelId": c} for c in new]}))
            elif msg.get("op") == "status" and (unknown := UNKNOWN.fullmatch(msg.get("message", ""))):
                # foxglove-sdk 0.30.3 can advertise a channel before it takes subscriptions to it
                c = int(unknown[1])
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": c, "channelId": c}]}))


def _run(map_name: str, robots: int, hours: float, foxglove: bool, rtf: float = 0.0) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "fc_harness.run", "--out", str(out), "--map", map_name, "--robots", str(robots),
               "--hours", str(hours), "--rtf", str(rtf)]
        client = None
        if foxglove:
            port = _free_port()
            cmd += ["--foxglove", str(port)]
            client = Client(port)
            client.start()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run(cmd, capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if client is not None:
            client.done.set()
            client.join(5.0)
        if proc.returncode:
            raise SystemExit(proc.stderr)
        summary = json.loads((out / "summary.json").read_text())
    cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return {"run_wall_s": summary["sim"]["run_wall_s"], "windows": summary["windows"], "cpu_s": cpu_s,
            "client_messages": client.messages if client else 0, "client_bytes": client.bytes if client else 0}


def case(map_name: str, robots: int, hours: float, pairs: int) -> dict:
    without, with_, clients, cpu = [], [], [], []
    same = True
    for _ in range(pairs):  # in turn, so that load affects both alike
        a = _run(map_name, robots, hours, foxglove=False)
        b = _run(map_name, robots, hours, foxglove=True)
        without.append(a["run_wall_s"])
        with_.append(b["run_wall_s"])
        clients.append((b["client_messages"], b["client_bytes"]))
        cpu.append(b["cpu_s"] / a["cpu_s"])
        same = same and a["windows"] == b["windows"]
    ratios = [w / o for w, o in zip(with_, without)]
    return {"bench": "foxglove", "map": map_name, "robots": robots, "sim_hours": hours, "pairs": pairs,
            "run_wall_s_without": [round(x, 2) for x in without], "run_wall_s_with": [round(x, 2) for x in with_],
            "with_over_without": round(statistics.median(ratios), 3), "pair_ratios": [round(r, 3) for r in ratios],
            "cpu_with_over_without": round(statistics.median(cpu), 3),
            "client_messages": [m for m, _ in clients], "client_mbytes": [round(b / 1e6, 2) for _, b in clients],
            "same_windows": same}


def paced(map_name: str, robots: int, hours: float, rtf: float) -> dict:
    r = _run(map_name, robots, hours, foxglove=True, rtf=rtf)
    pace = hours * 3600.0 / r["run_wall_s"] / rtf
    return {"bench": "foxglove_paced", "map": map_name, "robots": robots, "sim_hours": hours, "rtf": rtf,
            "pace": round(pace, 3), "client_messages": r["client_messages"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="MAP2:1600:2", help="lockstep cases, MAP:ROBOTS:HOURS,...")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--rtf-case", default="MAP1:300:0.25:60", help="MAP:ROBOTS:HOURS:RTF, paced with a client")
    args = ap.parse_args(argv)
    for spec in args.cases.split(","):
        m, n, h = spec.split(":")
        print(json.dumps(case(m, int(n), float(h), args.pairs)), flush=True)
    m, n, h, rtf = args.rtf_case.split(":")
    print(json.dumps(paced(m, int(n), float(h), float(rtf))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
