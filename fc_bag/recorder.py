"""Record ROS 2 topics into a rosbag2 MCAP bag (a thin node over ``BagWriter``).

    python -m fc_bag.recorder --out DIR (--topics /a:pkg/msg/T ... | --all)
        [--duration-s S] [--compression zstd] [--use-sim-time] [--overwrite | --append]

Messages are taken serialized (``raw=True``) and written as received. The log
time is the node clock at reception (sim time with ``--use-sim-time``, wall
time otherwise); the publish time is the publisher's source timestamp.
SIGINT and SIGTERM close the bag (messages already received first, then footer, summary, final metadata.yaml);
after SIGKILL at most ``flush_period_s`` (1 s) of messages is lost and
``fc-bag recover`` rebuilds the rest. When the bag can no longer be written
(a full disk above all) recording stops: the file is cut back to its last
flush, and one line on stderr names the cause (``disk full (ENOSPC)``), the
file, the messages kept and ``fc-bag recover``. Exit status: 0 after a clean
close, 1 when a write failed, 2 on bad arguments or an ``--out`` that cannot
be used (not empty without ``--overwrite``/``--append``, not a bag with
``--append``).

``--append`` continues the bag in ``--out`` (what a respawned recorder does,
``fc-run --respawn``): the existing files are kept, a last file cut by a kill
is first rebuilt as ``fc-bag recover`` does (the original kept as
``<file>.bak``), and the recording goes into the bag's next file,
``<bag>_<n>.mcap``; ``metadata.yaml`` lists every file with totals over all
(``fc_bag.recover.open_append``). Without a bag in ``--out`` it starts a new
one. A transient-local publisher sends its history again to a
transient-local subscription of the new recorder, so those messages are in
the bag twice, once in each file (the reader keeps both).

QoS: ``/parameter_events`` uses rclpy's parameter-events profile (reliable,
depth 1000) and ``/clock`` best effort (matches any clock publisher); other
topics adapt to the publishers present when subscribing, like rosbag2
(reliable only if every publisher is, transient-local likewise). A topic of
``--topics`` with no publisher known yet is subscribed once the graph shows
one (checked every ``discovery_period_s``), so that its QoS is known: a
transient-local history reaches a recorder that starts after its publisher.
With ``--all`` topics are subscribed as they are discovered.

Status: every ``status_period_s`` (0.5 s) of wall time the recorder publishes
a ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` with one status,
name ``fc_bag_recorder``, values ``pid`` (its process id), ``file`` (the bag file it writes), ``topics``
(recorded), ``waiting`` (topics with a publisher in the graph it has not
matched yet, and the ``--require`` topics it has not matched a publisher
of, whether the graph shows one yet or not; comma-separated) and ``ready``
(``true`` when none is waiting): level OK when ready, WARN otherwise.
fc-run holds a lockstep run until the respawned recorder's process reports
ready, so no window is lost; it requires ``/throughput`` and ``/esc/state``,
whose publishers are up during the hold, so that a recorder whose graph
does not show them yet (discovery takes seconds on a loaded machine) is
not ready either.

A topic enters the bag (its channel, with ``offered_qos_profiles``) once it
has a publisher: at subscription if one is known, else when the graph shows
one or its first message arrives, whichever comes first. The channel then carries the QoS of the publishers
seen at that moment, as rosbag2 records them. A topic never published is not
in the bag.
"""

import argparse
import functools
import os
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_parameter_events
from rclpy.utilities import remove_ros_args

from fc_bag import metadata as md
from fc_bag.fsio import WriteError
from fc_bag.reader import BagError
from fc_bag.recover import open_append
from fc_bag.ros_glue import import_type, profile_to_dict, start_node, stop_node, stop_on_signals
from fc_bag.writer import BagWriter

RECORD_DEPTH = 100
_FIXED_QOS = {
    "/parameter_events": qos_profile_parameter_events,
    "/clock": QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE),
}


def request_qos(topic, offered):
    """The subscription QoS for ``topic`` given the publishers' rclpy profiles."""
    if topic in _FIXED_QOS:
        return _FIXED_QOS[topic]
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder:
    """Subscribe ``node`` to ``topics`` ({name: 'pkg/msg/Type'}) or, if None, to every
    topic discovered, writing into ``writer``; the graph is checked every
    ``discovery_period_s`` of wall time. Topics whose type is not installed are
    skipped. ``required`` topics count as waiting until a publisher is matched
    (module docstring, "Status")."""

    def __init__(self, node, writer, topics=None, *, required=(), discovery_period_s=0.25,
                 flush_check_period_s=0.2, status_period_s=0.5):
        self._node = node
        self._required = frozenset(required)
        self._writer = writer
        self._subscriptions = {}
        self._unpublished = {}  # name -> type: subscribed, not in the bag until a publisher shows
        self._deferred = {}  # name -> type: not subscribed until a publisher shows (its QoS unknown)
        self._record_all = topics is None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(flush_check_period_s, writer.maybe_flush, clock=steady)
        node.create_timer(discovery_period_s, self._watch_graph, clock=steady)
        self._status_pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        node.create_timer(status_period_s, self.publish_status, clock=steady)
        if self._record_all:
            self.discover()
        else:
            for name, type_name in topics.items():
                self._subscribe(name, type_name)

    @property
    def topics(self):
        """Names of the topics being recorded (skipped ones excluded)."""
        return sorted(name for name, sub in self._subscriptions.items() if sub is not None)

    def waiting(self):
        """Topics with a publisher in the graph that no subscription of ours has matched yet,
        and required topics no subscription of ours has matched a publisher of."""
        def awaited(name):
            return name in self._required or self._offered(name)
        deferred = [name for name in self._deferred if awaited(name)]
        unmatched = [name for name, sub in self._subscriptions.items()
                     if sub is not None and sub.get_publisher_count() == 0 and awaited(name)]
        undiscovered = [name for name in self._required  # with --all: not seen in the graph yet
                        if name not in self._deferred and name not in self._subscriptions]
        return sorted(deferred + unmatched + undiscovered)

    def publish_status(self):
        """One status on ``/diagnostics`` (module docstring, "Status")."""
        waiting = self.waiting()
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if waiting else DiagnosticStatus.OK, name="fc_bag_recorder",
            message=f"waiting for {', '.join(waiting)}" if waiting else f"recording {len(self.topics)} topics",
            hardware_id=str(self._writer.path),
            values=[KeyValue(key="pid", value=str(os.getpid())),
                    KeyValue(key="file", value=str(self._writer.path)),
                    KeyValue(key="topics", value=",".join(self.topics)),
                    KeyValue(key="waiting", value=",".join(waiting)),
                    KeyValue(key="ready", value="false" if waiting else "true")])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._status_pub.publish(array)

    def discover(self):
        """Subscribe to topics seen in the graph and not yet recorded."""
        for name, types in self._node.get_topic_names_and_types():
            if name not in self._subscriptions and len(types) == 1:
                self._subscribe(name, types[0])

    def _watch_graph(self):
        """Subscribe to new topics (recording all), and put the subscribed topics
        that now have a publisher into the bag."""
        if self._record_all:
            self.discover()
        for name, type_name in list(self._deferred.items()):
            if self._offered(name):
                del self._deferred[name]
                self._subscribe(name, type_name)
        for name in list(self._unpublished):
            offered = self._offered(name)
            if offered:
                self._add_to_bag(name, offered)

    def _offered(self, name):
        return [info.qos_profile for info in self._node.get_publishers_info_by_topic(name)]

    def _add_to_bag(self, name, offered):
        self._writer.add_topic(name, self._unpublished.pop(name),
                               md.dump_qos_profiles(profile_to_dict(p) for p in offered))

    def _subscribe(self, name, type_name):
        try:
            msg_type = import_type(type_name)
        except (ImportError, AttributeError, ValueError):
            self._node.get_logger().warning(f"not recording {name}: type {type_name} unknown")
            self._subscriptions[name] = None
            return
        offered = self._offered(name)
        if not offered and name not in _FIXED_QOS:
            # Subscribe once the publishers are known, with their QoS: a transient-local
            # history (/throughput, /esc/state) then reaches a recorder started late or respawned.
            self._deferred[name] = type_name
            return
        self._unpublished[name] = type_name
        if offered:
            self._add_to_bag(name, offered)
        self._subscriptions[name] = self._node.create_subscription(
            msg_type, name, functools.partial(self._on_message, name),
            request_qos(name, offered), raw=True)

    def _on_message(self, topic, data, info):
        if topic in self._unpublished:  # a publisher the last graph check did not show yet
            self._add_to_bag(topic, self._offered(topic))
        self._writer.write(topic, data, self._node.get_clock().now().nanoseconds,
                           info.get("source_timestamp"))


def parse_topics(specs):
    """{name: type} from ``/name:pkg/msg/Type`` strings; ValueError on a bad one."""
    topics = {}
    for spec in specs:
        name, sep, type_name = spec.partition(":")
        if not sep or not name.startswith("/") or type_name.count("/") != 2:
            raise ValueError(f"topic spec must be /name:pkg/msg/Type, got {spec!r}")
        topics[name] = type_name
    return topics


def _arguments(argv):
    parser = argparse.ArgumentParser(prog="python -m fc_bag.recorder",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="bag directory to create")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--topics", nargs="+", metavar="/NAME:PKG/msg/TYPE")
    which.add_argument("--all", action="store_true", help="record every discovered topic")
    parser.add_argument("--duration-s", type=float, default=None, help="stop after this wall time")
    parser.add_argument("--compression", choices=["zstd"], default=None)
    parser.add_argument("--use-sim-time", action="store_true", help="log times from /clock")
    existing = parser.add_mutually_exclusive_group()
    existing.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    existing.add_argument("--append", action="store_true",
                          help="continue the bag in --out with its next file (a new bag if none)")
    parser.add_argument("--flush-period-s", type=float, default=1.0)
    parser.add_argument("--require", nargs="+", default=[], metavar="/NAME",
                        help="topics not ready (status) until a publisher of each is matched")
    return parser.parse_args(argv)


def _record(node, executor, writer, topics, should_stop, required=()):
    """Record ``topics`` into ``writer`` until ``should_stop()`` (``required``: see
    Recorder); the bag is closed on the way out, whatever happens. Raises
    fsio.WriteError when the bag could not be written."""
    try:
        Recorder(node, writer, topics, required=required)
        while not should_stop():
            executor.spin_once(timeout_sec=0.1)
        _drain(executor, writer)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        writer.close()


def _drain(executor, writer, idle_spins: int = 8, max_spins: int = 10_000) -> None:
    """Write what has arrived but was not taken yet (a run's last messages, when the
    stop comes right after them): spin without waiting until ``idle_spins`` spins in a
    row write nothing (a spin may run one of the node's timers instead of a message)."""
    idle = 0
    for _ in range(max_spins):
        count = writer.message_count
        executor.spin_once(timeout_sec=0.0)
        idle = idle + 1 if writer.message_count == count else 0
        if idle >= idle_spins:
            return


def main(argv=None):
    """Run the recorder until SIGINT/SIGTERM or ``--duration-s``; returns the exit status."""
    raw_argv = sys.argv[1:] if argv is None else list(argv)
    args = _arguments(remove_ros_args(["recorder"] + raw_argv)[1:])
    try:
        topics = None if args.all else parse_topics(args.topics)
        options = {"compression": args.compression, "flush_period_s": args.flush_period_s}
        writer = (open_append(args.out, **options) if args.append
                  else BagWriter(args.out, overwrite=args.overwrite, **options))
    except (ValueError, FileExistsError, OSError, BagError) as err:
        print(f"fc_bag.recorder: error: {err}", file=sys.stderr)
        failed_write = isinstance(err, WriteError) or isinstance(err.__cause__, OSError)
        return 1 if failed_write else 2  # a BagError of --append caused by a write counts too
    stop = stop_on_signals()
    context, node, executor = start_node("fc_bag_recorder", raw_argv,
                                         use_sim_time=args.use_sim_time)
    deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
    try:
        _record(node, executor, writer, topics,
                lambda: stop or not context.ok() or (deadline is not None
                                                     and time.monotonic() >= deadline), args.require)
    except WriteError as err:  # the writer has stopped and cut the file back to its last flush
        print(f"fc_bag.recorder: error: {err}", file=sys.stderr)
        return 1
    finally:
        stop_node(context, node, executor)
    print(f"recorded {writer.message_count} messages to {writer.bag_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
