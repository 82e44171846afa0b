"""Build a ``visualization_msgs/MarkerArray`` of the floor from a plain snapshot.

Pure (message classes only, no node): the simulator node publishes the result
on ``/floor_markers``. Snapshot, all positions in metres in the ``map`` frame::

    {"blocks":   [(x, y, w, h), ...],       # storage blocks, (x, y) = lower-left corner
     "pods":     [(x, y), ...],             # pod centres
     "robots":   [(x, y, laden), ...],
     "stations": [(x, y, online), ...]}

Markers, in this order (ids stable for a given snapshot layout): a DELETEALL
(clears markers of an earlier, larger snapshot), one flat CUBE per block (ns
``blocks``), one CUBE_LIST of pods, one SPHERE_LIST of robots (laden orange,
empty blue) and one CUBE_LIST of stations (online green, offline red). Empty
lists give no marker of that kind.
"""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

FRAME_ID = "map"
POD_SIZE_M = 0.8
ROBOT_SIZE_M = 0.6
STATION_SIZE_M = 1.2
BLOCK_HEIGHT_M = 0.05
_BLOCK = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.5)
_POD = ColorRGBA(r=0.55, g=0.35, b=0.15, a=1.0)
_LADEN = ColorRGBA(r=1.0, g=0.55, b=0.0, a=1.0)
_EMPTY = ColorRGBA(r=0.1, g=0.4, b=1.0, a=1.0)
_ONLINE = ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0)
_OFFLINE = ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0)


def _marker(ns, marker_id, marker_type, stamp, size_m, z_m):
    marker = Marker(ns=ns, id=marker_id, type=marker_type, action=Marker.ADD)
    marker.header.frame_id = FRAME_ID
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    marker.pose.position.z = z_m
    marker.scale.x = marker.scale.y = size_m
    marker.scale.z = size_m if marker_type == Marker.SPHERE_LIST else BLOCK_HEIGHT_M * 4
    return marker


def _point_list(ns, marker_type, stamp, size_m, items, color_of):
    marker = _marker(ns, 0, marker_type, stamp, size_m, size_m / 2)
    for item in items:
        marker.points.append(Point(x=float(item[0]), y=float(item[1])))
        marker.colors.append(color_of(item))
    return marker


def floor_markers(snapshot, stamp=None):
    """The MarkerArray of ``snapshot`` (see module docstring) stamped ``stamp``
    (a builtin_interfaces Time; zero if None). Raises KeyError/ValueError/TypeError on a
    malformed snapshot (missing kinds are treated as empty)."""
    stamp = stamp or Time()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = FRAME_ID
    clear.header.stamp = stamp
    markers = [clear]
    for i, (x, y, w, h) in enumerate(snapshot.get("blocks", [])):
        block = _marker("blocks", i, Marker.CUBE, stamp, 1.0, BLOCK_HEIGHT_M / 2)
        block.pose.position.x, block.pose.position.y = x + w / 2, y + h / 2
        block.scale.x, block.scale.y, block.scale.z = float(w), float(h), BLOCK_HEIGHT_M
        block.color = _BLOCK
        markers.append(block)
    kinds = [
        ("pods", Marker.CUBE_LIST, POD_SIZE_M, lambda _: _POD),
        ("robots", Marker.SPHERE_LIST, ROBOT_SIZE_M, lambda r: _LADEN if r[2] else _EMPTY),
        ("stations", Marker.CUBE_LIST, STATION_SIZE_M, lambda s: _ONLINE if s[2] else _OFFLINE),
    ]
    for ns, marker_type, size_m, color_of in kinds:
        items = snapshot.get(ns, [])
        if items:
            markers.append(_point_list(ns, marker_type, stamp, size_m, items, color_of))
    return MarkerArray(markers=markers)
