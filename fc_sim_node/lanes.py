"""Travel lanes and crossings: where laden robots drive, and congestion.

A lane between two crossings is one directed ``LaneSegment`` per direction,
with a robot capacity. A robot enters the next segment only when it has room
and nobody waits at its mouth; otherwise it waits at the end of its current
segment, which it keeps occupying, so queues spill back. Segments are
single-file (no overtaking): a robot that reaches the end behind one that
has not left waits behind it. A crossing passes one robot per
``crossing_s``. A robot that has waited ``deadlock_timeout_s`` enters at
once, over capacity if the segment is still full (back-off, counted as a
deadlock recovery), so no wait chain lasts for ever. Waits at a mouth are
counted for the regime report (``Metrics.crossing_change``), changing no event.

Unladen robots (digout crews, shuffle helpers) drive to a block through the
lanes too, sharing segments and crossings with laden ones (``send_unladen``);
only inside blocks do they pass under stored pods. With
``unladen_in_lanes`` off they drive straight under the pods and never load
the lanes (the model before the option existed).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

from mypy_extensions import mypyc_attr

from fc_sim_node.events import EventKind
from fc_sim_node.fleet import StationGoal, StoreGoal, UnladenGoal
from fc_sim_node.resource import LaneSegment

if TYPE_CHECKING:
    from fc_sim_node.events import EventQueue
    from fc_sim_node.fleet import Fleet
    from fc_sim_node.floor import Floor
    from fc_sim_node.kinematics import Kinematics
    from fc_sim_node.metrics import Metrics


class StationsPeer(Protocol):
    """What the lanes ask of the stations (fc_sim_node.stations)."""

    def arrive(self, r: int, s: int) -> None: ...

    def leave_space(self, r: int, s: int) -> None: ...


class StoragePeer(Protocol):
    """What the lanes ask of the storage (fc_sim_node.storage)."""

    def reach_cell(self, r: int) -> None: ...

_SEG_END, _WAIT_TIMEOUT, _WAKE, _HEAD = EventKind.SEG_END, EventKind.WAIT_TIMEOUT, EventKind.WAKE, EventKind.HEAD


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Lanes:
    """The lane segments and crossings of one floor, and robots' trips along them."""

    def __init__(self, floor: Floor, events: EventQueue, kin: Kinematics, fleet: Fleet,
                 metrics: Metrics, deadlock_timeout_s: float, unladen_in_lanes: bool = True):
        self.floor = floor
        self.unladen_in_lanes = unladen_in_lanes
        self.segments = [LaneSegment(s, cap) for s, cap in enumerate(floor.seg_cap)]
        self.crossing_free = [0.0] * floor.n_nodes    # when a crossing is clear for the next robot
        self.deadlock_timeout_s = deadlock_timeout_s
        self._events, self._kin, self._fleet, self._metrics = events, kin, fleet, metrics

    def connect(self, stations: StationsPeer, storage: StoragePeer) -> None:
        self._stations, self._storage = stations, storage

    def rebase(self, t_s: float) -> None:
        """Time ``t_s`` becomes the new zero: when each crossing and segment end clears moves back by it."""
        self.crossing_free = [t - t_s for t in self.crossing_free]
        for seg in self.segments:
            seg.last_exit -= t_s

    # ------------------------------------------------------------ holding

    def release_hold(self, r: int) -> None:
        """Robot ``r`` leaves the lane segment or queue space it occupies, if any."""
        fleet = self._fleet
        h = fleet.hold[r]
        if h is None:
            return
        if type(h) is not LaneSegment:
            self._stations.leave_space(r, h.index)
            return
        fleet.leave_segment(r)
        self._metrics.lane_change(-1)
        users = h.users
        if users[0] == r:
            users.popleft()
            if users and fleet.blocked[users[0]]:
                self._events.push(self._events.now, _HEAD, users[0], h.index)
        else:
            users.remove(r)
        if h.waiters:
            self._events.push(self._events.now, _WAKE, h.index, 0)

    def request_segment(self, r: int, seg: int, cells: int, crossing: bool = True) -> None:
        """Enter ``seg`` for ``cells`` cells now if it admits, else wait at its
        mouth. ``crossing``: the robot starts at the segment's crossing."""
        segment = self.segments[seg]
        if segment.admits():
            self._enter(r, seg, cells, crossing)
            return
        fleet = self._fleet
        token = fleet.wait_at_mouth(r)
        segment.waiters.append((r, cells, crossing))
        self._metrics.crossing_change(1)
        self._events.push(self._events.now + self.deadlock_timeout_s, _WAIT_TIMEOUT, r, (seg, token))

    def _enter(self, r: int, seg: int, cells: int, crossing: bool) -> None:
        """Robot ``r`` enters ``seg``; one starting at a crossing waits until
        the previous robot has cleared it."""
        f, fleet, kin = self.floor, self._fleet, self._kin
        now = self._events.now
        from_stop = not fleet.moving[r]
        t = cells * kin.cell_s
        if crossing:
            src = f.seg_src[seg]
            delay = self.crossing_free[src] - now
            if delay > 0:
                t += delay
                from_stop = True
            self.crossing_free[src] = now + max(delay, 0.0) + kin.crossing_s
        if f.seg_dir[seg] != fleet.heading[r]:
            t += kin.turn_s
            from_stop = True
            fleet.turn(r, f.seg_dir[seg])
        if from_stop:
            t += kin.accel_pen_s
        self.release_hold(r)
        segment = self.segments[seg]
        segment.users.append(r)
        self._metrics.lane_change(1)
        end = max(now + t, segment.last_exit + kin.cell_s)
        segment.last_exit = end
        fleet.enter_segment(r, segment)
        self._events.push(end, _SEG_END, r, seg)

    # ------------------------------------------------------------ events

    def on_wake(self, seg: int, _unused: object) -> None:
        """Admit robots waiting at the mouth of ``seg`` while it has room."""
        segment = self.segments[seg]
        waiters = segment.waiters
        while waiters and segment.has_room():
            r, cells, crossing = waiters.popleft()
            self._metrics.crossing_change(-1)
            self._fleet.stop_waiting(r)
            self._enter(r, seg, cells, crossing)

    def on_wait_timeout(self, r: int, info: tuple[int, int]) -> None:
        """Deadlock back-off: a robot still waiting on the same wait enters now, over capacity if need be."""
        seg, token = info
        fleet = self._fleet
        if not fleet.waiting[r] or token != fleet.wait_token[r]:
            return
        segment = self.segments[seg]
        for i, (wr, cells, crossing) in enumerate(segment.waiters):
            if wr == r:
                del segment.waiters[i]
                self._metrics.crossing_change(-1)
                fleet.stop_waiting(r)
                self._metrics.deadlock_recoveries += 1
                self._enter(r, seg, cells, crossing)
                fleet.force(r, len(segment.users) > segment.capacity)
                return

    def on_seg_end(self, r: int, seg: int) -> None:
        goal = self._fleet.goal[r]
        if type(goal) is StoreGoal and goal.last_leg:
            # The side lane into the destination block: it turns off mid-lane.
            self._storage.reach_cell(r)
            return
        if self.segments[seg].users[0] != r:
            # Lanes are one robot wide: it waits behind the robot ahead.
            self._fleet.block(r)
            return
        self._at_node(r, seg)

    def on_head(self, r: int, seg: int) -> None:
        fleet = self._fleet
        segment = self.segments[seg]
        if fleet.blocked[r] and fleet.hold[r] is segment and segment.users[0] == r:
            fleet.unblock(r)
            self._at_node(r, seg)

    # ------------------------------------------------------------ routing

    def send_unladen(self, r: int, node: int, xy: tuple[float, float],
                     on_arrival: Callable[[int, float], None]) -> None:
        """Unladen robot ``r``, at its crossing, drives through the lanes to
        crossing ``node`` (at once when it is there already or when unladen
        robots do not use the lanes), walks in under the pods to cell ``xy``
        and calls ``on_arrival(r, t)`` with the time it reaches the cell."""
        fleet = self._fleet
        if not self.unladen_in_lanes or fleet.node[r] == node:
            self._walk_in(r, node, xy, on_arrival)
            return
        fleet.send(r, UnladenGoal(node, xy, on_arrival))
        self.depart_node(r)

    def _walk_in(self, r: int, node: int, xy: tuple[float, float], on_arrival: Callable[[int, float], None]) -> None:
        fleet = self._fleet
        t = self._kin.walk_end(self._events.now, fleet.xy[r], xy)
        fleet.arrive(r, node, xy)
        on_arrival(r, t)

    def _at_node(self, r: int, seg: int) -> None:
        f = self.floor
        node = f.seg_dst[seg]
        self._fleet.arrive(r, node, f.node_xy[node])
        self.depart_node(r)

    def depart_node(self, r: int) -> None:
        """At its crossing, robot ``r`` takes the next segment toward its goal:
        its station's queue space, the side lane into its put-away block, or
        (unladen) the crossing of the block it is sent to."""
        f, fleet = self.floor, self._fleet
        node, goal = fleet.node[r], fleet.goal[r]
        if type(goal) is UnladenGoal:
            if node == goal.node:
                fleet.send(r, None)
                self.release_hold(r)
                fleet.stop(r)
                self._walk_in(r, node, goal.xy, goal.on_arrival)
                return
            seg = f.next_seg_table(goal.node)[node]
            self.request_segment(r, seg, f.seg_cells[seg])
            return
        if type(goal) is StationGoal:
            s = goal.request.station
            st_node = f.stations[s].node
            if node == st_node:
                self._stations.arrive(r, s)
                return
            seg = f.next_seg_table(st_node)[node]
            self.request_segment(r, seg, f.seg_cells[seg])
            return
        if type(goal) is not StoreGoal:
            raise AssertionError(f"robot {r} at crossing {node} has no destination ({goal!r})")
        ex = goal.exit
        if node == ex.node:
            goal.last_leg = True
            self.request_segment(r, ex.seg_in, ex.cells)
            return
        seg = f.next_seg_table(ex.node)[node]
        self.request_segment(r, seg, f.seg_cells[seg])

    def leave_block(self, r: int, block: int, cell: int) -> None:
        """Laden robot ``r`` at boundary ``cell`` of ``block`` starts its lane
        trip by the side lane that leads soonest to its goal."""
        f, fleet = self.floor, self._fleet
        goal = fleet.goal[r]
        if type(goal) is StationGoal:
            dest = f.stations[goal.request.station].node
        elif type(goal) is StoreGoal:
            dest = goal.exit.node
        else:
            raise AssertionError(f"robot {r} leaves block {block} with no destination ({goal!r})")
        best = min(f.block_exits[block][cell], key=lambda e: (e.cells + f.pitch * f.hops(e.node, dest), e.node))
        fleet.stop(r)
        self.request_segment(r, best.seg, best.cells, crossing=False)
