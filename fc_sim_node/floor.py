"""Floor geometry: storage blocks, travel lanes and pick stations, from a map YAML.

Pure Python, no ROS. The floor is a grid of square cells (``cell_m`` metres).
Storage blocks of ``size x size`` cells sit on a regular grid separated by
travel lanes ``lane_cells`` wide, with a perimeter lane round the grid. Lanes
meet at crossings, the nodes of the lane graph; the lane between two adjacent
crossings is one directed *segment* per direction (``pitch`` cells long,
capacity ``pitch * max(1, lane_cells // 2)`` robots). Pick stations stand on
the floor edge and attach to their nearest crossing through lane cells.

``load_floor`` validates everything a run relies on and raises ``FloorError``
naming the file and field of the first problem; a Floor that loads can run.
The schema is documented in docs/simulator.md.
"""

from __future__ import annotations

import collections
import os
import pathlib
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, NoReturn

import yaml

from fc_tunables import TUNABLES

MAPS_DIR = resources.files(__package__).joinpath("maps")
"""The shipped maps, ``<name>.yaml``: package data of fc_sim_node, found wherever it is installed."""

_TOP_KEYS = {"name", "description", "cell_m", "floor", "blocks", "stations", "robots", "tuning"}
_FLOOR_KEYS = {"width_cells", "height_cells", "obstacles"}
_BLOCK_KEYS = {"size_cells", "rows", "cols", "origin_cells", "lane_cells", "storage_density"}
_STATION_KEYS = {"id", "position"}
_STATIONS_KEYS = {"nominal_queue", "queue_cells", "pick_time_s", "pick_cv", "list"}
MAX_FLOOR_CELLS = 1_000_000
"""Most cells a floor may have (``width_cells * height_cells``), checked before
anything is built: every per-cell structure (block cells, obstacle cells, a
station's search for its lane) is bounded by it, to a few hundred MB. 30 times
MAP2's 32,544 cells (159 times MAP1's). A station's search is linear in the
cells it crosses: on a floor at the limit with the lanes 900 cells from its
16 stations, loading took 98 s (213 MB)."""
MAX_BLOCKS = 4096
"""Most storage blocks a floor may have (``rows * cols``), checked before
anything is built. The lane graph has ``(rows + 1) * (cols + 1)`` crossings
and keeps a route table per destination crossing, so its memory grows with
the square of the block count: a 64 x 64 grid builds in about 1 s and its
route tables stay under 300 MB (a long thin grid has up to twice the
crossings). 6.4 times MAP2's 640 blocks (34 times MAP1's and MAP1_N1's 120).
A block itself has at most 20 x 20 = 400 cells (``blocks.size_cells``), the
planner's MAX_CELLS."""
# Directions of travel, for turn accounting: east, north, west, south.
EAST, NORTH, WEST, SOUTH = 0, 1, 2, 3


class FloorError(ValueError):
    """A map that cannot run. The message names the file and field."""


@dataclass(frozen=True)
class Station:
    """A pick station on the floor edge, attached to lane crossing ``node``."""

    id: str
    x: int
    y: int
    node: int
    approach_cells: int

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        """Pickled through the constructor (compiled, a frozen instance refuses a plain unpickle's sets)."""
        return Station, (self.id, self.x, self.y, self.node, self.approach_cells)


@dataclass(frozen=True)
class BlockExit:
    """A way between a block's boundary cell and a crossing along a side lane."""

    node: int
    seg: int          # directed segment travelled from the cell toward node
    seg_in: int       # directed segment travelled from node toward the cell
    cells: int        # lane cells between the boundary cell and the crossing

    def __reduce__(self) -> tuple[object, tuple[object, ...]]:
        """Pickled through the constructor (compiled, a frozen instance refuses a plain unpickle's sets)."""
        return BlockExit, (self.node, self.seg, self.seg_in, self.cells)


@dataclass
class Floor:
    """Static geometry of one floor; built by ``load_floor``.

    Block ``b`` has origin ``block_origin[b]`` (cell of its south-west
    corner); its local cell ``k = row * size + col`` (row 0 is the south
    side) is floor cell ``(ox + col, oy + row)``.
    """

    name: str
    source: str
    cell_m: float
    width: int
    height: int
    size: int
    lane_cells: int
    block_rows: int
    block_cols: int
    density: float
    nominal_queue: int
    queue_cells: int
    pick_time_s: float
    pick_cv: float
    default_robots: int
    stations: list[Station]
    tuning_ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    """The map's ``tuning:`` section: [lower, upper] per tuned parameter it names."""
    block_origin: list[tuple[int, int]] = field(default_factory=list)
    node_xy: list[tuple[int, int]] = field(default_factory=list)
    seg_src: list[int] = field(default_factory=list)
    seg_dst: list[int] = field(default_factory=list)
    seg_dir: list[int] = field(default_factory=list)
    seg_cells: list[int] = field(default_factory=list)
    seg_cap: list[int] = field(default_factory=list)
    node_in: list[list[int]] = field(default_factory=list)   # segments ending at each crossing
    block_exits: list[list[list[BlockExit]]] = field(default_factory=list)
    boundary: tuple[bool, ...] = ()
    depth: tuple[int, ...] = ()                  # local cell -> ring from the block's edge (0: edge cell)
    neighbours: tuple[tuple[int, ...], ...] = ()  # local cell -> adjacent local cells
    _next_seg: dict[int, list[int]] = field(default_factory=dict, repr=False)
    _hops: dict[int, list[int]] = field(default_factory=dict, repr=False)

    @property
    def pitch(self) -> int:
        return self.size + self.lane_cells

    @property
    def n_blocks(self) -> int:
        return self.block_rows * self.block_cols

    @property
    def cells_per_block(self) -> int:
        return self.size * self.size

    @property
    def n_pods(self) -> int:
        return self.pods_per_block * self.n_blocks

    @property
    def pods_per_block(self) -> int:
        return round(self.density * self.cells_per_block)

    @property
    def n_nodes(self) -> int:
        return len(self.node_xy)

    @property
    def lane_capacity(self) -> int:
        return sum(self.seg_cap)

    @property
    def pick_capacity(self) -> float:
        """Retrievals per hour all stations can pick on average (``3600 / pick_time_s`` each);
        the tuner's ``pick_capacity`` parameter."""
        return len(self.stations) * 3600.0 / self.pick_time_s

    def cells_without_pod(self) -> int:
        """Floor cells a robot can stand on with no pod there."""
        return self.width * self.height - self.n_pods

    def cell_xy(self, block: int, k: int) -> tuple[int, int]:
        """Floor cell of local cell ``k`` of ``block``."""
        ox, oy = self.block_origin[block]
        return ox + k % self.size, oy + k // self.size

    def next_seg_table(self, dest: int) -> list[int]:
        """Per node, the segment to take toward crossing ``dest`` (-1 at dest).

        Breadth-first over reversed segments (all grid segments are equally
        long, so hop count is distance); cached per destination.
        """
        table = self._next_seg.get(dest)
        if table is None:
            table, hops = [-1] * self.n_nodes, [-1] * self.n_nodes
            hops[dest] = 0
            into = self.node_in
            frontier = collections.deque([dest])
            while frontier:
                n = frontier.popleft()
                for s in into[n]:
                    m = self.seg_src[s]
                    if hops[m] < 0:
                        hops[m] = hops[n] + 1
                        table[m] = s
                        frontier.append(m)
            self._next_seg[dest], self._hops[dest] = table, hops
        return table

    def hops(self, src: int, dest: int) -> int:
        """Segments on the shortest lane route between two crossings."""
        table = self._hops.get(dest)
        if table is None:
            self.next_seg_table(dest)
            table = self._hops[dest]
        return table[src]


def load_floor(name_or_path: str) -> Floor:
    """Load a map: a path ending in ``.yaml``/``.yml`` as given, any other string
    the shipped map of that name (``MAP1``, ``MAP2``, ``MAP1_N1``) in MAPS_DIR.

    Raises FloorError naming the file, and the field on any problem: no such
    file, unknown keys, wrong types, blocks off the floor, density outside
    (0, 1], stations off the floor edge or unreachable through lanes, more
    robots than free cells, a ``tuning:`` range that is empty or outside what
    its parameter's owner accepts (fc_tunables), a floor of more than
    MAX_FLOOR_CELLS cells or more than MAX_BLOCKS blocks (refused before
    anything is built).
    """
    shipped = not name_or_path.endswith((".yaml", ".yml"))
    if shipped:
        path = MAPS_DIR.joinpath(f"{name_or_path}.yaml")
        label = str(path)
    else:
        path = pathlib.Path(name_or_path)
        label = os.path.relpath(path) if path.is_absolute() else name_or_path
    try:
        with path.open(encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except FileNotFoundError:
        names = sorted(p.name[:-len(".yaml")] for p in MAPS_DIR.iterdir() if p.name.endswith(".yaml"))
        hint = f" (shipped maps: {', '.join(names)}; or a .yaml path)" if shipped else ""
        raise FloorError(f"{label}: no such map{hint}") from None
    except yaml.YAMLError as err:
        raise FloorError(f"{label}: not valid YAML ({err})") from None
    return build_floor(doc, label)


def build_floor(doc: object, label: str = "<map>") -> Floor:
    """Validate a parsed map document and build its Floor (see load_floor)."""
    v = _Validator(label)
    doc = v.mapping(doc, "", _TOP_KEYS, required=("floor", "blocks", "stations"))
    fl = v.mapping(doc["floor"], "floor", _FLOOR_KEYS, required=("width_cells", "height_cells"))
    width = v.integer(fl["width_cells"], "floor.width_cells", 1)
    height = v.integer(fl["height_cells"], "floor.height_cells", 1)
    if width * height > MAX_FLOOR_CELLS:
        v.fail("floor", f"{width} x {height} = {width * height} cells, more than the {MAX_FLOOR_CELLS} "
                        f"a floor may have (MAX_FLOOR_CELLS)")
    cell_m = v.number(doc.get("cell_m", 1.2), "cell_m", 0.1, 10.0)
    bl = v.mapping(doc["blocks"], "blocks", _BLOCK_KEYS, required=tuple(_BLOCK_KEYS))
    size = v.integer(bl["size_cells"], "blocks.size_cells", 2, 20)
    rows = v.integer(bl["rows"], "blocks.rows", 1)
    cols = v.integer(bl["cols"], "blocks.cols", 1)
    if rows * cols > MAX_BLOCKS:
        v.fail("blocks", f"{rows} x {cols} = {rows * cols} blocks, more than the {MAX_BLOCKS} "
                         f"a floor may have (MAX_BLOCKS)")
    lane = v.integer(bl["lane_cells"], "blocks.lane_cells", 1, 10)
    origin = bl["origin_cells"]
    if not (isinstance(origin, list) and len(origin) == 2):
        v.fail("blocks.origin_cells", "must be [x, y]")
    ox = v.integer(origin[0], "blocks.origin_cells[0]", 0)
    oy = v.integer(origin[1], "blocks.origin_cells[1]", 0)
    density = v.number(bl["storage_density"], "blocks.storage_density", 0.0, None)
    if not 0.0 < density <= 1.0:
        v.fail("blocks.storage_density", f"must be in (0, 1], got {density}")
    if ox < lane or oy < lane:
        v.fail("blocks.origin_cells", f"leaves no perimeter lane of {lane} cells on the west/south side")
    pitch = size + lane
    for name, lim, start, count in (("cols", width, ox, cols), ("rows", height, oy, rows)):
        far = start + count * pitch  # far perimeter lane ends here
        if far > lim:
            v.fail(f"blocks.{name}",
                   f"block {count - 1} and its perimeter lane end at cell {far}: off the floor ({lim} cells)")
    pods_per_block = round(density * size * size)
    if pods_per_block < 1:
        v.fail("blocks.storage_density", "leaves no pod in a block")
    if pods_per_block >= size * size:
        v.fail("blocks.storage_density", f"{density} leaves no free cell in a block (digouts need one)")

    st = v.mapping(doc["stations"], "stations", _STATIONS_KEYS, required=("list",))
    nominal = v.integer(st.get("nominal_queue", 2), "stations.nominal_queue", 1, 100)
    queue_cells = v.integer(st.get("queue_cells", 4), "stations.queue_cells", 1, 100)
    pick_s = v.number(st.get("pick_time_s", 12.0), "stations.pick_time_s", 0.1, 3600.0)
    pick_cv = v.number(st.get("pick_cv", 0.5), "stations.pick_cv", 0.0, 5.0)
    if not isinstance(st["list"], list) or not st["list"]:
        v.fail("stations.list", "must be a non-empty list")

    floor = Floor(name=str(doc.get("name", label)), source=label, cell_m=cell_m, width=width, height=height,
                  size=size, lane_cells=lane, block_rows=rows, block_cols=cols, density=density,
                  nominal_queue=nominal, queue_cells=queue_cells, pick_time_s=pick_s, pick_cv=pick_cv,
                  default_robots=0, stations=[])
    _build_lanes(floor, ox, oy)
    blocked = _block_cells(floor)
    grid = (ox - lane, oy - lane, ox + cols * pitch, oy + rows * pitch)
    for i, ob in enumerate(fl.get("obstacles") or []):
        where = f"floor.obstacles[{i}]"
        if not (isinstance(ob, list) and len(ob) == 4):
            v.fail(where, "must be [x, y, w, h]")
        x0, y0, w, h = (v.integer(val, where, 0) for val in ob)
        if x0 + w > width or y0 + h > height:
            v.fail(where, "off the floor")
        if x0 < grid[2] and x0 + w > grid[0] and y0 < grid[3] and y0 + h > grid[1]:
            v.fail(where, "overlaps the block grid or its lanes")
        blocked.update((x0 + dx, y0 + dy) for dx in range(w) for dy in range(h))
    ids = set()
    for i, raw in enumerate(st["list"]):
        where = f"stations.list[{i}]"
        raw = v.mapping(raw, where, _STATION_KEYS, required=("position",))
        sid = str(raw.get("id", f"S{i}"))
        if sid in ids:
            v.fail(f"{where}.id", f"duplicate station id {sid!r}")
        ids.add(sid)
        pos = raw["position"]
        if not (isinstance(pos, list) and len(pos) == 2):
            v.fail(f"{where}.position", "must be [x, y]")
        x, y = v.integer(pos[0], f"{where}.position[0]"), v.integer(pos[1], f"{where}.position[1]")
        if not (0 <= x < width and 0 <= y < height):
            v.fail(f"{where}.position", f"({x}, {y}) off the floor")
        if x not in (0, width - 1) and y not in (0, height - 1):
            v.fail(f"{where}.position", f"({x}, {y}) is not on the floor edge")
        if (x, y) in blocked:
            v.fail(f"{where}.position", f"({x}, {y}) is inside a storage block or obstacle")
        node, dist = _nearest_crossing(floor, blocked, x, y)
        if node < 0:
            v.fail(f"{where}.position", f"({x}, {y}) unreachable: no lane leads to it")
        floor.stations.append(Station(sid, x, y, node, dist))
    robots = v.integer(doc.get("robots", 1), "robots", 1)
    if robots > floor.cells_without_pod():
        v.fail("robots", f"{robots} robots exceed the {floor.cells_without_pod()} cells without a pod")
    floor.default_robots = robots
    floor.tuning_ranges = _tuning(v, doc.get("tuning"))
    return floor


def _tuning(v: _Validator, raw: object) -> dict[str, tuple[float, float]]:
    """The optional ``tuning:`` section: ``{name: [lower, upper]}`` for tunable
    names (fc_tunables), each inside what its owner node accepts."""
    if raw is None:
        return {}
    raw = v.mapping(raw, "tuning", set(TUNABLES))
    ranges = {}
    for name, pair in raw.items():
        where = f"tuning.{name}"
        if not (isinstance(pair, list) and len(pair) == 2):
            v.fail(where, f"must be [lower, upper], got {pair!r}")
        lo, hi = TUNABLES[name].accepted
        lower, upper = (v.number(x, f"{where}[{i}]") for i, x in enumerate(pair))
        for i, x in enumerate((lower, upper)):
            if not lo <= x <= hi:
                v.fail(f"{where}[{i}]", f"{x:g} outside [{lo:g}, {hi:g}], the range of the {name} parameter")
        if not lower < upper:
            v.fail(where, f"needs lower < upper, got [{lower:g}, {upper:g}]")
        ranges[name] = (lower, upper)
    return ranges


class _Validator:
    def __init__(self, label: str):
        self.label = label

    def fail(self, where: str, why: str) -> NoReturn:
        raise FloorError(f"{self.label}: {where}: {why}" if where else f"{self.label}: {why}")

    def mapping(self, raw: object, where: str, allowed: set[str], required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(raw, dict):
            self.fail(where, "must be a mapping")
        unknown = sorted(str(k) for k in raw if k not in allowed)
        if unknown:
            self.fail(f"{where}.{unknown[0]}" if where else unknown[0], "unknown key")
        for key in required:
            if key not in raw:
                self.fail(f"{where}.{key}" if where else key, "missing")
        return raw

    def integer(self, raw: Any, where: str, lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            self.fail(where, f"must be an integer, got {raw!r}")
        if (lo is not None and raw < lo) or (hi is not None and raw > hi):
            self.fail(where, f"{raw} out of range [{lo}, {hi}]")
        return raw

    def number(self, raw: Any, where: str, lo: float | None = None, hi: float | None = None) -> float:
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or raw != raw:
            self.fail(where, f"must be a number, got {raw!r}")
        if (lo is not None and raw < lo) or (hi is not None and raw > hi):
            self.fail(where, f"{raw} out of range [{lo}, {hi}]")
        return float(raw)


def _build_lanes(floor: Floor, ox: int, oy: int) -> None:
    """Crossings, directed segments and each block's boundary-cell exits."""
    n, lane, pitch = floor.size, floor.lane_cells, floor.pitch
    ncx, ncy = floor.block_cols + 1, floor.block_rows + 1
    floor.node_xy = [(ox - lane + i * pitch, oy - lane + j * pitch) for j in range(ncy) for i in range(ncx)]
    floor.node_in = [[] for _ in range(ncx * ncy)]
    cap = pitch * max(1, lane // 2)
    seg_of = {}

    def add(a: int, b: int, direction: int) -> None:
        seg_of[(a, b)] = len(floor.seg_src)
        floor.node_in[b].append(len(floor.seg_src))
        floor.seg_src.append(a)
        floor.seg_dst.append(b)
        floor.seg_dir.append(direction)
        floor.seg_cells.append(pitch)
        floor.seg_cap.append(cap)

    for j in range(ncy):
        for i in range(ncx):
            a = j * ncx + i
            if i + 1 < ncx:
                add(a, a + 1, EAST)
                add(a + 1, a, WEST)
            if j + 1 < ncy:
                add(a, a + ncx, NORTH)
                add(a + ncx, a, SOUTH)
    floor.block_origin = [(ox + c * pitch, oy + r * pitch) for r in range(floor.block_rows)
                          for c in range(floor.block_cols)]
    floor.boundary = tuple(r in (0, n - 1) or c in (0, n - 1) for r in range(n) for c in range(n))
    floor.depth = tuple(min(r, c, n - 1 - r, n - 1 - c) for r in range(n) for c in range(n))
    floor.neighbours = tuple(tuple(rr * n + cc for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))
                                   if 0 <= rr < n and 0 <= cc < n) for r in range(n) for c in range(n))
    for b in range(floor.n_blocks):
        r, c = divmod(b, floor.block_cols)
        sw, se = r * ncx + c, r * ncx + c + 1
        nw, ne = sw + ncx, se + ncx
        exits = []
        for k in range(n * n):
            kr, kc = divmod(k, n)
            options = []
            # (condition, crossing, other crossing of that side, cells to crossing)
            for ok, node, other, cells in (
                (kr == 0, sw, se, kc + 1), (kr == 0, se, sw, n - kc),
                (kr == n - 1, nw, ne, kc + 1), (kr == n - 1, ne, nw, n - kc),
                (kc == 0, sw, nw, kr + 1), (kc == 0, nw, sw, n - kr),
                (kc == n - 1, se, ne, kr + 1), (kc == n - 1, ne, se, n - kr),
            ):
                if ok:
                    options.append(BlockExit(node, seg_of[(other, node)], seg_of[(node, other)], cells))
            exits.append(options)
        floor.block_exits.append(exits)


def _block_cells(floor: Floor) -> set[tuple[int, int]]:
    cells = set()
    for ox, oy in floor.block_origin:
        for dy in range(floor.size):
            for dx in range(floor.size):
                cells.add((ox + dx, oy + dy))
    return cells


def _nearest_crossing(floor: Floor, blocked: set[tuple[int, int]], x: int, y: int) -> tuple[int, int]:
    """Crossing nearest to (x, y) through lane cells, and its distance; -1 if none."""
    lane = floor.lane_cells
    corner = {}
    for node, (nx, ny) in enumerate(floor.node_xy):
        for dy in range(lane):
            for dx in range(lane):
                corner[(nx + dx, ny + dy)] = node
    dist = {(x, y): 0}
    frontier = collections.deque([(x, y)])
    while frontier:
        cx, cy = frontier.popleft()
        if (cx, cy) in corner:
            return corner[(cx, cy)], dist[(cx, cy)]
        for nx, ny in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
            if 0 <= nx < floor.width and 0 <= ny < floor.height and (nx, ny) not in blocked \
                    and (nx, ny) not in dist:
                dist[(nx, ny)] = dist[(cx, cy)] + 1
                frontier.append((nx, ny))
    return -1, 0
