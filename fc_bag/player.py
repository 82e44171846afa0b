"""Replay a bag onto ROS 2 topics, like ``ros2 bag play --clock``.

    python -m fc_bag.player BAG [--rate R] [--topics /a /b] [--start-offset-s S]
        [--wait-for-subscribers-s S] [--delay-s D] [--clock-hz HZ] [--no-clock]

Messages are published serialized as recorded (``Publisher.publish`` takes
bytes in Jazzy), in log-time order, each topic with the QoS its recorded
publishers offered (keep-last depth raised to ``MIN_DEPTH`` so a fast replay
does not overrun the history). ``--rate 1`` replays in real time of the log
clock, ``--rate 0`` as fast as possible.

Clock: unless ``--no-clock``, ``/clock`` (rosgraph_msgs/Clock) is regenerated
from the log times: the log time of every message before it is published,
and at ``--clock-hz`` while waiting between messages. The bag's own
``/clock`` and ``/parameter_events`` are then not replayed, even if recorded
(a second clock source would fight the generated one, and old parameter
events would look like live changes); name them in ``--topics`` to replay
them anyway.

Damaged bags: a corrupt file is refused before any node starts, unless
``--allow-partial``, which plays the chunks that pass their CRC check; an
incomplete file plays its readable part. The problems, each with the file and
offset, are printed as warnings first. Exit status: 0 after playing, 1 for a
corrupt file without ``--allow-partial``, 2 on bad input.
"""

import argparse
import sys
import time
from dataclasses import dataclass, field

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from fc_bag import metadata as md
from fc_bag.reader import Bag, BagError, CorruptBagError
from fc_bag.ros_glue import dict_to_profile, import_type, start_node, stop_node, stop_on_signals

MIN_DEPTH = 1000
ACK_WAIT_S = 10.0
"""Wall seconds the player waits at its end for reliable subscribers to
acknowledge every message: a burst at ``--rate 0`` can lose packets on the
way, and their repair waits for the writer's next heartbeat (seconds)."""
NOT_REPLAYED_WITH_CLOCK = ("/clock", "/parameter_events")
_CLOCK_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@dataclass
class PlayStats:
    messages: int
    wall_s: float
    unacknowledged: list[str] = field(default_factory=list)  # topics some reliable reader did not acknowledge

    @property
    def rate_msgs_per_s(self):
        return self.messages / self.wall_s if self.wall_s > 0 else float("inf")


def selected_topics(info, topics=None, *, clock=True):
    """Topic names to replay: ``topics`` (all recorded if None) minus, when the
    clock is regenerated and ``topics`` is None, /clock and /parameter_events.

    Raises BagError for a requested topic the bag does not have.
    """
    if topics is not None:
        missing = sorted(set(topics) - set(info.topics))
        if missing:
            raise BagError(f"{info.path}: no topic {', '.join(missing)} in bag")
        return sorted(set(topics))
    return sorted(t for t in info.topics if not (clock and t in NOT_REPLAYED_WITH_CLOCK))


_COMPATIBILITY_KEYS = ("reliability", "durability", "deadline", "liveliness",
                       "liveliness_lease_duration")


def offered_profile(offered_qos_profiles):
    """The publisher QoS for a recorded topic, as rosbag2 adapts it: the recorded
    publishers' profile if they all agree on the policies that affect
    compatibility, else the default; history always keep-last."""
    profiles = md.load_qos_profiles(offered_qos_profiles)
    same = profiles and all(all(p[k] == profiles[0][k] for k in _COMPATIBILITY_KEYS)
                            for p in profiles)
    source = profiles[0] if same else md.qos_profile()
    return dict_to_profile(dict(source, history="keep_last"), min_depth=MIN_DEPTH)


def _stamp(ns):
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


class Player:
    """Publish a bag's messages from ``node``. ``run()`` plays once and returns PlayStats.

    ``allow_partial`` plays a corrupt file's intact chunks. Raises BagError
    for an unknown topic, ValueError for a negative rate or offset,
    ImportError when a type is not installed; ``run()`` raises CorruptBagError
    for a corrupt file without ``allow_partial``.
    """

    def __init__(self, node, bag, *, rate=1.0, topics=None, start_offset_s=0.0, clock=True,
                 clock_hz=40.0, allow_partial=False):
        if rate < 0 or start_offset_s < 0 or clock_hz <= 0:
            raise ValueError("rate and start offset must be >= 0, clock_hz > 0")
        self._bag = bag
        self._allow_partial = allow_partial
        self._rate = rate
        self._start_offset_ns = int(start_offset_s * 1e9)
        self._clock_period_s = 1.0 / clock_hz
        self._topics = selected_topics(bag.info, topics, clock=clock)
        self._publishers = {
            name: node.create_publisher(import_type(bag.info.topics[name].type), name,
                                        offered_profile(bag.info.topics[name].offered_qos_profiles))
            for name in self._topics}
        self._clock_pub = node.create_publisher(Clock, "/clock", _CLOCK_QOS) if clock else None
        self._last_clock_ns = None

    def subscribed(self):
        """True when every replayed topic has at least one matched subscription."""
        return all(pub.get_subscription_count() > 0 for pub in self._publishers.values())

    def _publish_clock(self, ns):
        if self._clock_pub is not None and ns != self._last_clock_ns:
            self._clock_pub.publish(Clock(clock=_stamp(ns)))
            self._last_clock_ns = ns

    def run(self, should_stop=lambda: False):
        """Play the selected messages from bag start + offset; stops early when
        ``should_stop()`` turns true. Waits up to ``ACK_WAIT_S`` for reliable
        delivery at the end; the topics still unacknowledged then are in the stats."""
        info = self._bag.info
        start_ns = (info.start_ns or 0) + self._start_offset_ns
        wall0 = time.monotonic()
        count = 0
        for msg in self._bag.messages(self._topics, allow_partial=self._allow_partial):
            if msg.log_time_ns < start_ns:
                continue
            if should_stop():
                break
            if self._rate > 0:
                self._wait_until(wall0, start_ns, msg.log_time_ns, should_stop)
            self._publish_clock(msg.log_time_ns)
            self._publishers[msg.topic].publish(msg.data)
            count += 1
        wall_s = time.monotonic() - wall0
        pubs = {**self._publishers, **({"/clock": self._clock_pub} if self._clock_pub is not None else {})}
        deadline = time.monotonic() + ACK_WAIT_S
        unacked = [topic for topic, pub in pubs.items()
                   if not pub.wait_for_all_acked(Duration(seconds=max(deadline - time.monotonic(), 0.0)))]
        return PlayStats(messages=count, wall_s=wall_s, unacknowledged=unacked)

    def _wait_until(self, wall0, start_ns, log_time_ns, should_stop):
        target = wall0 + (log_time_ns - start_ns) / 1e9 / self._rate
        while not should_stop():
            now = time.monotonic()
            if now >= target:
                return
            time.sleep(min(target - now, self._clock_period_s))
            sim_ns = start_ns + int((time.monotonic() - wall0) * self._rate * 1e9)
            self._publish_clock(min(sim_ns, log_time_ns))


def add_arguments(parser):
    """The play options (shared with ``fc-bag play``)."""
    parser.add_argument("bag", help="bag directory or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor; 0 = no waiting")
    parser.add_argument("--topics", nargs="+", default=None, help="only these topics")
    parser.add_argument("--start-offset-s", type=float, default=0.0)
    parser.add_argument("--delay-s", type=float, default=0.5,
                        help="wall time to wait after creating publishers (discovery)")
    parser.add_argument("--wait-for-subscribers-s", type=float, default=0.0, metavar="S",
                        help="first wait up to S s until every topic has a subscriber")
    parser.add_argument("--clock-hz", type=float, default=40.0)
    parser.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    parser.add_argument("--allow-partial", action="store_true",
                        help="play the intact chunks of a corrupt bag")


def play(args, ros_args=(), *, warn):
    """Play per parsed ``args``; returns PlayStats. The bag's problems go to
    ``warn(line)`` before any node starts. Raises CorruptBagError for a corrupt
    bag without ``args.allow_partial``, BagError / ValueError / ImportError on
    bad input."""
    bag = Bag(args.bag)
    for line in bag.check(allow_partial=args.allow_partial):
        warn(line)
    stop = stop_on_signals()
    context, node, executor = start_node("fc_bag_player", ros_args)
    try:
        player = Player(node, bag, rate=args.rate, topics=args.topics,
                        start_offset_s=args.start_offset_s, clock=not args.no_clock,
                        clock_hz=args.clock_hz, allow_partial=args.allow_partial)
        deadline = time.monotonic() + max(args.wait_for_subscribers_s, 0.0)
        while not stop and time.monotonic() < deadline and not player.subscribed():
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + max(args.delay_s, 0.0)
        while not stop and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return player.run(should_stop=lambda: bool(stop))
    finally:
        stop_node(context, node, executor)


def report(stats: PlayStats, *, warn) -> None:
    """Print what a replay did; topics a reliable subscriber did not acknowledge go to ``warn(line)``."""
    print(f"played {stats.messages} messages in {stats.wall_s:.3f} s ({stats.rate_msgs_per_s:.0f} msgs/s)")
    if stats.unacknowledged:
        warn(f"not acknowledged by every reliable subscriber within {ACK_WAIT_S:g} s: "
             f"{', '.join(stats.unacknowledged)}")


def main(argv=None):
    """Entry point of ``python -m fc_bag.player``; returns the exit status."""
    raw_argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(prog="python -m fc_bag.player",
                                     description=__doc__.split("\n")[0])
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(["player"] + raw_argv)[1:])
    try:
        stats = play(args, raw_argv,
                     warn=lambda line: print(f"fc_bag.player: warning: {line}", file=sys.stderr))
    except (BagError, ValueError, ImportError, AttributeError) as err:
        print(f"fc_bag.player: error: {err}", file=sys.stderr)
        return 1 if isinstance(err, CorruptBagError) else 2
    report(stats, warn=lambda line: print(f"fc_bag.player: warning: {line}", file=sys.stderr))
    return 0


if __name__ == "__main__":
    sys.exit(main())
