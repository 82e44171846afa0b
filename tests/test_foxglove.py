"""fc_foxglove against the protocol, not against itself: a plain WebSocket
client (``websockets``, speaking ``foxglove.sdk.v1`` as the Foxglove app does)
subscribes and decodes the CDR payloads with mcap-ros2-support's decoder (as
the bag tests do); the values equal what a plain rclpy subscriber got. It
also sets a planner parameter, has a bad value refused with the planner's
reason, and sends input the bridge must refuse without the graph noticing.

``websockets`` is the client because it implements the WebSocket protocol
and nothing of Foxglove's: every message of the Foxglove one is written
here from its specification (JSON text frames, binary message frames:
opcode 1, subscription id u32, log time u64, payload)."""

from __future__ import annotations

import collections
import functools
import json
import re
import signal
import socket
import struct
import subprocess
import sys
import time
import types

import pytest

pytestmark = pytest.mark.ros

websockets_sync = pytest.importorskip("websockets.sync.client")


def _stop(procs) -> None:
    """Terminate every process, then wait for each, killing one that outlives 10 s (a slow
    machine): none is left running into the next test's domain."""
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SUBSCRIBE_SETTLE_S = 0.3
"""Wall seconds without an "Unknown channel ID" answer after which a subscription counts as taken."""


class Client:
    """The test's Foxglove client: JSON operations out, server messages in."""

    def __init__(self, port: int):
        deadline = time.monotonic() + 30.0
        while True:
            try:
                self.ws = websockets_sync.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                                  open_timeout=2.0, legacy=True)
                break
            except OSError:
                assert time.monotonic() < deadline, "the bridge never listened"
                time.sleep(0.2)
        self.channels: dict[str, dict] = {}
        self.frames: list[tuple[int, int, bytes]] = []  # (subscription id, log time, payload)
        self.texts: list[dict] = []
        self.times: list[int] = []  # the server's time messages, ns
        self.asked: dict[int, int] = {}  # channel id -> subscription id
        self._refusals = 0  # subscriptions the server said were to an unknown channel

    def send(self, op: dict) -> None:
        self.ws.send(json.dumps(op))

    def subscribe(self, sub_id: int, channel_id: int) -> None:
        """Subscribe, and again should the server say the channel is unknown: foxglove-sdk
        0.30.3 can advertise a channel to a client before it takes subscriptions to it.
        Returns once SUBSCRIBE_SETTLE_S has passed without that answer (the protocol
        has no acknowledgement), so that what the test publishes next reaches the client."""
        self.asked[channel_id] = sub_id
        self._ask(channel_id)
        refused = self._refusals
        quiet_until = time.monotonic() + SUBSCRIBE_SETTLE_S
        while time.monotonic() < quiet_until:
            self.pump(lambda: True)  # read what has come, without waiting
            if self._refusals != refused:  # asked again: wait anew
                refused, quiet_until = self._refusals, time.monotonic() + SUBSCRIBE_SETTLE_S
            time.sleep(0.02)

    def _ask(self, channel_id: int) -> None:
        self.send({"op": "subscribe", "subscriptions": [{"id": self.asked[channel_id], "channelId": channel_id}]})

    def pump(self, until, timeout_s: float = 20.0):
        """Read server messages until ``until()`` is true; return it."""
        deadline = time.monotonic() + timeout_s
        self._read_ready()
        while not (got := until()):
            assert time.monotonic() < deadline, \
                f"timed out; frames by subscription {collections.Counter(f[0] for f in self.frames)}, " \
                f"{len(self.times)} time messages; server said {[m.get('op') for m in self.texts[-20:]]}"
            try:
                self._take(self.ws.recv(timeout=0.2))
            except TimeoutError:
                continue
        return got

    def _read_ready(self) -> None:
        """Take every server message already received, without waiting."""
        while True:
            try:
                self._take(self.ws.recv(timeout=0))
            except TimeoutError:
                return

    def _take(self, raw) -> None:
        if isinstance(raw, bytes):
            if raw[0] == 1:  # message data
                sub, log_time = struct.unpack_from("<IQ", raw, 1)
                self.frames.append((sub, log_time, raw[13:]))
            elif raw[0] == 2:  # time
                self.times.append(struct.unpack_from("<Q", raw, 1)[0])
            return
        msg = json.loads(raw)
        self.texts.append(msg)
        unknown = re.fullmatch(r"Unknown channel ID: (\d+)", msg.get("message", ""))
        if msg.get("op") == "status" and unknown and int(unknown[1]) in self.asked:
            self._refusals += 1
            self._ask(int(unknown[1]))
        if msg.get("op") == "advertise":
            self.channels.update({c["topic"]: c for c in msg["channels"]})

    def answer(self, op: str, request_id: str):
        return self.pump(lambda: next((m for m in self.texts if m.get("op") == op and m.get("id") == request_id),
                                      None))


@pytest.fixture
def graph(rclpy_context):
    """planner_node and the bridge as processes, and a node of the test publishing /throughput and /clock."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from fc_ros.qos import THROUGHPUT_QOS
    from msgs_schema.msg import Throughput

    port = _free_port()
    procs = [subprocess.Popen([sys.executable, "-m", "planner_node.node"]),
             subprocess.Popen([sys.executable, "-m", "fc_foxglove.node", "--ros-args", "-p", f"port:={port}",
                               "-p", "discovery_period_s:=0.1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)]
    node = rclpy.create_node("foxglove_test", context=rclpy_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    ns = types.SimpleNamespace(node=node, executor=executor, port=port, bridge=procs[1], got=[],
                               pub=node.create_publisher(Throughput, "/throughput", THROUGHPUT_QOS),
                               clock=node.create_publisher(Clock, "/clock", 10), Throughput=Throughput, Clock=Clock)
    node.create_subscription(Throughput, "/throughput", ns.got.append, THROUGHPUT_QOS)
    yield ns
    _stop(procs)
    executor.shutdown()
    node.destroy_node()


def _window(ns, k: int):
    from fc_ros.time import to_msg

    msg = ns.Throughput(window_start=to_msg(60.0 * k), window_end=to_msg(60.0 * (k + 1)), completed=10 + k,
                        rate_per_hour=600.0 + 60.0 * k, rho=1.5 + 0.25 * k, station_ids=["S00", "S01"],
                        station_completed=[k, 2 * k], run_id="fox")
    ns.clock.publish(ns.Clock(clock=to_msg(60.0 * (k + 1))))
    ns.pub.publish(msg)


def _decode(channel: dict, payload: bytes):
    from mcap_ros2.decoder import DecoderFactory

    schema = types.SimpleNamespace(id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                                   data=channel["schema"].encode())
    return DecoderFactory().decoder_for("cdr", schema)(payload)


def test_the_bridge_forwards_cdr_an_independent_decoder_reads(graph):
    client = Client(graph.port)
    _window(graph, 0)  # a publisher, so that the bridge serves the topic
    ch = client.pump(lambda: client.channels.get("/throughput"))
    assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == ("cdr", "msgs_schema/msg/Throughput",
                                                                        "ros2msg")
    client.subscribe(7, ch["id"])
    for k in range(1, 4):
        time.sleep(0.2)
        _window(graph, k)
    # windows 1-3 were published after the subscription; window 0 only if the bridge
    # took it from the history after the subscription came in
    client.pump(lambda: {180, 240} <= {_decode(ch, f[2]).window_end.sec for f in client.frames if f[0] == 7})
    deadline = time.monotonic() + 10
    while len(graph.got) < 4 and time.monotonic() < deadline:
        graph.executor.spin_once(timeout_sec=0.05)
    decoded = {d.window_end.sec: d for d in (_decode(ch, f[2]) for f in client.frames if f[0] == 7)}
    plain = {m.window_end.sec: m for m in graph.got}
    assert sorted(plain) == [60, 120, 180, 240] and {120, 180, 240} <= set(decoded) <= set(plain)
    for t, d in decoded.items():  # window 0 too when the bridge served it from the history
        m = plain[t]
        assert (d.completed, d.rate_per_hour, d.rho, list(d.station_ids), list(d.station_completed), d.run_id) == \
            (m.completed, m.rate_per_hour, m.rho, list(m.station_ids), list(m.station_completed), m.run_id)
    times = [f[1] for f in client.frames if f[0] == 7]
    assert max(times) >= 180 * 10**9, "log times are sim time (/clock), not wall time"


def test_parameters_are_set_through_the_nodes_service_and_refusals_keep_the_reason(graph):
    client = Client(graph.port)
    name = "/planner_node.gamma"
    for i in range(100):  # the bridge lists the planner's parameters once its services show
        client.send({"op": "getParameters", "parameterNames": [name], "id": f"g{i}"})
        if client.answer("parameterValues", f"g{i}")["parameters"]:
            break
        time.sleep(0.2)
    got = client.answer("parameterValues", f"g{i}")["parameters"]
    assert got == [{"name": name, "value": 8.0, "type": "float64"}]
    client.send({"op": "subscribeParameterUpdates", "parameterNames": [name]})
    client.send({"op": "setParameters", "parameters": [{"name": name, "value": 5.5, "type": "float64"}],
                 "id": "s1"})
    assert client.answer("parameterValues", "s1")["parameters"][0]["value"] == 8.0  # at once: the value in force
    client.pump(lambda: _update(client, name, 5.5))  # then the planner's answer
    assert _planner_gamma(graph) == 5.5, "set on the planner itself"
    n = len(client.texts)
    client.send({"op": "setParameters", "parameters": [{"name": name, "value": 99.0, "type": "float64"}],
                 "id": "s2"})
    status = client.pump(lambda: next((m for m in client.texts[n:] if m.get("op") == "status"), None))
    assert status["level"] == 2 and status["message"].startswith(f"{name}: ")
    assert "out of range Min: 0.0, Max: 20.0, value: 99.0" in status["message"]  # the planner's own reason
    client.pump(lambda: _update(client, name, 5.5, since=n))  # the old value again
    assert _planner_gamma(graph) == 5.5


def _update(client: Client, name: str, value: float, since: int = 0) -> bool:
    """A parameter update (no request id) of ``name`` to ``value`` came in."""
    return any(m.get("op") == "parameterValues" and "id" not in m and
               any(p["name"] == name and p["value"] == value for p in m["parameters"])
               for m in client.texts[since:])


def test_bad_client_input_is_refused_and_the_graph_never_notices(graph):
    client = Client(graph.port)
    _window(graph, 0)
    ch = client.pump(lambda: client.channels.get("/throughput"))
    client.ws.send("{not json")
    client.ws.send(b"\xff\x00garbage")
    client.send({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 987654}]})  # no such channel
    client.send({"op": "no such op"})
    client.subscribe(2, ch["id"])
    refused = [m["message"] for m in client.pump(lambda: [m for m in client.texts if m.get("op") == "status"]
                                                 if len([m for m in client.texts if m.get("op") == "status"]) >= 4
                                                 else None)]
    assert any("Unknown channel ID: 987654" in m for m in refused) and any("opcode 255" in m for m in refused)
    for k in range(1, 100):  # still served: windows published after the subscription arrive
        _window(graph, k)
        client.pump(functools.partial(_served_or_late, client, time.monotonic() + 0.2))
        if any(f[0] == 2 for f in client.frames):
            break
    assert any(f[0] == 2 for f in client.frames)
    assert graph.bridge.poll() is None
    assert _planner_gamma(graph) == 8.0


OVERSIZED = 17 << 20
"""A frame over foxglove-sdk's 16 MiB limit (its WebSocket layer's maximum frame size)."""


def test_an_oversized_frame_ends_only_its_senders_connection(graph):
    """The SDK refuses a frame over its limit by dropping the connection that sent it; a
    client connected beside it goes on being served, and the graph does not notice."""
    from websockets.exceptions import ConnectionClosed

    other, sender = Client(graph.port), Client(graph.port)
    _window(graph, 0)
    ch = other.pump(lambda: other.channels.get("/throughput"))
    sender.pump(lambda: sender.channels.get("/throughput"))
    other.subscribe(2, ch["id"])
    with pytest.raises(ConnectionClosed):
        sender.ws.send(b"\x02" + bytes(OVERSIZED))  # a service call request, 17 MiB long
        sender.pump(lambda: False, timeout_s=30.0)
    for k in range(1, 100):
        _window(graph, k)
        other.pump(functools.partial(_served_or_late, other, time.monotonic() + 0.2))
        if any(f[0] == 2 for f in other.frames):
            break
    assert any(f[0] == 2 for f in other.frames), "the other client is still served"
    assert graph.bridge.poll() is None
    assert _planner_gamma(graph) == 8.0


def _served_or_late(client: Client, deadline: float) -> bool:
    return any(f[0] == 2 for f in client.frames) or time.monotonic() > deadline


def _planner_gamma(graph) -> float:
    from rcl_interfaces.srv import GetParameters

    cli = graph.node.create_client(GetParameters, "/planner_node/get_parameters")
    assert cli.wait_for_service(timeout_sec=20.0)
    future = cli.call_async(GetParameters.Request(names=["gamma"]))
    graph.executor.spin_until_future_complete(future, timeout_sec=10.0)
    graph.node.destroy_client(cli)
    return future.result().values[0].double_value


# --- the shipped layout ----------------------------------------------------------------------
def _panels(tree) -> list[str]:
    return [tree] if isinstance(tree, str) else [*_panels(tree["first"]), *_panels(tree["second"])]


def _field_exists(msg_type, path: list[str]) -> bool:
    """``path`` (field names, filters and ``[:]`` stripped) leads through ``msg_type``'s fields."""
    from fc_bag.ros_glue import import_type

    fields = msg_type.get_fields_and_field_types()
    head, rest = path[0], path[1:]
    if head not in fields:
        return False
    if not rest:
        return True
    inner = fields[head].removeprefix("sequence<").removesuffix(">")
    return "/" in inner and _field_exists(import_type(inner.replace("/", "/msg/", 1)), rest)


def test_the_layout_draws_topics_and_fields_the_graph_has():
    import re
    from importlib import resources

    from fc_bag.ros_glue import import_type
    from fc_harness.run import TOPICS

    layout = json.loads(resources.files("fc_foxglove").joinpath("layout.json").read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"]), "every panel drawn has its config, and only those"
    kinds = {p.split("!")[0] for p in panels}
    assert {"3D", "Plot", "RawMessages", "Parameters"} <= kinds
    paths = list(layout["configById"]["3D!floor"]["topics"])
    for cfg in layout["configById"].values():
        paths += [p["value"] for p in cfg.get("paths", [])] + ([cfg["topicPath"]] if "topicPath" in cfg else [])
    for path in paths:
        topic = next((t for t in sorted(TOPICS, key=len, reverse=True) if path == t or path.startswith(t + ".")),
                     None)
        assert topic is not None, f"{path}: not a topic the run publishes and records"
        fields = [re.sub(r"\[:\]|\{.*?\}", "", f) for f in path[len(topic) + 1:].split(".") if f]
        if fields:
            assert _field_exists(import_type(TOPICS[topic]), fields), path


def test_fc_run_foxglove_serves_the_running_graph(tmp_path):
    port = _free_port()
    # Long enough that the run is still on when a slow machine has subscribed (an update every 5 s
    # here); stopped by a signal once the test has seen what it needs.
    run = subprocess.Popen([sys.executable, "-m", "fc_harness.run", "--out", str(tmp_path / "run"), "--hours", "4",
                            "--rtf", "60", "--foxglove", str(port), "--sim", "aging_s=0"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        client = Client(port)
        ch = client.pump(lambda: client.channels.get("/esc/state"), timeout_s=60.0)
        client.subscribe(3, ch["id"])
        client.pump(lambda: any(f[0] == 3 for f in client.frames), timeout_s=60.0)
        state = _decode(ch, next(f[2] for f in client.frames if f[0] == 3))
        assert {p.name for p in state.parameters} == {"gamma", "rho"}
        assert {"/throughput", "/clock", "/floor_markers", "/station_status"} <= set(client.channels)
        client.pump(lambda: client.times)
        assert 0 < max(client.times) <= 1800 * 10**9, "the server's time is sim time"
        client.ws.close()
        run.send_signal(signal.SIGTERM)
        out, err = run.communicate(timeout=120)
    finally:
        run.kill()
    assert run.returncode == 128 + signal.SIGTERM and "SIGTERM received" in err, err
    assert f"Foxglove: open ws://127.0.0.1:{port}" in out


SLOW_NODE = """
import time, rclpy
from rcl_interfaces.msg import SetParametersResult
rclpy.init()
node = rclpy.create_node("slow_node")
node.declare_parameter("x", 1.0)
def slow(params):
    time.sleep(3.0)
    return SetParametersResult(successful=True)
node.add_on_set_parameters_callback(slow)
rclpy.spin(node)
"""


def test_a_slow_set_holds_up_no_data(rclpy_context, tmp_path):
    """While a node takes 3 s to answer a set, the client's data keeps coming."""
    import rclpy

    from msgs_schema.msg import Throughput

    port = _free_port()
    procs = [subprocess.Popen([sys.executable, "-c", SLOW_NODE]),
             subprocess.Popen([sys.executable, "-m", "fc_foxglove.node", "--ros-args", "-p", f"port:={port}",
                               "-p", "discovery_period_s:=0.1", "-p", "parameter_nodes:=[slow_node]"])]
    node = rclpy.create_node("foxglove_slow_test", context=rclpy_context)
    pub = node.create_publisher(Throughput, "/throughput", 10)
    try:
        client = Client(port)
        for i in range(100):
            pub.publish(Throughput(completed=i))
            client.send({"op": "getParameters", "parameterNames": ["/slow_node.x"], "id": f"g{i}"})
            if client.answer("parameterValues", f"g{i}")["parameters"] and client.channels.get("/throughput"):
                break
            time.sleep(0.2)
        ch = client.channels["/throughput"]
        client.subscribe(5, ch["id"])
        client.send({"op": "subscribeParameterUpdates", "parameterNames": ["/slow_node.x"]})
        client.send({"op": "setParameters", "parameters": [{"name": "/slow_node.x", "value": 2.0, "type": "float64"}],
                     "id": "s"})
        t0 = time.monotonic()
        client.answer("parameterValues", "s")
        assert time.monotonic() - t0 < 1.0, "answered at once, not after the node's 3 s"
        start = len([f for f in client.frames if f[0] == 5])
        deadline = time.monotonic() + 2.5  # the node is still busy with the set meanwhile
        while time.monotonic() < deadline:
            pub.publish(Throughput(completed=7))
            client.pump(functools.partial(lambda d: time.monotonic() > d, time.monotonic() + 0.1))
        assert len([f for f in client.frames if f[0] == 5]) - start >= 10, "data kept coming during the set"
        client.pump(lambda: _update(client, "/slow_node.x", 2.0), timeout_s=10.0)
    finally:
        _stop(procs)
        node.destroy_node()
