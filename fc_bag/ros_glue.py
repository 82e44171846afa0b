"""The few rclpy-facing helpers the recorder, player and exporter share.

``import_type`` turns ``pkg/msg/Type`` into the generated Python class;
``profile_to_dict`` / ``dict_to_profile`` convert between rclpy QoS profiles
and the rosbag2 serialisation of ``fc_bag.metadata.qos_profile``;
``start_node`` / ``stop_node`` / ``stop_on_signals`` are the process boilerplate.
Each helper imports the rclpy it needs when called, so the exporter's use
(``import_type``) loads no rclpy.
"""

import importlib
import signal

from fc_bag import metadata as md


def import_type(type_name):
    """The message class of ``pkg/msg/Type`` (``pkg/Type`` accepted).

    Raises ValueError for a malformed name, ImportError/AttributeError when
    the package or type is not installed.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"type name must be pkg/msg/Type, got {type_name!r}")
    package, kind, name = parts
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _policy_name(policy):
    return policy.name.lower()  # rmw's *_to_str spelling: keep_last, best_effort, ...


def _duration_dict(duration):
    ns = duration.nanoseconds
    return {"sec": ns // 10**9, "nsec": ns % 10**9}


def profile_to_dict(profile):
    """An rclpy QoSProfile as a rosbag2 offered-QoS mapping."""
    return md.qos_profile(
        history=_policy_name(profile.history), depth=profile.depth,
        reliability=_policy_name(profile.reliability),
        durability=_policy_name(profile.durability),
        deadline=_duration_dict(profile.deadline), lifespan=_duration_dict(profile.lifespan),
        liveliness=_policy_name(profile.liveliness),
        liveliness_lease_duration=_duration_dict(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def _duration(value):
    from rclpy.duration import Duration

    return Duration(nanoseconds=int(value["sec"]) * 10**9 + int(value["nsec"]))


def dict_to_profile(profile, *, min_depth=1):
    """An rclpy QoSProfile from a rosbag2 offered-QoS mapping (version-9 names).

    ``min_depth`` raises a keep-last depth (a player publishing as fast as
    possible needs more than the recorder's default 10). Raises KeyError /
    ValueError on a mapping that is not a QoS profile.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy[profile["history"].upper()],
        depth=max(int(profile["depth"]), min_depth),
        reliability=ReliabilityPolicy[profile["reliability"].upper()],
        durability=DurabilityPolicy[profile["durability"].upper()],
        deadline=_duration(profile["deadline"]), lifespan=_duration(profile["lifespan"]),
        liveliness=LivelinessPolicy[profile["liveliness"].upper()],
        liveliness_lease_duration=_duration(profile["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=bool(profile["avoid_ros_namespace_conventions"]))


def stop_on_signals():
    """A list that gets an entry on SIGINT/SIGTERM (rclpy's own handlers are not
    installed by ``start_node``, so the caller's loop decides how to stop)."""
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda received, _frame: stop.append(received))
    return stop


def start_node(name, ros_args, *, use_sim_time=False):
    """(context, node, executor): a node in a context of its own with a
    single-threaded executor, without rclpy's signal handlers."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(args=[name] + list(ros_args), context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    overrides = [Parameter("use_sim_time", value=True)] if use_sim_time else None
    node = Node(name, context=context, parameter_overrides=overrides)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    return context, node, executor


def stop_node(context, node, executor):
    """Undo ``start_node``."""
    import rclpy

    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
