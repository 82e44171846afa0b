"""Storage: which pod stands where, which pods are wanted, and put-away.

Blocks are ``size x size`` cells; ``occ[b][k]`` is the pod on local cell
``k`` of block ``b`` or ``FREE``. A pod off the floor's storage (lifted out
of its block, on a robot) has block ``NOT_STORED``.

Put-away (a picked or dug pod going back to storage) is a policy injected
like the planner: ``PutAwayPolicy.choose`` reserves cells and returns the
robot's ``StoreGoal``. ``PUTAWAY_POLICIES`` names the built-in ones
(``SimConfig.putaway``; docs/simulator.md, "Put-away"): a laden robot enters a
block by a free edge cell and reaches only the cells joined to it through
free cells.
"""

from __future__ import annotations

import bisect
import collections
import functools
import itertools
import random
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, NamedTuple, Protocol

from mypy_extensions import mypyc_attr

from fc_digout.plan import FREE
from fc_sim_node.events import EventKind
from fc_sim_node.fleet import NOT_STORED, RobotState, StoreGoal

if TYPE_CHECKING:
    from fc_sim_node.events import EventQueue
    from fc_sim_node.fleet import Fleet
    from fc_sim_node.floor import Floor
    from fc_sim_node.kinematics import Kinematics
    from fc_sim_node.metrics import Metrics
    from fc_sim_node.request import Request

_STORED = EventKind.STORED


class LanesPeer(Protocol):
    """What a put-away asks of the lanes (fc_sim_node.lanes)."""

    def depart_node(self, r: int) -> None: ...

    def leave_block(self, r: int, block: int, cell: int) -> None: ...

    def release_hold(self, r: int) -> None: ...

    def send_unladen(self, r: int, node: int, xy: tuple[float, float],
                     on_arrival: Callable[[int, float], None]) -> None: ...


class StationsPeer(Protocol):
    """The pending requests by pod, which a stored pod may answer at once (fc_sim_node.stations)."""

    pending_by_pod: dict[int, Request]


class DigoutsPeer(Protocol):
    """The dispatcher: robots freed by a put-away, and its flag (fc_sim_node.digout)."""

    dirty: bool

    def free_robot(self, r: int) -> None: ...

Inward = Callable[[int], tuple[int, tuple[int, ...]]]
"""From the edge cell a put-away enters by: the cell to lower the pod on, and the walk there."""


class PutAwayPolicy(Protocol):
    """Chooses where a laden robot stores its pod. A policy may also have
    ``inward(storage, block, pod)`` (see ``NearestBlockPutAway``): a stowed
    floor is then laid out with it; without, stowing lowers every pod on
    the edge cell it enters by."""

    def choose(self, storage: Storage, from_node: int, exclude: int | None, pod: int) -> StoreGoal | None:
        """Reserve a cell (never in block ``exclude``) for ``pod``, carried by
        a robot at crossing ``from_node``, and return its goal, or None when
        no cell can be had now. The goal must come from ``storage.reserve``,
        which marks its cells reserved and counts the pod inbound
        (``on_stored`` undoes both)."""
        ...


class _WaitingPutAway(NamedTuple):
    """A laden robot that found no cell: it retries from where it is."""

    robot: int
    from_node: int
    from_block: int | None   # block whose boundary cell it stands on, or None at a crossing
    from_cell: int | None


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Storage:
    """Pods in blocks, block flags, popularity, and the put-away trips.

    Each block gets ``storage_density`` of its cells' worth of pods, at
    random cells, and the pods are ranked at random for popularity (both
    drawn from ``rng`` first); then with ``stow_rng`` the put-away policy
    lays them out again. ``draw_pod`` draws a stored, unrequested pod with
    weight ``1 / rank^zipf_s``.
    """

    def __init__(self, floor: Floor, zipf_s: float, rng: random.Random, policy: PutAwayPolicy,
                 shuffle_helpers: bool = True, cell_conflicts: bool = False, stow_rng: random.Random | None = None):
        f = floor
        self.floor = f
        self.policy = policy
        self.shuffle_helpers = shuffle_helpers
        self.cell_conflicts = cell_conflicts
        self.rng = rng
        n_cells, per_block = f.cells_per_block, f.pods_per_block
        self.occ: list[list[int]] = []
        self.pod_block: list[int] = []
        self.pod_cell: list[int] = []
        pod = 0
        for b in range(f.n_blocks):
            cells = sorted(rng.sample(range(n_cells), per_block))
            occ = [FREE] * n_cells
            for k in cells:
                occ[k] = pod
                self.pod_block.append(b)
                self.pod_cell.append(k)
                pod += 1
            self.occ.append(occ)
        self.n_pods = pod
        self.pod_requested = [False] * pod
        self.locked = [False] * f.n_blocks        # a plan is running in the block
        self.inbound = [0] * f.n_blocks           # pods on their way into the block
        self.demand = [0] * f.n_blocks            # pending requests for pods of the block
        self.retry_at = [0.0] * f.n_blocks        # planner back-off ends
        self.reach: list[list[int] | None] = [None] * f.n_blocks   # free edge cells, None when stale
        self.reserved: list[set[int]] = [set() for _ in range(f.n_blocks)]
        # With cell_conflicts: the cells a running plan uses, and per block the
        # requests whose plan needs cells reserved for pods on their way in.
        self.busy: list[frozenset[int]] = [frozenset()] * f.n_blocks
        self.awaiting_inbound: list[set[int]] = [set() for _ in range(f.n_blocks)]
        ranked = list(range(pod))
        rng.shuffle(ranked)
        self._pod_by_rank = ranked
        self.pod_rank = [0] * pod
        for k, p in enumerate(ranked):
            self.pod_rank[p] = k
        acc, self._zipf_cum = 0.0, []
        for k in range(pod):
            acc += 1.0 / (k + 1) ** zipf_s
            self._zipf_cum.append(acc)
        self.home_node = [f.block_exits[b][0][0].node for b in range(f.n_blocks)]
        self.waiting: collections.deque[_WaitingPutAway] = collections.deque()
        if stow_rng is not None:
            for b in range(f.n_blocks):
                self._stow(b, stow_rng)

    def _stow(self, b: int, rng: random.Random) -> None:
        """Lay block ``b``'s pods out again as its put-away policy would have
        stowed them into the empty block, one by one in a random order, each
        from a random free edge cell (the policy's ``inward``, when it has
        one; a pod that reaches no free cell takes the deepest free one)."""
        occ, depth = self.occ[b], self.floor.depth
        pods = [p for p in occ if p != FREE]
        rng.shuffle(pods)
        occ[:] = [FREE] * len(occ)
        inward_of = getattr(self.policy, "inward", None)
        for pod in pods:
            self.reach[b] = None
            entries = self.edge_cells(b)
            if entries:
                entry = entries[rng.randrange(len(entries))]
                inward = inward_of(self, b, pod) if inward_of is not None else None
                cell = inward(entry)[0] if inward is not None else entry
            else:
                cell = max((k for k, p in enumerate(occ) if p == FREE), key=depth.__getitem__)
            occ[cell] = pod
            self.pod_cell[pod] = cell
        self.reach[b] = None

    def connect(self, events: EventQueue, kin: Kinematics, fleet: Fleet, lanes: LanesPeer,
                stations: StationsPeer, digouts: DigoutsPeer, metrics: Metrics) -> None:
        self._events, self._kin, self._fleet, self._lanes = events, kin, fleet, lanes
        self._stations, self._digouts, self._metrics = stations, digouts, metrics

    def rebase(self, t_s: float) -> None:
        """Time ``t_s`` becomes the new zero: the end of each block's planner back-off moves back by it."""
        self.retry_at = [t - t_s for t in self.retry_at]

    # ------------------------------------------------------------ state

    def draw_pod(self) -> int:
        """A stored, unrequested pod by popularity; -1 when 64 draws find none."""
        cum, rng = self._zipf_cum, self.rng
        for _ in range(64):
            k = bisect.bisect_left(cum, rng.random() * cum[-1])
            pod = self._pod_by_rank[min(k, self.n_pods - 1)]
            if not self.pod_requested[pod] and self.pod_block[pod] != NOT_STORED:
                return pod
        return -1

    def edge_cells(self, b: int) -> list[int]:
        """Free, unreserved boundary cells of block ``b`` (a laden robot reaches
        a cell only through free cells, so put-away fills a block from its
        edge), cached in ``reach`` until the block changes."""
        cells = self.reach[b]
        if cells is None:
            occ, res, busy, bnd = self.occ[b], self.reserved[b], self.busy[b], self.floor.boundary
            cells = self.reach[b] = [k for k in range(len(occ))
                                     if bnd[k] and occ[k] == FREE and k not in res and k not in busy]
        return cells

    def reachable(self, b: int, entry: int) -> dict[int, int]:
        """The free cells of block ``b`` a laden robot reaches from edge cell
        ``entry`` through free cells that nothing else holds (reserved for
        another put-away, or used by the running plan), each with the cell
        it is reached from (``entry``: -1), nearest first."""
        occ, res, busy, near = self.occ[b], self.reserved[b], self.busy[b], self.floor.neighbours
        parent = {entry: -1}
        frontier = collections.deque([entry])
        while frontier:
            k = frontier.popleft()
            for nb in near[k]:
                if nb not in parent and occ[nb] == FREE and nb not in res and nb not in busy:
                    parent[nb] = k
                    frontier.append(nb)
        return parent

    def reserve(self, b: int, cells: list[int], from_node: int, shift: tuple[int, ...] = (),
                inward: Inward | None = None) -> StoreGoal:
        """Reserve one of ``cells`` (free edge cells) of block ``b``, the one
        nearest ``from_node`` by lane, or, with a ``shift`` line from a free
        inner cell to the edge, that inner cell; return the robot's goal.
        ``inward(entry)``, when given, picks the cell behind the chosen edge
        cell ``entry`` and the walk there (``StoreGoal.path``)."""
        f = self.floor
        entries = [shift[-1]] if shift else cells
        entry, ex = min(((k, e) for k in entries for e in f.block_exits[b][k]),
                        key=lambda ke: (f.hops(from_node, ke[1].node) * f.pitch + ke[1].cells, ke[0]))
        cell, path = (shift[0], ()) if shift else inward(entry) if inward is not None else (entry, ())
        goal = StoreGoal(b, cell, ex, shift, path)
        self.reserved[b].update(goal.cells())
        self.inbound[b] += 1
        self.reach[b] = None
        return goal

    # ------------------------------------------------------- put-away trips

    def put_away(self, r: int, from_node: int, from_block: int | None = None, from_cell: int | None = None) -> None:
        """Send laden robot ``r`` to a put-away cell and on its way: from
        ``from_cell`` of ``from_block`` when given (a dug pod), else from its
        crossing. With no cell to be had it waits where it is until one frees."""
        goal = self.policy.choose(self, from_node, from_block, self._fleet.pod[r])
        if goal is None:
            self.waiting.append(_WaitingPutAway(r, from_node, from_block, from_cell))
            return
        self._fleet.send(r, goal)
        if from_block is None or from_cell is None:
            self._lanes.depart_node(r)
        else:
            self._lanes.leave_block(r, from_block, from_cell)

    def retry_waiting(self) -> None:
        """Give every robot waiting for a cell another try, in order."""
        for _ in range(len(self.waiting)):
            self.put_away(*self.waiting.popleft())

    def reach_cell(self, r: int) -> None:
        """Robot ``r`` leaves the side lane into its block and lowers the pod.
        For a shuffled put-away a line of pods first shifts one cell inward:
        a helper robot from the idle pool drives there and does the shifts
        (with ``shuffle_helpers``, when one is idle), else ``r`` does them."""
        fleet, kin = self._fleet, self._kin
        goal = fleet.goal[r]
        assert isinstance(goal, StoreGoal)
        self._lanes.release_hold(r)
        lower_s = kin.accel_pen_s + kin.turn_s + kin.lower_s
        if not goal.shift:
            fleet.place(r, self.floor.cell_xy(goal.block, goal.cell))
            if goal.path:
                lower_s += walk_s(goal.path, kin)
            self._events.push(self._events.now + lower_s, _STORED, r, 0)
            return
        # Each inward shift is a lift, a slide and a lower in the block.
        shifts_s = (len(goal.shift) - 1) * (kin.lift_s + kin.slide_s + kin.lower_s)
        fleet.place(r, self.floor.cell_xy(goal.block, goal.shift[-1]))
        if self.shuffle_helpers:
            h = fleet.take_idle(self.home_node[goal.block])
            if h >= 0:
                goal.helper = h
                fleet.set_state(h, RobotState.FETCH, self._events.now)
                self._lanes.send_unladen(h, self.home_node[goal.block], self.floor.cell_xy(goal.block, goal.shift[1]),
                                         functools.partial(self._helper_arrived, r, shifts_s + lower_s))
                return
            self._metrics.shuffles_no_idle_helper += 1
        self._events.push(self._events.now + shifts_s + lower_s, _STORED, r, 0)

    def _helper_arrived(self, r: int, work_s: float, h: int, t: float) -> None:
        """Helper ``h`` is at the first pod to shift at ``t``; ``r`` lowers its pod when the shifts are done."""
        self._fleet.set_state(h, RobotState.IN_BLOCK, self._events.now)
        self._events.push(t + work_s, _STORED, r, 0)

    def on_stored(self, r: int, _unused: object) -> None:
        fleet = self._fleet
        goal = fleet.goal[r]
        assert isinstance(goal, StoreGoal)
        b, cell, shift = goal.block, goal.cell, goal.shift
        pod = fleet.pod[r]
        occ = self.occ[b]
        self.reserved[b].difference_update(goal.cells())
        if shift:
            for into, out in zip(shift, shift[1:]):
                moved = occ[out]
                occ[into], occ[out] = moved, FREE
                self.pod_cell[moved] = into
            self._metrics.shuffled_putaways += 1
            self._metrics.putaway_slides += len(shift) - 1
            cell = shift[-1]
        occ[cell] = pod
        self.pod_block[pod], self.pod_cell[pod] = b, cell
        self.inbound[b] -= 1
        self.reach[b] = None
        fleet.store(r, self.home_node[b])
        self._digouts.free_robot(r)
        if goal.helper >= 0:
            self._digouts.free_robot(goal.helper)
        req = self._stations.pending_by_pod.get(pod)
        if req is not None and req.block != b:
            self.demand[req.block] -= 1
            self.demand[b] += 1
            req.block = b
        if self.inbound[b] == 0 and self.demand[b]:
            self._digouts.dirty = True
        if self.awaiting_inbound[b]:
            self.awaiting_inbound[b].clear()
            self._digouts.dirty = True
        if self.waiting:
            self.retry_waiting()


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class NearestBlockPutAway:
    """Put-away ``edge``: the nearest block (lane hops from the robot) with a
    free edge cell and no plan running (with cell conflicts: a free edge cell
    the running plan does not use), preferring blocks with no pending
    request; there, the edge cell nearest by lane. With no free edge cell on
    the floor, a shuffled put-away into the nearest block with no plan and no
    pod on its way in: the pods between its shallowest free cell and the edge
    shift one cell inward, and the pod is lowered on the edge cell that frees.

    Subclasses choose the cell behind the edge cell (``inward``)."""

    def __init__(self, floor: Floor):
        self.floor = floor
        self._blocks_by_node: dict[int, list[int]] = {}
        self._hole_paths = [hole_path(k, floor.size) for k in range(floor.cells_per_block)]

    def inward(self, storage: Storage, b: int, pod: int) -> Inward | None:
        """How ``pod`` goes on from the edge cell it enters block ``b`` by
        (``Storage.reserve``); None: it is lowered on that edge cell."""
        return None

    def choose(self, storage: Storage, from_node: int, exclude: int | None, pod: int) -> StoreGoal | None:
        f = self.floor
        order = self._blocks_by_node.get(from_node)
        if order is None:
            home = storage.home_node
            order = sorted(range(f.n_blocks), key=lambda b: (f.hops(from_node, home[b]), b))
            self._blocks_by_node[from_node] = order
        locked, demand = storage.locked, storage.demand
        skip_locked = not storage.cell_conflicts
        fallback = None
        for b in order:
            if b == exclude or (skip_locked and locked[b]):
                continue
            cells = storage.edge_cells(b)
            if not cells:
                continue
            if not demand[b]:
                return storage.reserve(b, cells, from_node, inward=self.inward(storage, b, pod))
            if fallback is None:
                fallback = b
        if fallback is not None:
            return storage.reserve(fallback, storage.edge_cells(fallback), from_node,
                                   inward=self.inward(storage, fallback, pod))
        for b in order:
            if b == exclude or locked[b] or storage.inbound[b]:
                continue
            occ = storage.occ[b]
            free = [k for k in range(len(occ)) if occ[k] == FREE]
            if free:
                hole = min(free, key=lambda k: (len(self._hole_paths[k]), k))
                return storage.reserve(b, [hole], from_node, self._hole_paths[hole])
        return None


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class DeepestReachablePutAway(NearestBlockPutAway):
    """Put-away ``deepest``: the block and edge cell of ``edge``, then on
    through free cells to the deepest cell reachable from there (ring depth
    from the block's edge; the nearest of the deepest), as a dense floor
    fills its blocks from the inside."""

    def depth_for(self, storage: Storage, pod: int) -> int:
        """The deepest ring ``pod`` may go to."""
        return self.floor.size

    def inward(self, storage: Storage, b: int, pod: int) -> Inward | None:
        limit = self.depth_for(storage, pod)
        if limit == 0:
            return None
        depth = self.floor.depth

        def walk(entry: int) -> tuple[int, tuple[int, ...]]:
            parent = storage.reachable(b, entry)
            cell = max((k for k in parent if depth[k] <= limit), key=depth.__getitem__)
            path = []
            k = cell
            while k >= 0:
                path.append(k)
                k = parent[k]
            return cell, tuple(reversed(path)) if cell != entry else ()
        return walk


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class PopularityPutAway(DeepestReachablePutAway):
    """Put-away ``popularity`` (class-based slotting): pods ranked by demand
    are split into classes by ring, in the shares of a block's cells at each
    depth (on 5 x 5 blocks the first 64 % of ranks are edge pods, the next
    32 % ring 1, the last 4 % the centre); a pod goes no deeper than its
    class allows, as deep as it can within that, so fast movers stay near
    the edge."""

    def __init__(self, floor: Floor):
        super().__init__(floor)
        per_depth = collections.Counter(floor.depth)
        cells = floor.cells_per_block
        self._class_bounds = list(itertools.accumulate(per_depth[d] / cells for d in sorted(per_depth)))

    def depth_for(self, storage: Storage, pod: int) -> int:
        q = storage.pod_rank[pod] / storage.n_pods
        return bisect.bisect_right(self._class_bounds, q)


PUTAWAY_POLICIES: dict[str, Callable[[Floor], PutAwayPolicy]] = {
    "edge": NearestBlockPutAway, "deepest": DeepestReachablePutAway, "popularity": PopularityPutAway}
"""The built-in put-away policies by ``SimConfig.putaway`` name."""


def walk_s(path: Sequence[int], kin: Kinematics) -> float:
    """A laden robot's walk along ``path`` (adjacent cells of a block): each
    straight run from standstill to standstill, a turn between runs."""
    total, steps, last = 0.0, 0, 0
    for a, b in zip(path, path[1:]):
        if b - a != last and steps:
            total += kin.stop_to_stop_s(steps) + kin.turn_s
            steps = 0
        steps += 1
        last = b - a
    return total + kin.stop_to_stop_s(steps) if steps else total


def hole_path(k: int, n: int) -> tuple[int, ...]:
    """Cells from local cell ``k`` straight to the nearest edge of an n x n block."""
    r, c = divmod(k, n)
    dr, dc = min(((-1, 0, r), (1, 0, n - 1 - r), (0, -1, c), (0, 1, n - 1 - c)), key=lambda d: d[2])[:2]
    path = [k]
    while 0 < r < n - 1 and 0 < c < n - 1:
        r, c = r + dr, c + dc
        path.append(r * n + c)
    return tuple(path)
