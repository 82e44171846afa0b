"""Pick stations: retrieval requests, queue space, picks, logout and login.

Each online station keeps up to ``queue_limit = max(1, round(rho *
nominal_queue))`` requests outstanding (issued and not yet presented) and
issues a new one whenever it is below. Robots bringing pods enter its queue
space (``queue_cells``) when it has room, else wait at its crossing,
blocking the lane. The station picks the first arrived robot of its queue
(gamma-distributed pick time); the pod then goes back to storage.
"""

from __future__ import annotations

import collections
import random
from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol

from mypy_extensions import mypyc_attr

from fc_sim_node.events import EventKind
from fc_sim_node.fleet import RobotState, StationGoal
from fc_sim_node.request import Request
from fc_sim_node.resource import QueueSpace

if TYPE_CHECKING:
    from fc_sim_node.events import EventQueue
    from fc_sim_node.fleet import Fleet
    from fc_sim_node.floor import Floor
    from fc_sim_node.kinematics import Kinematics
    from fc_sim_node.metrics import Metrics


class LanesPeer(Protocol):
    """What a station asks of the lanes (fc_sim_node.lanes)."""

    def depart_node(self, r: int) -> None: ...

    def release_hold(self, r: int) -> None: ...


class StoragePeer(Protocol):
    """The pods a station asks for, and the put-away after a pick (fc_sim_node.storage)."""

    pod_block: list[int]
    pod_requested: list[bool]
    demand: list[int]

    def draw_pod(self) -> int: ...

    def put_away(self, r: int, from_node: int, from_block: int | None = None, from_cell: int | None = None) -> None: ...


class _Run(Protocol):
    @property
    def req(self) -> Request: ...


class DigoutsPeer(Protocol):
    """The requests being dug out, and the dispatcher's flag (fc_sim_node.digout)."""

    dirty: bool

    @property
    def runs(self) -> Mapping[int, _Run]: ...

_AT_STATION, _PICK_DONE = EventKind.AT_STATION, EventKind.PICK_DONE


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Stations:
    """The floor's stations and the requests they have issued.

    ``pending`` holds requests waiting for a plan, oldest first (the
    dispatcher's queue); ``pending_by_pod`` indexes them by pod.
    """

    def __init__(self, floor: Floor, events: EventQueue, kin: Kinematics, fleet: Fleet, rng: random.Random):
        ns = len(floor.stations)
        self.floor = floor
        self.rng = rng
        self.rho = 0.0
        self.online = [True] * ns
        self.outstanding = [0] * ns          # issued and not yet presented
        self.outstanding_total = 0
        self.space = [QueueSpace(s, floor.queue_cells) for s in range(ns)]
        self.busy_since: list[float | None] = [None] * ns   # start of the pick under way
        self.busy_s = [0.0] * ns
        self.served = [0] * ns
        self.pending: list[Request] = []
        self.pending_by_pod: dict[int, Request] = {}
        self._req_seq = 0
        self._events, self._kin, self._fleet = events, kin, fleet

    def connect(self, lanes: LanesPeer, storage: StoragePeer, digouts: DigoutsPeer, metrics: Metrics) -> None:
        self._lanes, self._storage, self._digouts, self._metrics = lanes, storage, digouts, metrics

    @property
    def queue_limit(self) -> int:
        return max(1, round(self.rho * self.floor.nominal_queue))

    def set_rho(self, rho: float) -> None:
        """Queue scale from now on; every station tops up at once."""
        self.rho = rho
        for s in range(len(self.online)):
            self.issue_requests(s)

    def rebase(self, t_s: float) -> None:
        """Time ``t_s`` becomes the new zero: every request's times move back
        by it; picks under way, time spent picking and picks served count
        from the new zero."""
        presented = [g.request for g in self._fleet.goal
                     if type(g) is StationGoal and g.request.t_presented is not None]
        for req in self.live_requests() + presented:
            req.t_issued -= t_s
            if req.t_presented is not None:
                req.t_presented -= t_s
        self.busy_since = [None if since is None else 0.0 for since in self.busy_since]
        self.busy_s = [0.0] * len(self.busy_s)
        self.served = [0] * len(self.served)

    def live_requests(self) -> list[Request]:
        """Requests pending, being dug out, or on their way (issued, not presented)."""
        carried = [g.request for g in self._fleet.goal
                   if type(g) is StationGoal and g.request.t_presented is None]
        return self.pending + [run.req for run in self._digouts.runs.values()] + carried

    # ------------------------------------------------------------ requests

    def issue_requests(self, s: int) -> None:
        """Top station ``s`` up to the queue limit with new requests."""
        limit = self.queue_limit
        storage = self._storage
        while self.online[s] and self.outstanding[s] < limit:
            pod = storage.draw_pod()
            if pod < 0:
                return
            self._metrics.online_change()
            self._req_seq += 1
            req = Request(self._req_seq, s, pod, storage.pod_block[pod], self._events.now)
            storage.pod_requested[pod] = True
            self.outstanding[s] += 1
            self.outstanding_total += 1
            storage.demand[req.block] += 1
            self.pending.append(req)
            self.pending_by_pod[pod] = req
            self._digouts.dirty = True

    def unpend(self, req: Request) -> None:
        """``req`` leaves the dispatcher's queue (planned, or cancelled)."""
        self.pending.remove(req)
        del self.pending_by_pod[req.pod]
        self._storage.demand[req.block] -= 1

    def _drop(self, req: Request) -> None:
        self._storage.pod_requested[req.pod] = False
        self._metrics.online_change()
        self.outstanding[req.station] -= 1
        self.outstanding_total -= 1

    def _redirect(self, req: Request, alive: list[int]) -> None:
        """Give an in-flight request to the least loaded online station
        (robots carrying it follow at their next crossing)."""
        new = min(alive, key=lambda i: (self.outstanding[i], i))
        self.outstanding[req.station] -= 1
        self.outstanding[new] += 1
        req.station = new
        self._metrics.redirected += 1

    def set_online(self, s: int, online: bool) -> None:
        """Log station ``s`` on or off.

        Logging off cancels its pending (not yet planned) requests and
        redirects its in-flight ones to the online station with the fewest
        outstanding requests; with none online, pods wait at their station
        until it logs on again.
        """
        if self.online[s] == online:
            return
        self._metrics.online_change()
        self.online[s] = online
        if online:
            self.issue_requests(s)
            self._try_pick(s)
            return
        for req in [q for q in self.pending if q.station == s]:
            self.unpend(req)
            self._drop(req)
            self._metrics.cancelled += 1
        alive = [i for i, on in enumerate(self.online) if on]
        if not alive:
            return
        fleet = self._fleet
        for r in range(fleet.n):
            goal = fleet.goal[r]
            if type(goal) is StationGoal and goal.request.station == s and goal.request.t_presented is None:
                self._redirect(goal.request, alive)
        for run in self._digouts.runs.values():
            if run.req.station == s:
                self._redirect(run.req, alive)
        # Robots queued here with pods not yet picked leave for their new
        # station; the one being picked and those already leaving stay.
        space = self.space[s]
        leaving = [r for r in space.users if self._unpicked(r)]
        space.users = collections.deque(r for r in space.users if r not in leaving)
        waiters = list(space.waiters)
        space.waiters.clear()
        now = self._events.now
        for r in leaving:
            fleet.leave_queue(r)
            fleet.set_state(r, RobotState.TO_STATION, now)
            self._lanes.depart_node(r)
        for r in waiters:
            fleet.stop_waiting(r)
            self._lanes.depart_node(r)
        self._admit(s)

    def _unpicked(self, r: int) -> bool:
        goal = self._fleet.goal[r]
        return type(goal) is StationGoal and goal.request.t_presented is None

    # ------------------------------------------------------------ queue space

    def arrive(self, r: int, s: int) -> None:
        """Laden robot ``r`` is at station ``s``'s crossing: it enters the
        queue space if that admits, else waits there."""
        if self.space[s].admits():
            self._enter(r, s)
            return
        self._fleet.wait(r)
        self.space[s].waiters.append(r)

    def _admit(self, s: int) -> None:
        """Let robots waiting at station ``s`` into its free queue space."""
        space = self.space[s]
        while space.waiters and space.has_room():
            r = space.waiters.popleft()
            self._fleet.stop_waiting(r)
            self._enter(r, s)

    def _enter(self, r: int, s: int) -> None:
        fleet = self._fleet
        self._lanes.release_hold(r)
        fleet.enter_space(r, self.space[s])
        self.space[s].users.append(r)
        st = self.floor.stations[s]
        now = self._events.now
        fleet.set_state(r, RobotState.AT_STATION, now)
        t = self._kin.stop_to_stop_s(st.approach_cells) if st.approach_cells else 0.0
        self._events.push(now + t + self._kin.accel_pen_s, _AT_STATION, r, s)

    def leave_space(self, r: int, s: int) -> None:
        """Robot ``r`` leaves station ``s``'s queue space: the next may enter."""
        self._fleet.free_space(r)
        try:
            self.space[s].users.remove(r)
        except ValueError:
            pass
        self._admit(s)
        self._try_pick(s)

    # ------------------------------------------------------------ picks

    def on_at_station(self, r: int, s: int) -> None:
        fleet = self._fleet
        if fleet.hold[r] is not self.space[s]:
            return  # sent elsewhere while approaching
        st = self.floor.stations[s]
        fleet.reach_station(r, (st.x, st.y))
        self._try_pick(s)

    def _try_pick(self, s: int) -> None:
        """Start picking the first arrived robot in the queue that brings a pod for ``s``."""
        if self.busy_since[s] is not None or not self.online[s]:
            return
        fleet = self._fleet
        for r in self.space[s].users:
            goal = fleet.goal[r]
            if fleet.arrived[r] and type(goal) is StationGoal and goal.request.station == s:
                break
        else:
            return
        req = goal.request
        f = self.floor
        now = self._events.now
        self.busy_since[s] = now
        # Presentation: the request stops counting against the station's queue.
        self._metrics.online_change()
        self.outstanding[s] -= 1
        self.outstanding_total -= 1
        req.t_presented = now
        cv = f.pick_cv
        if cv > 0:
            shape = 1.0 / (cv * cv)
            pick_s = self.rng.gammavariate(shape, f.pick_time_s / shape)
        else:
            pick_s = f.pick_time_s
        self._events.push(now + pick_s, _PICK_DONE, r, s)
        self.issue_requests(s)
        self._digouts.dirty = True

    def on_pick_done(self, r: int, s: int) -> None:
        fleet = self._fleet
        goal = fleet.goal[r]
        assert type(goal) is StationGoal and goal.request.t_presented is not None
        req = goal.request
        now = self._events.now
        start = self.busy_since[s]
        assert start is not None
        self.busy_s[s] += now - start
        self.busy_since[s] = None
        self.served[s] += 1
        self._metrics.retrieval_done(s, start, req)
        self._storage.pod_requested[req.pod] = False
        fleet.set_state(r, RobotState.PUT_AWAY, now)
        # It keeps its queue space until it enters a lane.
        fleet.picked(r, self.floor.stations[s].node)
        self._storage.put_away(r, fleet.node[r])
        self._try_pick(s)

    def busy_so_far_s(self, s: int, now: float) -> float:
        """Seconds station ``s`` has spent picking, the pick under way included."""
        since = self.busy_since[s]
        return self.busy_s[s] + (now - since if since is not None else 0.0)

