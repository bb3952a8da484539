"""Robots over the network: each camera process sees, owns and orders its robots; robots are processes.

Composed at the command level (network/ never imports this): `register` adds the `agv` and
`observe` commands and puts `TrafficService` into every `camera` process (`network up` starts them),
idle until a robot speaks on the site. Keys (all under `discmahn/<site>/robot/<marker>/`):

- `body`: the robot process's true pose, put every frame. It stands in for the photons: a camera
  draws the robots whose body lies in its view into its rendered frame and finds them there by
  ArUco (`localise.MarkerFinder`), and the observer judges by it; no camera reads a pose from it.
- `goal`: where the robot wants to go next ({seq, goal}), what `robot --to` asks of a camera.
- `command`: what the owning camera sends every frame it saw the robot: its estimated pose, the
  stretch of path the robot may drive, and the goals it has reached. A robot that hears nothing
  for `RobotOptions.failsafe_s` stops (`drive.Agv`).

Between cameras, as requests on the camera keys (`RpcServer`, schemas below): `occupancy` (a view,
for the shared lattice), `tables`, `reserve`, `drop`, `progress` and `order` (the reservations each
camera holds for its own nodes), `handover` (a robot, its plan and its track, to the camera whose
part it has entered; that camera takes it only once it finds the marker itself) and `waits` (who
waits for whom, for the cycle search).

Traffic is `traffic.py`'s, spread out: the owner plans a robot's leg in the corridor round its
D-A* route (its own camera's `plan` query) on a snapshot of the tables of the cameras owning the
corridor's nodes (`tables`, one request each; every live camera's, on the whole lattice, when
the corridor holds no plan), then reserves the plan in every camera it crosses,
each checking it against what it holds now; one refusal drops it everywhere (retried after
`retry_s`), so two cameras planning at once never both get a place. The robot's old reservations
go only once every camera holds the new ones (the same robot's two plans never conflict). Each
camera hears how far every robot whose plan crosses it has got (`progress`) and answers `order`
for its nodes: whether the robot must wait for another one first (`Traffic.blocker`'s rule). Plan
steps follow the shared clock (`time.time()`; one machine here, synchronised clocks across many).

A static change of a camera's own map (its living map's version moved) closes the lattice nodes
of its own the change took away (`TrafficService._follow_map`): refused, ordered shut, left out
by every planner, their robots re-planned. Node ids stay those of the lattice made at the start
(they are what the cameras exchange), so free space a change opens is not added.

Why no robot is lost in a cycle of waits across cameras: the argument of `traffic` uses only the
planned steps of the reservations and the rule that a robot waits only for one with a conflicting
reservation at an earlier step it has not moved past. Both hold here unchanged: each reservation
is checked by the camera that holds it against everything that camera holds (so the one-step gap
holds across plans made by different cameras), and `order` answers from that camera's table and
the progress it heard. Progress heard late only makes a robot wait longer for one that truly was
earlier, never for a later one; so along a chain of waits the planned steps fall strictly, across
camera borders as within one view, and no cycle can close. A cycle could still form after a plan
is dropped mid-way (a deadlock broken, a camera gone); so an owner whose robot has waited for the
same robot `PROBE_S` asks every live camera for its waits (`waits`: each camera knows the waits of
the robots it owns, and who owns which), follows the chain across cameras (`find_cycle`) and, if it
closes, the owner of the robot in it with the latest plan parks it where it stands and plans it
again (as `traffic.break_cycle`); the robots that held a place in conflict with it are told by
their owners to plan again too (`replan`).
"""
from __future__ import annotations

import base64
import logging
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Annotated

import msgspec
import numpy as np

from discmahn.config import LiveOptions, RobotOptions, TrafficOptions
from discmahn.errors import DiscmahnError, InputError, NetworkError
from discmahn.layout import Layout
from discmahn.network.messages import MAX_ITEMS, Coord
from discmahn.robots.body import Pose
from discmahn.robots.drive import along
from discmahn.robots.traffic import (
    FOREVER,
    CameraTable,
    Plan,
    Traffic,
    Visit,
    find_cycle,
    occupancy,
)

log = logging.getLogger("discmahn.robots")

FPS = LiveOptions().fps  # the cameras' frame rate, and the robots' control loop
PROBE_S = 1.0  # a robot waiting this long for the same robot makes its owner look for a cycle
SCAN_S = 0.5  # a camera scans its whole view (for robots it does not track or lost), at most this often
BODY_FRESH_S = 0.3  # a body older than this is not drawn (its robot process has gone)
LOST_FRAMES = 3  # an owned robot its window missed this many frames running is looked for in the whole view
WINDOW_SLACK_PX = 6.0  # a track's window: the body, one frame's drive and this
GONE_S = 3.0  # an owned robot unseen, whose process put no body this long, has gone: its reservations go
CLASH_S = 1.0  # bodies of one marker from two processes this recently: a clash, told to both
CLOSED = -2  # `reserve`'s `who` and `order`'s blocker for a node a static map change took away (-1: none)


def robot_key(site: str, marker: int | str, what: str) -> str:
    return f"discmahn/{site}/robot/{marker}/{what}"


def plan_step(opts: TrafficOptions, robot: RobotOptions, now: float | None = None) -> int:
    """The plan step now on the shared clock: a step lasts one lattice step at top speed."""
    return int((time.time() if now is None else now) * robot.max_speed_px_s / opts.grid_px)


# ---- wire schemas ----------------------------------------------------------------------------

Marker = Annotated[int, msgspec.Meta(ge=0, le=1 << 16)]
NodeId = Annotated[int, msgspec.Meta(ge=0, le=1 << 24)]
Step = Annotated[int, msgspec.Meta(ge=-(1 << 62), le=1 << 62)]
Pairs = Annotated[list[tuple[Step, NodeId]], msgspec.Meta(max_length=1 << 16)]


class _Strict(msgspec.Struct, forbid_unknown_fields=True):
    pass


class Body(_Strict):
    marker: Marker
    x: Coord
    y: Coord
    heading: Annotated[float, msgspec.Meta(ge=-10.0, le=10.0)]
    stamp: float
    done: bool = False
    origin: Annotated[str, msgspec.Meta(max_length=128)] = ""  # which process puts it (host:pid)


class Goal(_Strict):
    marker: Marker
    seq: Annotated[int, msgspec.Meta(ge=0, le=MAX_ITEMS)]
    goal: tuple[Coord, Coord] | None


class Command(_Strict):
    camera: int
    stamp: float
    pose: tuple[Coord, Coord, float]
    path: Annotated[list[tuple[Coord, Coord]], msgspec.Meta(max_length=MAX_ITEMS)]
    reached: int  # goals reached so far (seq of the next one)
    clash: bool = False  # the camera hears this marker's body from two processes (`CLASH_S`)


class OccupancyRequest(_Strict):
    pass


class TablesRequest(_Strict):
    since: Step


class ReserveRequest(_Strict):
    robot: Marker
    plan: Step
    at: Step
    steps: Pairs  # (step, node) of everything the plan occupies
    last: tuple[NodeId, Step] | None = None  # the node it parks on, from this step
    force: bool = False  # a robot parked where it stands: it is there, whatever was promised


class DropRequest(_Strict):
    robot: Marker
    plan: Step


class ProgressRequest(_Strict):
    robot: Marker
    at: Step


class OrderRequest(_Strict):
    robot: Marker
    checks: Pairs  # (start step, node)


class Handover(_Strict):
    robot: Marker
    x: Coord
    y: Coord
    heading: float
    state: dict


class WaitsRequest(_Strict):
    pass


class ReplanRequest(_Strict):
    robot: Marker


KINDS: dict[str, type[msgspec.Struct]] = {
    "occupancy": OccupancyRequest, "tables": TablesRequest, "reserve": ReserveRequest, "drop": DropRequest,
    "progress": ProgressRequest, "order": OrderRequest, "handover": Handover, "waits": WaitsRequest,
    "replan": ReplanRequest,
}


def _decode(data: bytes, kind: type[msgspec.Struct]):
    """A robot-key sample, or None when it is not one (a bad sample is dropped, never served)."""
    try:
        return msgspec.json.decode(data, type=kind)
    except (msgspec.DecodeError, msgspec.ValidationError):
        return None


# ---- one camera's reservations ----------------------------------------------------------------

class NodeTable:
    """The reservations one camera holds for its own nodes, by robot and plan: a new plan is
    checked against what the other robots hold here now and taken whole or refused.

    A plan leaves here, for each of its places on a node u (step t) in this camera's part, the
    place itself, and on every node of this camera in conflict with u the marks of steps t-1 to
    t+1 (for good from its parking step on the nodes round where it parks). Two plans in conflict
    (one on u at t, the other on v beside it at t' within a step) meet at the camera of u: the
    first's place and the second's marks, or the other way round. So each camera checks a new plan
    both ways, its places against the marks held and its marks against the places held, and the
    one of two plans that comes second to the camera where they meet is refused there, whichever
    camera planned either and in whichever order they reserved elsewhere."""

    def __init__(self, roadmap, cam_id: int) -> None:
        self.roadmap, self.id = roadmap, cam_id
        self.held: dict[tuple[int, int], dict] = {}
        self.at: dict[int, int] = {}  # robot -> start step of its current visit (heard from its owner)
        self.table = CameraTable(cam_id)
        self.places: dict[int, dict[int, set[int]]] = {}  # node -> step -> robots standing there
        self.parked: dict[int, dict[int, int]] = {}  # node -> robot -> step it parks there from
        self.closed: set[int] = set()  # nodes a static change of this camera's map took away (`close`)

    def _mine(self, u: int) -> list[int]:
        return [int(w) for w in self.roadmap.conflicts[u] if int(self.roadmap.owner[w]) == self.id]

    def reserve(self, robot: int, plan: int, at: int, steps: list[tuple[int, int]],
                last: tuple[int, int] | None, force: bool = False) -> int | None:
        """Take the plan's places here; returns None, or the robot whose reservation conflicts
        (`force`: taken whatever conflicts, for a robot parked where it stands)."""
        own = self.roadmap.owner
        entry = {"covers": [(w, t) for t, u in steps for w in self._mine(u)],
                 "forever": [(w, last[1] - 1) for w in self._mine(last[0])] if last is not None else [],
                 "places": [(u, t) for t, u in steps if int(own[u]) == self.id],
                 "park": [tuple(last)] if last is not None and int(own[last[0]]) == self.id else []}
        if not force:  # what the planner checked on its snapshot, checked again on what is held now
            if any(u in self.closed for u, _ in entry["places"]) or any(n in self.closed for n, _ in entry["park"]):
                return CLOSED
            who = self._conflict(robot, entry)
            if who is not None:
                return who
        self.held[(robot, plan)] = entry
        self.at[robot] = max(self.at.get(robot, at), at)
        self._index()
        return None

    def _conflict(self, robot: int, entry: dict) -> int | None:
        """Another robot whose reservation here conflicts with the new one, or None."""
        tab = self.table
        for u, t in entry["places"]:  # its places against the marks held
            if tab.taken(u, t, robot):
                return self._holder(u, t, robot)
        for n, s in entry["park"]:
            later = [r for t, rs in tab.marks.get(n, {}).items() if t >= s for r in rs if r != robot]
            later += [r for r in tab.forever.get(n, {}) if r != robot]
            if later:
                return min(later)
        for w, t in entry["covers"]:  # its marks against the places held
            for dt in (-1, 0, 1):
                who = self.places.get(w, {}).get(t + dt, set()) - {robot}
                if who:
                    return min(who)
            who = [r for r, s in self.parked.get(w, {}).items() if r != robot and s <= t + 1]
            if who:
                return min(who)
        for w, s in entry["forever"]:
            who = [r for t, rs in self.places.get(w, {}).items() if t >= s for r in rs if r != robot]
            who += [r for r in self.parked.get(w, {}) if r != robot]
            if who:
                return min(who)
        return None

    def _holder(self, node: int, t: int, robot: int) -> int:
        """Which other robot holds node at step t (for the refusal)."""
        who = self.table.marks.get(node, {}).get(t, set()) - {robot}
        return min(who) if who else min(r for r in self.table.forever.get(node, {}) if r != robot)

    def drop(self, robot: int, plan: int) -> None:
        if self.held.pop((robot, plan), None) is not None:
            self._index()

    def _index(self) -> None:
        tab = self.table = CameraTable(self.id)
        self.places, self.parked = {}, {}
        for (robot, _), entry in self.held.items():
            for w, t in entry["covers"]:
                marks = tab.marks.setdefault(w, {})
                for dt in (-1, 0, 1):
                    marks.setdefault(t + dt, set()).add(robot)
                tab.covers.setdefault(w, {}).setdefault(robot, []).append(t)
            for w, s in entry["forever"]:
                tab.forever.setdefault(w, {})[robot] = s
            for u, t in entry["places"]:
                self.places.setdefault(u, {}).setdefault(t, set()).add(robot)
            for n, s in entry["park"]:
                self.parked.setdefault(n, {})[robot] = s
        for per in tab.covers.values():
            for steps in per.values():
                steps.sort()

    def snapshot(self, since: int) -> dict:
        """What this camera holds from step `since` on, and its closed nodes (for a planner elsewhere)."""
        tab = self.table
        marks = [[w, t, sorted(rs)] for w, per in tab.marks.items() for t, rs in per.items() if t >= since - 1 and rs]
        forever = [[w, r, s] for w, per in tab.forever.items() for r, s in per.items()]
        return {"marks": marks, "forever": forever, "closed": sorted(self.closed)}

    def close(self, nodes: set[int], since: int) -> set[int]:
        """Nodes taken away for good: refused to every plan from now on (`CLOSED`), and no robot
        may start for one (`blocker`). Returns the robots that stand on one, or will, from step
        `since` on (their plans must be made again)."""
        self.closed |= nodes
        return {r for u in nodes for t, rs in self.places.get(u, {}).items() if t >= since - 1 for r in rs} | \
            {r for u in nodes for r in self.parked.get(u, {})}

    def blocker(self, robot: int, node: int, start: int) -> int | None:
        """The robot that must move on first before `robot` enters `node` at planned step `start`
        (`Traffic.blocker`'s rule, on this camera's nodes and the progress it heard); `CLOSED` for a
        node a static change took away."""
        if node in self.closed:
            return CLOSED
        tab = self.table
        for other, since in tab.forever.get(node, {}).items():
            if other != robot and since < start:
                return other
        for other, steps in tab.covers.get(node, {}).items():
            if other == robot:
                continue
            lo = self.at.get(other, -FOREVER)
            i = np.searchsorted(steps, start) - 1
            if i >= 0 and steps[i] >= lo:
                return other
        return None


# ---- what a camera keeps of a robot it owns -------------------------------------------------

@dataclass
class Owned:
    """An owned robot: its track, its plan and how far along it is, its goal."""

    marker: int
    pose: Pose
    velocity: tuple[float, float] = (0.0, 0.0)  # px/s, from the last two estimates
    missed: int = 0
    plan: Plan | None = None
    plan_id: int = -1
    plan_cams: list[int] = field(default_factory=list)
    progress: int = 0
    cleared: int = 0
    reached: int = 0
    retry_at: float = 0.0
    waits: int | None = None
    waits_since: float = 0.0
    replan: bool = False  # told to park where it stands and plan again (a deadlock broken)

    def state(self) -> dict:
        p = self.plan
        return {"velocity": list(self.velocity), "plan_id": self.plan_id, "plan_cams": self.plan_cams,
                "progress": self.progress, "cleared": self.cleared, "reached": self.reached,
                "plan": None if p is None else {"made_at": p.made_at, "steps": [[n, list(e)] for n, e in p.steps],
                                                "visits": [[v.node, v.start, v.end, list(v.extra)] for v in p.visits]}}

    @classmethod
    def from_state(cls, marker: int, pose: Pose, s: dict) -> Owned:
        p = s.get("plan")
        plan = None if p is None else Plan(marker, [Visit(int(a), int(b), int(c), tuple(d)) for a, b, c, d in p["visits"]],
                                           int(p["made_at"]), [(int(n), tuple(e)) for n, e in p["steps"]])
        return cls(marker, pose, tuple(s["velocity"]), plan=plan, plan_id=int(s["plan_id"]),
                   plan_cams=[int(c) for c in s["plan_cams"]], progress=int(s["progress"]), cleared=int(s["cleared"]),
                   reached=int(s["reached"]))


# ---- the traffic service of one camera ------------------------------------------------------

class TrafficService:
    """One camera's robots: its rendered view, their detection, ownership, reservations, commands."""

    def __init__(self, cam, robot: RobotOptions | None = None, traffic: TrafficOptions | None = None) -> None:
        from discmahn.robots.localise import MarkerFinder, Ownership

        robot, traffic = robot or RobotOptions(), traffic or TrafficOptions()
        self.cam, self.dep, self.id = cam, cam.dep, cam.id
        self.layout: Layout = cam.dep.layout
        self.opts, self.topts = robot, traffic
        self.rect = self.layout.camera(self.id).rect
        self.finder = MarkerFinder(robot)
        self.ownership = Ownership(self.layout)
        self.reach = robot.radius_px + robot.max_speed_px_s / FPS + WINDOW_SLACK_PX
        self.lock = threading.Lock()  # bodies, goals, tracks, owned: never held while asking a peer
        self.table_lock = threading.Lock()
        self.bodies: dict[int, Body] = {}
        self.goals: dict[int, Goal] = {}
        self.tracks: dict[int, Pose] = {}  # robots this camera looks for (owned or handed to it)
        self.owned: dict[int, Owned] = {}
        self.seen_at: dict[int, float] = {}  # robot -> when this camera last found it (monotonic)
        self.drawn: dict[int, float] = {}  # robot -> when the body last drawn was there (its frame's time)
        self.origins: dict[int, tuple[str, float]] = {}  # robot -> the process its last body came from, when
        self.clashes: dict[int, float] = {}  # robot -> when two processes last put its body (monotonic)
        self.roadmap = self.world = self.table = self.look = None
        self.views: dict[int, np.ndarray] = {}
        self.map_version = 0  # the version of this camera's living map its closed nodes follow
        self.frame, self.last_scan = 0, -math.inf
        self.stats = {"frames": 0, "handovers": 0, "plans": 0, "deadlocks": 0, "refused": 0, "corridor": 0,
                      "fallbacks": 0}
        self._stop = threading.Event()
        self._started = False
        site = self.dep.site
        self.link = None
        cam.serve(KINDS, self.handle)
        self.subs = [cam.session.declare_subscriber(robot_key(site, "*", "body"), self._on_body),
                     cam.session.declare_subscriber(robot_key(site, "*", "goal"), self._on_goal)]
        self.thread = threading.Thread(target=self._run, name=f"cam{self.id}-traffic", daemon=True)

    # --- what the robots say -------------------------------------------------------------------
    def _on_body(self, sample) -> None:
        body = _decode(sample.payload.to_bytes(), Body)
        if body is None:
            return
        m, now = body.marker, time.monotonic()
        with self.lock:
            self.bodies[m] = body
            first = not self._started
            self._started = True
            origin, heard = self.origins.get(m, (body.origin, -math.inf))
            self.origins[m] = (body.origin, now)
            clash = origin != body.origin and now - heard < BODY_FRESH_S
            new = clash and now - self.clashes.get(m, -math.inf) >= CLASH_S
            if clash:
                self.clashes[m] = now
        if new:  # two robots share the marker id: each camera says so once a clash, and tells them
            log.warning("robot %d: bodies from two robot processes (%s and %s): a marker id two robots share",
                        m, origin, body.origin)
        if first:  # the first robot on the site: map the lattice and start the frames
            self.thread.start()

    def _on_goal(self, sample) -> None:
        goal = _decode(sample.payload.to_bytes(), Goal)
        if goal is not None:
            with self.lock:
                self.goals[goal.marker] = goal

    # --- startup ------------------------------------------------------------------------------
    def _map(self) -> None:
        """The lattice every camera shares: every camera's view (one request each), composed."""
        from discmahn.network.transport import ZenohLink
        from discmahn.robots.body import RobotLook
        from discmahn.robots.roadmap import Roadmap
        from discmahn.sources import compose
        from discmahn.world import World

        self.link = ZenohLink(self.cam.session, self.dep.site, self.id, local=self.cam.handle,
                              timeout=self.dep.timeout_s, peers=self.cam.peers)
        views = {}
        deadline = time.monotonic() + self.dep.startup_timeout_s
        for c in self.layout.cameras:
            while c.id not in views:
                try:
                    views[c.id] = unpack_view(self.link.request(c.id, "occupancy", {}), c.rect)
                except (NetworkError, DiscmahnError):
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
        free = compose(views, self.layout)
        roadmap = Roadmap(free, self.layout, self.opts, self.topts)
        self.views, self.map_version = views, 0  # the views the lattice was made of: every camera's first
        self.world = World(free, [], self.dep.mapping.seed)  # the optics: what the camera's sensor sees
        self.look = RobotLook(self.opts)
        with self.table_lock:
            self.table = NodeTable(roadmap, self.id)
        self.roadmap = roadmap
        log.info("camera %d: lattice of %d nodes", self.id, len(roadmap))

    def _run(self) -> None:
        try:
            self._map()
        except DiscmahnError as exc:
            log.error("camera %d cannot map the lattice: %s", self.id, exc)
            return
        period = 1.0 / FPS
        next_at = time.monotonic()
        while not self._stop.is_set():
            try:
                self.step()
            except DiscmahnError as exc:  # a peer gone mid-frame: the next frame tries again
                log.warning("camera %d frame %d: %s", self.id, self.frame, exc)
            except Exception:  # this camera's own bug: logged, and the camera keeps serving
                log.exception("camera %d frame %d failed", self.id, self.frame)
            next_at += period
            self._stop.wait(max(0.0, next_at - time.monotonic()))
            next_at = max(next_at, time.monotonic() - period)

    def close(self) -> None:
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        for s in self.subs:
            s.undeclare()

    # --- serving peers ------------------------------------------------------------------------
    def handle(self, kind: str, payload: dict) -> dict:
        if kind == "occupancy":
            return pack_view(self.cam.view)
        if self.table is None:
            raise NetworkError(f"camera {self.id} has no lattice yet")
        if kind == "handover":
            return self._take(payload)
        if kind == "waits":
            with self.lock:
                return {"waits": [[m, o.waits] for m, o in self.owned.items() if o.waits is not None],
                        "owned": sorted(self.owned),
                        "made": [[m, o.plan.made_at] for m, o in self.owned.items() if o.plan is not None]}
        if kind == "replan":
            with self.lock:
                o = self.owned.get(payload["robot"])
                if o is not None:
                    o.replan = True
            return {"owned": o is not None}
        with self.table_lock:
            tab = self.table
            if kind == "tables":
                return tab.snapshot(payload["since"])
            if kind == "reserve":
                who = tab.reserve(payload["robot"], payload["plan"], payload["at"],
                                  [(int(t), int(u)) for t, u in payload["steps"]],
                                  None if payload.get("last") is None else tuple(payload["last"]),
                                  payload.get("force", False))
                return {"ok": who is None, "who": who}
            if kind == "drop":
                tab.drop(payload["robot"], payload["plan"])
                return {}
            if kind == "progress":
                tab.at[payload["robot"]] = max(tab.at.get(payload["robot"], payload["at"]), payload["at"])
                return {}
            if kind == "order":
                out = [tab.blocker(payload["robot"], int(u), int(s)) for s, u in payload["checks"]]
                return {"blockers": [-1 if b is None else b for b in out]}
        raise InputError(f"unknown request kind {kind!r}")

    def _take(self, payload: dict) -> dict:
        """A neighbour hands a robot over: taken only once this camera finds the marker itself.
        It is looked for as far round where the neighbour put it as it can have driven unheard
        (its fail-safe time at top speed, and a frame): a neighbour whose frames came late may
        offer it only once it has left that neighbour's view, so it sees it no more, and a robot
        found by neither camera would stand for good."""
        m = payload["robot"]
        reach = self.opts.radius_px + self.opts.max_speed_px_s * (self.opts.failsafe_s + 1.0 / FPS) + WINDOW_SLACK_PX
        seen = self._look_for(m, payload["x"], payload["y"], reach)
        if seen is None:
            return {"accepted": False}
        try:
            owned = Owned.from_state(m, seen, payload["state"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"handover of robot {m}: bad state ({exc})") from None
        with self.lock:
            self.owned[m] = owned
            self.tracks[m] = seen
            self.seen_at[m] = time.monotonic()
            self.stats["handovers"] += 1
        return {"accepted": True}

    # --- seeing -------------------------------------------------------------------------------
    def _render(self, rect) -> np.ndarray:
        """This camera's image of a window of its view now, with the robots whose body is there."""
        x0, y0, w, h = rect
        r = self.opts.radius_px + 2
        now = time.time()
        with self.lock:
            near = {m: b for m, b in self.bodies.items() if now - b.stamp < BODY_FRESH_S
                    and x0 - r <= b.x <= x0 + w + r and y0 - r <= b.y <= y0 + h + r}
            self.drawn.update({m: b.stamp for m, b in near.items()})
        near = {m: Pose(b.x, b.y, b.heading) for m, b in near.items()}
        return self.world.render(rect, 0.0, self.frame, self.id, overlay=self.look.overlay(near))

    def _window(self, x: float, y: float, reach: float | None = None):
        """The search window round (x, y) (`reach` px either way), cut to this camera's view."""
        vx, vy, vw, vh = self.rect
        r = self.reach if reach is None else reach
        ax, ay = max(vx, math.floor(x - r)), max(vy, math.floor(y - r))
        bx, by = min(vx + vw, math.ceil(x + r) + 1), min(vy + vh, math.ceil(y + r) + 1)
        return None if bx - ax < 8 or by - ay < 8 else (ax, ay, bx - ax, by - ay)

    def _look_for(self, m: int, x: float, y: float, reach: float | None = None) -> Pose | None:
        rect = self._window(x, y, reach)
        if rect is None:
            return None
        for s in self.finder.find(self._render(rect), rect[:2], self.id):
            if s.marker == m:
                return s.pose
        return None

    def _see(self) -> dict[int, Pose]:
        """This frame's estimates: each tracked robot in its window; the whole view now and then
        for robots that stand in it untracked (a robot process just started)."""
        seen: dict[int, Pose] = {}
        now = time.monotonic()
        with self.lock:
            tracks = dict(self.tracks)
        for m, pose in tracks.items():
            o = self.owned.get(m)
            vx, vy = o.velocity if o is not None else (0.0, 0.0)
            # the window grows with the time since it was seen: a late frame (a loaded machine)
            # or a few missed ones never lose a robot that drove on meanwhile
            age = now - self.seen_at.get(m, now)
            ahead = min(age, self.opts.failsafe_s)  # it drives on at most this long unheard
            reach = self.opts.radius_px + self.opts.max_speed_px_s * (age + 1.0 / FPS) + WINDOW_SLACK_PX
            p = self._look_for(m, pose.x + vx * ahead, pose.y + vy * ahead, reach)
            if p is not None:
                seen[m] = p
        with self.lock:
            untracked = [m for m, b in self.bodies.items() if m not in self.tracks and time.time() - b.stamp < BODY_FRESH_S
                         and self.ownership.owner(b.x, b.y) == self.id]
        lost = [m for m, o in self.owned.items() if m not in seen and o.missed >= LOST_FRAMES]
        if (untracked or lost) and now - self.last_scan >= SCAN_S:
            self.last_scan = now
            for s in self.finder.find(self._render(self.rect), self.rect[:2], self.id):
                if s.marker in lost:  # an owned robot its window missed: found in the whole view
                    seen[s.marker] = s.pose
                elif s.marker in untracked and self.ownership.owner(s.pose.x, s.pose.y) == self.id:
                    seen[s.marker] = s.pose
                    self._adopt(s.marker, s.pose)
        return seen

    def _adopt(self, m: int, pose: Pose) -> None:
        """A robot found standing in this camera's part that nobody handed over (a robot process
        just started): it is there, so it parks where it stands whatever was promised, and every
        robot promised a place beside it plans again (`_park_here`)."""
        node = self.roadmap.nearest(pose.x, pose.y)
        owner = self._owners()
        if node is None or m in owner:
            return  # no room for it, or another camera owns it (and will hand it over)
        o = Owned(m, pose)
        with self.lock:
            self.owned[m] = o
            self.tracks[m] = pose
        self.seen_at[m] = time.monotonic()
        self._park_here(o, owner)
        log.info("camera %d: robot %d found at (%.0f, %.0f), parked on node %d", self.id, m, pose.x, pose.y, node)

    # --- one frame ----------------------------------------------------------------------------
    def step(self) -> None:
        self.frame += 1
        self.stats["frames"] += 1
        self._follow_map()
        self._track_owned()
        seen = self._see()
        for m in list(self.tracks):
            if m not in seen:
                o = self.owned.get(m)
                if o is not None:
                    o.missed += 1  # it hears nothing this frame; offered to the neighbours below
                    if o.missed == round(FPS):  # said once a spell, so a robot left standing says why
                        log.info("camera %d: robot %d unseen for %d frames at (%.0f, %.0f): looked for in its "
                                 "window and the whole view", self.id, m, o.missed, o.pose.x, o.pose.y)
                else:
                    with self.lock:
                        self.tracks.pop(m, None)
        for m, pose in seen.items():
            o = self.owned.get(m)
            if o is None:
                continue
            dt = time.monotonic() - self.seen_at.get(m, -math.inf)
            o.velocity = ((pose.x - o.pose.x) / dt, (pose.y - o.pose.y) / dt) if o.missed == 0 and dt < 1.0 else (0.0, 0.0)
            o.pose, o.missed = pose, 0
            self.seen_at[m] = time.monotonic()
            with self.lock:
                self.tracks[m] = pose
            self._drive(o)
        for m, o in list(self.owned.items()):
            self._hand_over(o, m in seen)
        self._forget_gone(seen)

    def _track_owned(self) -> None:
        """Every owned robot is tracked: one that is not would never be looked for, never commanded,
        and stand in its fail-safe until its process ends (a CI run once saw a robot left so, with no
        line in its camera's log). Put back, and said, should anything ever drop a track alone."""
        with self.lock:
            lost = [m for m in self.owned if m not in self.tracks]
            for m in lost:
                self.tracks[m] = self.owned[m].pose
        if lost:
            log.warning("camera %d: owned robots %s had no track: looked for again", self.id, lost)

    def _follow_map(self) -> None:
        """This camera's living map changed for good (a pallet put down in its view): the lattice
        nodes of its own that the new map takes away are closed. The lattice is made again on the
        views with this camera's new one; every node of this camera's that is no node there, or
        lost a move to a node that still is, is closed in its table (refused to every plan, no
        robot starts for it, every planner's snapshot leaves it out), and the owners of the robots
        that stand on one, or will, are told to park them where they stand and plan again
        (`replan`). Node ids stay the lattice's first ones (they are what the cameras exchange),
        so free space a change opens is not added (see the README)."""
        from discmahn.robots.roadmap import Roadmap
        from discmahn.sources import compose

        living = self.cam.map
        if living is None or living.version == self.map_version:
            return
        with living.lock:
            self.views[self.id], self.map_version = living.cam.view.copy(), living.version
        rm = self.roadmap
        new = Roadmap(compose(self.views, self.layout), self.layout, self.opts, self.topts)
        moved = new.index[rm.cells[:, 1], rm.cells[:, 0]]  # first lattice's node -> node now, -1 where it went
        shut = set()
        for n in np.nonzero(rm.owner == self.id)[0]:
            have = {v for v, _, _ in new.neighbours[moved[n]]} if moved[n] >= 0 else set()
            if moved[n] < 0 or any(moved[v] >= 0 and moved[v] not in have for v, _, _ in rm.neighbours[n]):
                shut.add(int(n))
        with self.table_lock:
            shut -= self.table.closed
            robots = self.table.close(shut, plan_step(self.topts, self.opts))
        log.info("camera %d: map version %d: %d of its lattice nodes closed; robots %s plan again", self.id,
                 self.map_version, len(shut), sorted(robots))
        if robots:
            owner = self._owners()
            for r in sorted(robots):
                if r in owner:
                    self._tell([owner[r]], "replan", {"robot": r})

    def _forget_gone(self, seen: dict[int, Pose]) -> None:
        """An owned robot this camera no longer sees and whose process has put no body for
        `GONE_S` (killed, or its machine down) has gone: its plan is dropped in every camera that
        holds it, so its places (its parking place for good) no longer stop the others."""
        now = time.monotonic()
        for m, o in list(self.owned.items()):
            with self.lock:
                heard = self.origins.get(m, ("", -math.inf))[1]
            if m in seen or now - heard < GONE_S:
                continue
            if o.plan is not None:
                self._tell(o.plan_cams, "drop", {"robot": m, "plan": o.plan_id})
            with self.lock:
                self.owned.pop(m, None)
                self.tracks.pop(m, None)
                self.bodies.pop(m, None)
            log.info("camera %d: robot %d gone (no body for %.1f s): its reservations in cameras %s dropped",
                     self.id, m, now - heard, o.plan_cams)

    def _drive(self, o: Owned) -> None:
        """Progress, the goal, the stretch it may drive, and the command it hears."""
        self._progress(o)
        if o.replan:
            o.replan = False
            self._park_here(o)
        with self.lock:
            goal = self.goals.get(o.marker)
        if goal is not None and goal.goal is not None and goal.seq == o.reached and o.plan is not None:
            node = self.roadmap.nearest(*goal.goal)
            parked = o.progress == len(o.plan.visits) - 1
            if parked and node == o.plan.visits[-1].node:
                if math.hypot(o.pose.x - goal.goal[0], o.pose.y - goal.goal[1]) <= self.topts.grid_px:
                    o.reached += 1
            elif parked and time.monotonic() >= o.retry_at and node is not None:
                self._plan(o, node)
        self._clear(o)
        path = [list(map(float, self.roadmap.points[o.plan.visits[i].node])) for i in range(o.progress, o.cleared + 1)]
        cmd = Command(camera=self.id, stamp=self.drawn.get(o.marker, time.time()), pose=(o.pose.x, o.pose.y, o.pose.heading),
                      path=[tuple(p) for p in path], reached=o.reached,
                      clash=time.monotonic() - self.clashes.get(o.marker, -math.inf) < CLASH_S)
        self.cam.session.put(robot_key(self.dep.site, o.marker, "command"), msgspec.json.encode(cmd))
        self._deadlock(o)

    def _progress(self, o: Owned) -> None:
        """How far along its cleared stretch the robot has got (`Fleet._progress`'s rule)."""
        if o.plan is None or o.cleared <= o.progress:
            return
        p, visits = o.progress, o.plan.visits
        pts = self.roadmap.points[[visits[i].node for i in range(p, o.cleared + 1)]]
        k, f = along(pts, o.pose.x, o.pose.y)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        at = float(seg[:k].sum() + f * seg[k])
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        reach = self.topts.reach_px
        reached = [i for i in range(1, len(pts)) if arc[i] <= at + reach and
                   (math.hypot(*(pts[i] - (o.pose.x, o.pose.y))) <= reach or arc[i] < at - reach)]
        if reached:
            o.progress = p + max(reached)
            self._tell(o.plan_cams, "progress", {"robot": o.marker, "at": visits[o.progress].start})

    def _clear(self, o: Owned) -> None:
        """The stretch ahead whose order allows it: each visit asked of the camera holding its nodes."""
        visits = o.plan.visits
        p = o.progress
        o.cleared = max(o.cleared, p)
        ahead = self.opts.max_speed_px_s ** 2 / (2 * self.opts.max_accel_px_s2) + 2 * self.opts.lookahead_px
        limit = min(p + math.ceil(ahead / self.topts.grid_px) + 1, len(visits) - 1)
        if o.cleared >= limit:
            o.waits = None
            return
        checks: dict[int, list[tuple[int, int, int]]] = {}  # camera -> (visit, start, node)
        for i in range(o.cleared + 1, limit + 1):
            v = visits[i]
            for u, s in [(v.node, v.start)] + [(e, v.start - 1) for e in v.extra]:
                checks.setdefault(int(self.roadmap.owner[u]), []).append((i, s, u))
        first_block: dict[int, int] = {}
        for camera, items in checks.items():
            reply = self.link.request(camera, "order", {"robot": o.marker, "checks": [[s, u] for _, s, u in items]})
            for (i, _, _), b in zip(items, reply["blockers"]):
                if b != -1 and i not in first_block:
                    first_block[i] = b
        c = o.cleared
        waits = None
        for i in range(o.cleared + 1, limit + 1):
            if i in first_block:
                if first_block[i] == CLOSED:  # a static change took the node away: park here, plan again
                    o.replan = True
                elif i == p + 1:  # stuck where it is: a wait (one further ahead only shortens its stretch)
                    waits = first_block[i]
                break
            c = i
        o.cleared = c
        if waits != o.waits:
            o.waits, o.waits_since = waits, time.monotonic()

    # --- plans --------------------------------------------------------------------------------
    def _plan(self, o: Owned, goal: int) -> None:
        """A space-time plan reserved in every camera it crosses. First along the leg's D-A*
        route (`_corridor`): only in the corridor round it, on a snapshot of the tables of the
        cameras that own its nodes; when that finds none (or there is no route), on the whole
        lattice, on a snapshot of every live camera's table."""
        t0 = plan_step(self.topts, self.opts) + 1
        start = o.plan.visits[o.progress].node
        scratch = Traffic(self.roadmap, [c.id for c in self.layout.cameras], self.topts)
        asked: set[int] = set()
        shut = np.zeros(len(self.roadmap), dtype=bool)  # the closed nodes the snapshots hold
        plan = None
        allowed, cams = self._corridor(start, goal)
        if allowed is not None:
            self._snapshot(scratch, cams, t0, asked, shut)
            plan = scratch.plan(o.marker, start, t0, goal, allowed, shut if shut.any() else None)
            self.stats["corridor" if plan is not None else "fallbacks"] += 1
        how = f"in the D-A* corridor over cameras {sorted(cams)} ({int(allowed.sum()) if allowed is not None else 0} of " \
              f"{len(self.roadmap)} nodes)"
        if plan is None:
            how = "on the whole lattice"
            self._snapshot(scratch, self.cam.peers.alive() | {self.id}, t0, asked, shut)
            plan = scratch.plan(o.marker, start, t0, goal, closed=shut if shut.any() else None)
        o.retry_at = time.monotonic() + self.topts.retry_s
        if plan is None:
            log.info("camera %d: no plan yet for robot %d to node %d", self.id, o.marker, goal)
            return
        if self._commit(o, plan):
            self.stats["plans"] += 1
            log.info("camera %d: robot %d planned to node %d, %d steps, %s (tables of %d cameras)", self.id, o.marker,
                     goal, len(plan.steps), how, len(asked))

    def _snapshot(self, scratch: Traffic, cams: set[int], t0: int, asked: set[int], shut: np.ndarray) -> None:
        """The tables of `cams` not `asked` yet copied into the scratch traffic (one request each),
        their closed nodes into `shut`."""
        for c in sorted(set(cams) - asked):
            snap = self.link.request(c, "tables", {"since": t0})
            asked.add(c)
            shut[[int(n) for n in snap.get("closed", []) if 0 <= int(n) < len(shut)]] = True
            tab = scratch.tables[c]
            for w, t, rs in snap["marks"]:
                tab.marks.setdefault(w, {})[t] = set(rs)
            for w, r, s in snap["forever"]:
                tab.forever.setdefault(w, {})[r] = s

    def _corridor(self, start: int, goal: int) -> tuple[np.ndarray | None, set[int]]:
        """The lattice nodes the leg's search may use, and the cameras that hold their tables: the
        nodes within `corridor_px` of the D-A* route between start and goal (this camera's own
        query, over the cameras' waypoint graphs), of the cameras the route crosses. (None, {})
        when D-A* finds no route. A node's table is its owner's; a diagonal move also reads the
        two nodes beside it, which may be a camera further, so the cameras are the owners of the
        corridor's nodes and of the nodes in conflict with them."""
        rm = self.roadmap
        a, b = rm.points[start], rm.points[goal]
        try:
            self.cam.refresh()
            route = self.cam.plan({"planner": "dastar", "start": [float(a[0]), float(a[1])],
                                   "goal": [float(b[0]), float(b[1])]})
        except DiscmahnError as exc:
            log.info("camera %d: no D-A* route for node %d to %d (%s): the whole lattice", self.id, start, goal, exc)
            return None, set()
        allowed = rm.near_path(np.asarray(route["path"], dtype=np.float64).reshape(-1, 2), self.topts.corridor_px)
        allowed &= np.isin(rm.owner, route["cameras"])
        allowed[[start, goal]] = True
        near = np.concatenate([rm.conflicts[n] for n in np.nonzero(allowed)[0]])
        return allowed, {int(c) for c in np.unique(rm.owner[near])}

    def _commit(self, o: Owned, plan: Plan, force: bool = False) -> bool:
        """Reserve the plan in every camera it crosses; all take it, or none keeps it."""
        rm = self.roadmap
        steps = occupancy(plan)
        last = plan.visits[-1]
        cams = sorted({int(rm.owner[w]) for _, u in steps for w in rm.conflicts[u]} |
                      {int(rm.owner[w]) for w in rm.conflicts[last.node]})
        plan_id = plan.made_at
        payload = {"robot": o.marker, "plan": plan_id, "at": plan.visits[0].start, "steps": [[t, u] for t, u in steps],
                   "last": [last.node, last.start], "force": force}
        took = []
        for c in cams:
            try:
                reply = self.link.request(c, "reserve", payload)
            except DiscmahnError:
                reply = {"ok": False}
            if not reply["ok"]:
                self.stats["refused"] += 1
                log.info("camera %d: robot %d's plan refused by camera %d (%s)", self.id, o.marker, c,
                         "a closed node" if reply.get("who") == CLOSED else f"robot {reply.get('who')}")
                self._tell(took, "drop", {"robot": o.marker, "plan": plan_id})
                return False
            took.append(c)
        old, old_cams = o.plan_id, o.plan_cams
        o.plan, o.plan_id, o.plan_cams, o.progress, o.cleared = plan, plan_id, cams, 0, 0
        if old != plan_id:
            self._tell(old_cams, "drop", {"robot": o.marker, "plan": old})
        return True

    def _tell(self, cams: list[int], kind: str, payload: dict) -> None:
        for c in cams:
            try:
                self.link.request(c, kind, payload)
            except DiscmahnError as exc:
                log.warning("camera %d: %s to camera %d failed: %s", self.id, kind, c, exc)

    # --- hand-over and deadlocks --------------------------------------------------------------
    def _hand_over(self, o: Owned, seen: bool) -> None:
        """A robot about to enter a neighbour's part (where it will be one frame on), or lost
        from this camera's view: offered, with its plan, to the neighbours that would see it
        there; the first that finds the marker itself takes it, else this camera keeps it."""
        x, y = o.pose.x + o.velocity[0] / FPS, o.pose.y + o.velocity[1] / FPS
        if seen:
            target = self.ownership.owner(x, y)
            targets = [] if target is None or target == self.id else [target]
        else:
            targets = [c for c in self.ownership.seeing(x, y, self.opts.marker_px / 2.0) if c != self.id]
        for target in targets:
            if not self.cam.peers.is_alive(target):
                continue
            try:
                reply = self.link.request(target, "handover", {"robot": o.marker, "x": x, "y": y,
                                                               "heading": o.pose.heading, "state": o.state()})
            except DiscmahnError:
                continue
            if reply.get("accepted"):
                log.info("camera %d: robot %d handed over to camera %d", self.id, o.marker, target)
                with self.lock:
                    self.owned.pop(o.marker, None)
                    self.tracks.pop(o.marker, None)
                return

    def _deadlock(self, o: Owned) -> None:
        """A long wait: gather every camera's waits, follow them for a cycle, break it if ours."""
        if o.waits is None or time.monotonic() - o.waits_since < PROBE_S:
            return
        o.waits_since = time.monotonic()
        waits, owner, made = {}, {}, {}
        for c in sorted(self.cam.peers.alive() | {self.id}):
            try:
                reply = self.link.request(c, "waits", {})
            except DiscmahnError:
                continue
            waits.update({int(a): int(b) for a, b in reply["waits"]})
            owner.update({int(m): c for m in reply["owned"]})
            made.update({int(m): int(s) for m, s in reply["made"]})
        cycle = find_cycle(waits)
        if cycle is None:
            return
        self.stats["deadlocks"] += 1
        breaker = max(cycle, key=lambda r: (made.get(r, 0), r))
        log.warning("camera %d: deadlock %s, robot %d plans again", self.id, cycle, breaker)
        if breaker == o.marker:
            self._park_here(o, owner)

    def _park_here(self, o: Owned, owner: dict[int, int] | None = None) -> None:
        """Park the robot where it stands (forced: it stands there) and have every robot that was
        promised a place in conflict with it park where it stands and plan again (`traffic.park_cascade`,
        across cameras: each owner parks its own robot, and so on)."""
        node = self.roadmap.nearest(o.pose.x, o.pose.y)
        if node is None:
            return
        t = plan_step(self.topts, self.opts)
        others: set[int] = set()
        for c in sorted({int(self.roadmap.owner[w]) for w in self.roadmap.conflicts[node]}):
            try:
                snap = self.link.request(c, "tables", {"since": t})
            except DiscmahnError:
                continue
            near = {int(w) for w in self.roadmap.conflicts[node]}
            others |= {r for w, step, rs in snap["marks"] if w in near and step > t + 1 for r in rs}  # still to come
        others.discard(o.marker)
        self._commit(o, Plan(o.marker, [Visit(node, t, FOREVER)], t, [(node, ())]), force=True)
        o.retry_at = 0.0
        if owner is None:
            owner = self._owners()
        for r in sorted(others):
            if r in owner:
                self._tell([owner[r]], "replan", {"robot": r})

    def _owners(self) -> dict[int, int]:
        owner = {}
        for c in sorted(self.cam.peers.alive() | {self.id}):
            try:
                owner.update({int(m): c for m in self.link.request(c, "waits", {})["owned"]})
            except DiscmahnError:
                continue
        return owner


def pack_view(view: np.ndarray) -> dict:
    return {"shape": list(view.shape), "bits": base64.b64encode(np.packbits(view.astype(bool))).decode()}


def unpack_view(reply: dict, rect) -> np.ndarray:
    """A peer's view from an `occupancy` reply, checked against its rectangle in the layout."""
    try:
        h, w = (int(v) for v in reply["shape"])
        bits = np.frombuffer(base64.b64decode(reply["bits"], validate=True), np.uint8)
        view = np.unpackbits(bits)[: h * w].reshape(h, w).astype(bool)
    except (KeyError, TypeError, ValueError) as exc:
        raise NetworkError(f"bad occupancy reply ({exc})") from None
    if (w, h) != (rect[2], rect[3]):
        raise NetworkError(f"an occupancy reply of {w}x{h} px for a {rect[2]}x{rect[3]} view")
    return view
