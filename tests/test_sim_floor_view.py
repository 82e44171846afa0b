"""floor_view: pure MarkerArray builder."""

import struct

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from fc_bag.export import flatten
from fc_sim_node.floor_view import floor_markers


def _fields(msg) -> dict:
    """Every field of ``msg`` by dotted name, floats at float32 precision (ColorRGBA is float32 on the wire)."""
    return {k: struct.unpack("f", struct.pack("f", v))[0] if isinstance(v, float) else v
            for k, v in flatten(msg).items()}


def test_floor_markers_layout_and_colours():
    snapshot = {"blocks": [(0.0, 0.0, 4.0, 2.0), (6.0, 0.0, 2.0, 2.0)],
                "pods": [(0.5, 0.5), (1.5, 0.5), (6.5, 1.5)],
                "robots": [(3.0, 3.0, True), (4.0, 3.0, False)],
                "stations": [(10.0, 0.0, True), (10.0, 2.0, False)]}
    array = floor_markers(snapshot, Time(sec=12))
    kinds = [(m.ns, m.id, m.type, m.action) for m in array.markers]
    assert kinds == [("", 0, Marker.ARROW, Marker.DELETEALL),
                     ("blocks", 0, Marker.CUBE, Marker.ADD), ("blocks", 1, Marker.CUBE, Marker.ADD),
                     ("pods", 0, Marker.CUBE_LIST, Marker.ADD),
                     ("robots", 0, Marker.SPHERE_LIST, Marker.ADD),
                     ("stations", 0, Marker.CUBE_LIST, Marker.ADD)]
    block = array.markers[1]
    assert (block.pose.position.x, block.pose.position.y, block.scale.x, block.scale.y) == (
        2.0, 1.0, 4.0, 2.0)
    assert [(p.x, p.y) for p in array.markers[3].points] == [(0.5, 0.5), (1.5, 0.5), (6.5, 1.5)]
    robots = array.markers[4]
    assert robots.colors[0].r == 1.0 and robots.colors[1].b == 1.0  # laden orange, empty blue
    stations = array.markers[5]
    assert stations.colors[0].g > 0.5 and stations.colors[1].r > 0.5
    assert all(m.header.frame_id == "map" and m.header.stamp.sec == 12 for m in array.markers)
    decoded = deserialize_message(serialize_message(array), MarkerArray)
    assert _fields(decoded) == _fields(array)  # fields, not bytes: CDR padding need not be zero


def test_empty_snapshot_only_clears():
    assert [m.action for m in floor_markers({}).markers] == [Marker.DELETEALL]
