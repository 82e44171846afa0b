"""What a received message costs a node on each rclpy executor: the
SingleThreadedExecutor every node uses and the EventsExecutor (rclpy 7.1.6,
experimental) the Foxglove bridge uses. One JSON line.

    python bench/bench_executor.py [--messages 3000] [--rounds 2]

A subscriber process (a raw subscription, as the bridge and the recorder
take messages, beside 8 idle ones, as a node has others) receives
``--messages`` 1-kB messages from a publisher process, on each executor in
turn, ``--rounds`` times. ``us_per_message`` is the subscriber's CPU time
(user + system, from its own rusage) over the messages it took, the median
of the rounds; ``events_over_single`` their ratio. Both processes run on a
DDS domain of their own, UDPv4 on loopback, as fc-run's nodes do.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys

SUBSCRIBER = """
import resource, sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
kind, n = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("bench_subscriber")
got = [0]
for i in range(8):
    node.create_subscription(String, f"/idle{i}", lambda m: None, 10)
qos = QoSProfile(depth=n, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(String, "/data", lambda data: got.__setitem__(0, got[0] + 1), qos, raw=True)
if kind == "events":
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
else:
    executor = rclpy.executors.SingleThreadedExecutor()
executor.add_node(node)
while node.count_publishers("/data") == 0:
    executor.spin_once(timeout_sec=0.05)
r0 = resource.getrusage(resource.RUSAGE_SELF)
deadline = time.monotonic() + 120.0
while got[0] < n and time.monotonic() < deadline:
    executor.spin_once(timeout_sec=0.1)
r1 = resource.getrusage(resource.RUSAGE_SELF)
print(got[0], r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, flush=True)
"""

PUBLISHER = """
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
n = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node("bench_publisher")
pub = node.create_publisher(String, "/data", QoSProfile(depth=n, reliability=ReliabilityPolicy.RELIABLE))
while pub.get_subscription_count() == 0:
    time.sleep(0.05)
time.sleep(1.0)
msg = String(data="x" * 1000)
for i in range(n):
    pub.publish(msg)
    if i % 10 == 0:
        time.sleep(0.001)  # about 10 000 messages a second at most: a subscriber can keep up
time.sleep(3.0)  # the subscriber takes the last ones (its history holds them all)
"""


def _round(kind: str, messages: int) -> float:
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, kind, str(messages)], env=env,
                           stdout=subprocess.PIPE, text=True)
    subprocess.run([sys.executable, "-c", PUBLISHER, str(messages)], env=env, check=True, timeout=300)
    out, _ = sub.communicate(timeout=300)
    got, cpu_s = out.split()
    if int(got) != messages:
        raise SystemExit(f"the {kind} subscriber took {got} of {messages} messages")
    return float(cpu_s) / messages * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    cost: dict[str, list[float]] = {"single": [], "events": []}
    for _ in range(args.rounds):  # in turn, so that load affects both alike
        for kind in cost:
            cost[kind].append(_round(kind, args.messages))
    med = {k: statistics.median(v) for k, v in cost.items()}
    print(json.dumps({"bench": "executor", "messages": args.messages, "rounds": args.rounds,
                      "us_per_message": {k: round(v, 1) for k, v in med.items()},
                      "events_over_single": round(med["events"] / med["single"], 3)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
