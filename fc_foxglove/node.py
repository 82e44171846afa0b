"""ROS 2 node ``fc_foxglove``: the live graph in Foxglove, through foxglove-sdk's
WebSocket server (protocol ``foxglove.sdk.v1``).

Every topic of the graph with one type becomes a channel: encoding ``cdr``,
schema ``ros2msg`` (the message definition as rosbag2 stores it,
:func:`fc_bag.schema.message_definition`). Messages are taken serialized and
forwarded as they are, never decoded or re-serialised; their log time is sim
time (the last ``/clock``), which is also broadcast as the server's time.
The graph is looked at every ``discovery_period_s`` (wall) for new topics.

Parameters: Foxglove's Parameters panel sees and sets the parameters of the
nodes in ``parameter_nodes`` (:mod:`fc_foxglove.parameters`); the SDK's
thread never waits on the graph.

Safety: the server binds to ``host`` (127.0.0.1 unless told otherwise). The
SDK refuses malformed client messages and unknown channel ids, and drops a
slow client's oldest messages (``message_backlog_size``) rather than slowing
anything: the bridge only ever hands it bytes.
"""

from __future__ import annotations

import functools
import sys

import foxglove
from foxglove.websocket import Capability, Client, ServerListener
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from rosgraph_msgs.msg import Clock

from fc_bag.recorder import request_qos
from fc_bag.ros_glue import import_type
from fc_bag.schema import message_definition
from fc_foxglove.parameters import Parameters
from fc_ros.launch import run_node, spin_events
from fc_ros.params import ParamSpec, declare, values
from fc_ros.time import to_s

PARAMS = (
    ParamSpec("host", "127.0.0.1", "Address the WebSocket server binds to (0.0.0.0: every interface)",
              read_only=True),
    ParamSpec("port", 8765, "Port of the WebSocket server (0: any free one, logged)", 0, 65535, read_only=True),
    ParamSpec("discovery_period_s", 0.5, "Wall seconds between looks at the graph for new topics", 0.05, 60.0,
              read_only=True),
    ParamSpec("parameter_nodes", ["planner_node", "fc_sim_node", "esc_tuner_node"],
              "Nodes whose parameters the Parameters panel shows and sets", read_only=True),
    ParamSpec("set_timeout_s", 5.0, "Wall seconds to wait for a node to answer a set from Foxglove", 0.1, 60.0),
)


class FoxgloveBridge(Node, ServerListener):
    """Serves the graph's topics and the parameters of ``parameter_nodes``."""

    def __init__(self, **kwargs):
        Node.__init__(self, "fc_foxglove", **kwargs)
        declare(self, PARAMS)
        p = values(self, PARAMS)
        self._channels: dict[str, foxglove.Channel | None] = {}
        self._sim_ns = 0
        nodes = list(dict.fromkeys(p["parameter_nodes"]))
        self._getters = {n: self.create_client(GetParameters, f"/{n}/get_parameters") for n in nodes}
        self._listers = {n: self.create_client(ListParameters, f"/{n}/list_parameters") for n in nodes}
        self._listed: set[str] = set()
        self.server = foxglove.start_server(
            name="fc_foxglove", host=p["host"], port=p["port"], server_listener=self,
            capabilities=[Capability.Time, Capability.Parameters], supported_encodings=["cdr"])
        self.parameters = Parameters({n: self.create_client(SetParameters, f"/{n}/set_parameters") for n in nodes},
                                     self.server, lambda: self.get_parameter("set_timeout_s").value)
        self.get_logger().info(f"Foxglove: ws://{p['host']}:{self.server.port} (protocol foxglove.sdk.v1)")
        self.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.create_timer(p["discovery_period_s"], self._discover)
        self.create_timer(0.2, self.parameters.check)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()

    # --- topics ----------------------------------------------------------------
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic not in self._channels and len(types) == 1:
                self._open(topic, types[0])
        for node in set(self._listers) - self._listed:
            if self._listers[node].service_is_ready():
                self._listed.add(node)
                self._listers[node].call_async(ListParameters.Request()).add_done_callback(
                    functools.partial(self._on_listed, node))

    def _open(self, topic: str, type_name: str) -> None:
        offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        if not offered:
            return  # looked at again once a publisher shows: its QoS (a history for late joiners) is needed
        self._channels[topic] = None  # not looked at again, served or not
        try:
            msg_type = import_type(type_name)
            schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                     data=message_definition(type_name).encode())
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
            self.create_subscription(
                msg_type, topic, functools.partial(self._forward, channel), request_qos(topic, offered), raw=True)
        except Exception as err:  # noqa: BLE001 - a topic it cannot serve is skipped, the bridge goes on
            self.get_logger().warning(f"not serving {topic}: {err}")
            return
        self._channels[topic] = channel

    def _forward(self, channel: foxglove.Channel, data: bytes) -> None:
        channel.log(data, log_time=self._sim_ns)

    def _on_clock(self, msg: Clock) -> None:
        self._sim_ns = max(0, round(to_s(msg.clock) * 1e9))  # log times are unsigned: none before the epoch
        self.server.broadcast_time(self._sim_ns)

    # --- parameters --------------------------------------------------------------
    def _on_listed(self, node: str, future) -> None:
        names = list(future.result().result.names) if future.result() else []
        req = GetParameters.Request(names=names)
        self._getters[node].call_async(req).add_done_callback(functools.partial(self._on_got, node, names))

    def _on_got(self, node: str, names: list[str], future) -> None:
        if future.result() is not None:
            self.parameters.update(node, zip(names, future.result().values))

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        node = event.node.lstrip("/")
        if node in self._getters:
            changed = [*event.new_parameters, *event.changed_parameters]
            self.parameters.update(node, [(param.name, param.value) for param in changed], publish=True)

    def on_get_parameters(self, client: Client, param_names: list[str],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        return self.parameters.get(param_names)

    def on_set_parameters(self, client: Client, parameters: list[foxglove.Parameter],
                          request_id: str | None = None) -> list[foxglove.Parameter]:
        """Send each set to its node and answer at once with the values in force
        (:class:`~fc_foxglove.parameters.Parameters`)."""
        for param in parameters:
            self.parameters.set(param, request_id)
        return self.parameters.get([p.name for p in parameters])


def main(args: list[str] | None = None) -> int:
    return run_node("fc_foxglove", FoxgloveBridge, spin=spin_events, args=args)


if __name__ == "__main__":
    sys.exit(main())
