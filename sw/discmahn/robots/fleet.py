"""The fleet in the loop: the hall rendered frame by frame with the robots in it, the cameras
finding them, planning and ordering their traffic, the robots driving, the truth judging.

Per frame (`Fleet.step`):
1. the world renders, for each camera, only the windows it looks in (round the robots it
   tracks), with the robots drawn into them; each camera finds the markers there (`localise`);
   with `watch_obstacles`, every camera reads its whole frame and reports what blocks the way,
   and a change that stayed put re-maps its view and reshapes the lattice (`remap`);
2. for each robot its owning camera updates how far along its plan it has got, clears the
   stretch ahead whose order allows it (`traffic.Traffic.blocker`) and no obstacle it reports
   blocks, and sends the robot its pose and that stretch; a robot whose camera did not see it
   this frame hears nothing (its fail-safe counts);
3. robots that stand at the end of a leg of their task dwell, or get their next leg planned: a
   D-A* route over the cameras' waypoint graphs (when the fleet has them), and a space-time plan
   inside a corridor round it (on the whole roadmap when the corridor holds none);
4. the waits are followed for a cycle (none is expected: see `traffic`), and one found is broken;
5. the robots drive one frame on what they heard (`drive.Agv`);
6. the truth judges: bodies that overlap, a body touching an obstacle, a person or forklift
   driving into a body (counted apart: the robot cannot outrun it), the cameras' pose errors.
The cameras never read the truth; only the judge does.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from discmahn.config import MappingOptions, RobotOptions, TrafficOptions
from discmahn.errors import InputError, PlanningError
from discmahn.layout import Layout, Rect
from discmahn.occupancy import FloorModel, segment_view
from discmahn.robots.body import Pose, RobotLook
from discmahn.robots.drive import ARRIVE_PX, Agv, along
from discmahn.robots.localise import Localiser, erase_robots
from discmahn.robots.roadmap import Roadmap
from discmahn.robots.traffic import Plan, Traffic, Visit, break_cycle, find_cycle, park_cascade
from discmahn.sources import compose, views_from_map
from discmahn.world import World

DWELL_S = 2.0  # a robot stays this long where it picks
GIVE_UP_S = 60.0  # a leg that finds no plan this long is reported impossible
BLOCK_REPLAN_S = 3.0  # a robot whose next node stays blocked this long plans around it


@dataclass
class Task:
    """Pick at one place, drop at another; the times are the simulator's seconds."""

    id: int
    robot: int
    pick: tuple[float, float]
    drop: tuple[float, float]
    assigned: float | None = None
    picked: float | None = None
    done: float | None = None
    impossible: str | None = None
    free_flow_s: float = 0.0  # the robot alone on the paths it was given, at its own dynamics

    @property
    def trip(self) -> bool:
        """A task whose pick is its drop is one trip there, no dwell (a Moving AI agent's)."""
        return self.pick == self.drop

    def log(self) -> dict:
        return {"id": self.id, "robot": self.robot, "pick": list(self.pick), "drop": list(self.drop),
                "assigned": self.assigned, "picked": self.picked, "done": self.done, "impossible": self.impossible,
                "free_flow_s": round(self.free_flow_s, 3)}


@dataclass
class RobotState:
    """What the cameras keep of one robot's task."""

    agv: Agv
    tasks: list[Task] = field(default_factory=list)  # still to do, the current first
    leg: str = "idle"  # idle, to_pick, picking, to_drop
    dwell_until: float = 0.0
    retry_at: float = 0.0
    failing_since: float | None = None
    cleared: int = 0  # the furthest visit of its plan it may drive to
    blocked_since: float | None = None  # since when its next node has been reported blocked
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # the stretch it was sent
    route: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # the D-A* route of its leg


@dataclass
class Judge:
    """The simulator's ground truth on what happened."""

    collisions: int = 0
    touches: int = 0  # the robot's own: it came within its radius of a shelf, a pallet, or a mover
    mover_hits: int = 0  # a person or forklift drove into a robot (its motion closed the gap, not the robot's)
    errors_px: list[float] = field(default_factory=list)
    errors_deg: list[float] = field(default_factory=list)
    seen: int = 0
    expected: int = 0
    in_contact: set = field(default_factory=set)
    touching: set = field(default_factory=set)
    hit: set = field(default_factory=set)  # (robot, mover event) in contact
    last_xy: dict = field(default_factory=dict)  # robot -> its true centre the frame before
    min_gap_px: float = math.inf
    min_clearance_px: float = math.inf


class Fleet:
    """Robots, cameras and their traffic on one hall."""

    def __init__(self, world: World, layout: Layout, starts: dict[int, Pose], robot: RobotOptions = RobotOptions(),
                 traffic: TrafficOptions = TrafficOptions(), fps: float = 10.0, route: MappingOptions | None = None,
                 occupancy: np.ndarray | None = None, localiser=None, lattice_offset: float | None = None) -> None:
        """`occupancy` is the map the cameras plan on (default: what they segment of their first
        frames); with `route`, the cameras also learn waypoint graphs of those views (the robot's
        radius plus the node margin as the clearance) and every leg goes along a D-A* route over
        them; `localiser` stands in for the cameras' marker detection (default: `Localiser`);
        `lattice_offset` puts the roadmap's first node there (default: half a lattice step)."""
        self.world, self.layout, self.opts, self.topts, self.fps = world, layout, robot, traffic, fps
        self._views: dict[int, np.ndarray] | None = None  # this frame's whole views, when watching
        self.watch = None  # watch.ObstacleWatch, when the cameras watch for obstacles
        self.dt = 1.0 / fps
        check_starts(starts, world.base, layout, robot)
        self.look = RobotLook(robot)
        self.robots = {m: RobotState(Agv(m, p, robot)) for m, p in starts.items()}
        self.localiser = localiser if localiser is not None else Localiser(layout, robot, fps)
        if isinstance(self.localiser, TruthPoses):
            self.localiser.poses = lambda: {m: st.agv.motion.pose for m, st in self.robots.items()}
        self.frame, self.t = 0, 0.0
        # a plan step lasts as long as a lattice step takes at top speed, in whole frames
        self.frames_per_step = max(1, int(round(traffic.grid_px / (robot.max_speed_px_s * self.dt))))
        first = self.localiser.scan(self._render, 0.0)
        missing = sorted(set(starts) - set(first.estimates))
        if missing:
            raise InputError(f"robot {missing[0]} is not seen by any camera at its start")
        self.views: dict[int, np.ndarray] | None = None  # each camera's occupancy view (its first, then re-mapped)
        self.models: dict[int, FloorModel] = {}  # each camera's floor model of its first view
        self.free = occupancy if occupancy is not None else self._first_map([s.pose for s in first.estimates.values()])
        self.lattice_offset = lattice_offset
        self.roadmap = self._lattice()
        self.traffic = Traffic(self.roadmap, [c.id for c in layout.cameras], traffic)
        self.planners = None
        self.route = route
        self.remaps = 0
        if route is not None and self.views is not None:
            self._route_planners(route)
        self.truth_clear = clearance(world.base)
        for m, s in first.estimates.items():
            node = self.roadmap.nearest(s.pose.x, s.pose.y)
            if node is None:
                raise InputError(f"robot {m} starts at ({s.pose.x:.0f}, {s.pose.y:.0f}), where the cameras see no room for it")
            self.traffic.park(m, node, 0)
        self.blocked: set[int] = set()  # nodes the cameras report blocked (transient obstacles)
        self.judge = Judge()
        self.deadlocks = 0
        self.deadlocks_broken = 0
        self.fallbacks = 0
        self.handovers = 0
        self.commands = 0
        self.pixels = first.pixels
        self.dastar_requests = 0
        self.done: list[Task] = []
        self.events: list[dict] = []
        self.estimates = first.estimates
        self.waits: dict[int, int] = {}
        self.dispatcher = None  # hands out tasks to idle robots until dispatch_until (tasks.Dispatcher)
        self.dispatch_until = 0.0

    # --- the cameras' view ------------------------------------------------------------------
    def _render(self, cam: int, rect: Rect) -> np.ndarray:
        """Camera cam's image of the window rect now, with the robots near it drawn in (a crop of
        its whole frame when the camera reads whole frames, to watch for obstacles)."""
        x0, y0, w, h = rect
        if self._views is not None:
            cx, cy = self.layout.camera(cam).rect[:2]
            return self._views[cam][y0 - cy : y0 - cy + h, x0 - cx : x0 - cx + w]
        r = self.opts.radius_px + 2
        near = {m: s.agv.motion.pose for m, s in self.robots.items()
                if x0 - r <= s.agv.motion.x <= x0 + w + r and y0 - r <= s.agv.motion.y <= y0 + h + r}
        return self.world.render(rect, self.t, self.frame, cam, overlay=self.look.overlay(near))

    def _first_map(self, found: list[Pose]) -> np.ndarray:
        """Every camera segments its first frame with the robots erased first: those found in its
        view, and those its neighbours found by its edges (a robot cut by the edge of a view
        shows no whole marker there)."""
        views = {}
        r = self.opts.radius_px
        for cam in self.layout.cameras:
            x0, y0, w, h = cam.rect
            mine = [p for p in found if x0 - r <= p.x <= x0 + w + r and y0 - r <= p.y <= y0 + h + r]
            image = self._render(cam.id, cam.rect)
            views[cam.id], self.models[cam.id] = segment_view(erase_robots(image, cam.rect[:2], mine, r))
        self.views = views
        return compose(views, self.layout)

    def _route_planners(self, route: MappingOptions) -> None:
        """The cameras' waypoint graphs of their first views, kept clear by the robot, and D-A*."""
        from dataclasses import replace

        from discmahn.graphfile import planning_occupancy
        from discmahn.mapping import build_camera_graphs
        from discmahn.planning.planners import Planners

        opts = replace(route, clearance=self.opts.radius_px + self.topts.node_margin_px)
        graphs, _, _ = build_camera_graphs(self.views, self.layout, opts)
        self.planners = Planners.from_cameras(graphs)
        self.route_free = planning_occupancy(graphs, self.free.shape)

    def _lattice(self) -> Roadmap:
        """The roadmap of the cameras' map as it is now."""
        return Roadmap(self.free, self.layout, self.opts, self.topts, self.lattice_offset,
                       straight_strips=not isinstance(self.localiser, TruthPoses))

    # --- static changes ---------------------------------------------------------------------
    def remap(self, changed: dict[int, np.ndarray]) -> None:
        """Cameras re-mapped their view for good (a pallet put down, a shelf taken away or moved):
        the lattice the reservations live on follows. The roadmap is built again on the new map,
        which differs only round the change, so every node elsewhere keeps its lattice cell and
        its reservations (the cameras' tables are made again from the plans, node by node). A plan
        whose way from where the robot has got to goes through a node or a move the change took
        away is dropped: its robot parks where it stands (`_standing`), so does every robot
        promised that place (`park_cascade`), and they plan again at once, on the new lattice, where
        the free space a shelf left is nodes like any other. The D-A* routes' waypoint graphs are
        learnt again from the new views, so the corridors round the routes follow too."""
        if self.views is None:
            self.views = views_from_map(self.free, self.layout)
        at = self._standing()
        self.views.update(changed)
        self.free = compose(self.views, self.layout)
        old, new = self.roadmap, self._lattice()
        moved = new.index[old.cells[:, 1], old.cells[:, 0]]  # old node -> new node, -1 where it went
        traffic = Traffic(new, list(self.traffic.tables), self.topts)
        traffic.messages = self.traffic.messages
        dropped = []
        for r in sorted(self.robots):
            plan = self.traffic.plans.get(r)
            kept = None if plan is None else carried(plan, self.traffic.progress[r], moved, new)
            if kept is None:
                dropped.append(r)
                continue
            traffic._reserve(kept)
            self.robots[r].cleared = max(0, self.robots[r].cleared - self.traffic.progress[r])
        here = {r: self._node_on(new, moved[n] if n is not None else -1, r) for r, n in at.items()}
        parked: list[int] = []
        for r in dropped:
            if r not in parked:
                parked += park_cascade(traffic, r, here, self.plan_step)
        self.roadmap, self.traffic = new, traffic
        if self.watch is not None:
            self.watch.roadmap = new
        if self.planners is not None:
            self._route_planners(self.route)
        self._replan(parked)
        self.remaps += 1
        self.events.append({"t": round(self.t, 2), "kind": "remap", "cameras": sorted(changed),
                            "nodes": [len(old), len(new)], "replanned": sorted(parked)})

    def _node_on(self, roadmap: Roadmap, node: int, r: int) -> int:
        """The node of the new roadmap robot r is to park on: `node` when it is still one, else
        the nearest node to the camera's estimate of the robot."""
        if node >= 0:
            return node
        pose = self.localiser.tracks[r].pose
        near = roadmap.nearest(pose.x, pose.y)
        if near is not None:
            return near
        return int(np.argmin(np.hypot(roadmap.points[:, 0] - pose.x, roadmap.points[:, 1] - pose.y)))

    # --- tasks ------------------------------------------------------------------------------
    def assign(self, task: Task) -> None:
        """Queue a task for its robot (a place no robot fits, or cannot reach, is reported
        impossible when its leg is planned)."""
        state = self.robots.get(task.robot)
        if state is None:
            raise InputError(f"task {task.id} is for robot {task.robot}, which is not in the fleet")
        state.tasks.append(task)

    @property
    def plan_step(self) -> int:
        """The plan step now (plans count in lattice steps, the simulation in frames)."""
        return self.frame // self.frames_per_step

    # --- one frame --------------------------------------------------------------------------
    def watch_obstacles(self, live=None) -> None:
        """From now on every camera reads its whole frame each frame and reports what blocks the
        robots' way (`watch.ObstacleWatch`); the truth then judges against the world at each time."""
        from discmahn.config import LiveOptions
        from discmahn.robots.watch import ObstacleWatch

        views = {c.id: self._render(c.id, c.rect) for c in self.layout.cameras}
        poses = [tr.pose for tr in self.localiser.tracks.values()]
        maps = {c: (self.views[c], self.models[c]) for c in self.views} if self.views is not None and self.models else None
        self.watch = ObstacleWatch(self.layout, views, poses, self.roadmap, self.opts, live or LiveOptions(), maps)

    def step(self) -> None:
        self.frame += 1
        self.t = self.frame * self.dt
        if self.watch is not None:
            self._views = None
            self._views = {c.id: self._render(c.id, c.rect) for c in self.layout.cameras}
            self.pixels += sum(v.shape[0] * v.shape[1] for v in self._views.values())
        seen = self.localiser.step(self._render, self.t)
        if self.watch is not None:
            self.blocked = self.watch.observe(self._views, [tr.pose for tr in self.localiser.tracks.values()], self.t)
            if self.watch.remapped:
                self.remap({c: self.watch.views[c] for c in self.watch.remapped})
                self.blocked = self.watch.blocked_nodes()
            self.truth_clear = clearance(self.world.static_free(self.t))
        self.pixels += seen.pixels
        self.handovers += len(seen.handovers)
        self.estimates = seen.estimates
        self._judge_localisation(seen.estimates)
        self.waits = {}
        heard = {m: s for m, s in seen.estimates.items() if s is not None and m in self.robots}
        # where everyone has got, then new plans, then the stretches: so the waits of one frame
        # all see the same progress and plans
        for m, s in heard.items():
            self._progress(m, self.robots[m], s.pose)
        for m, s in heard.items():
            self._tasks(m, self.robots[m], s.pose, self.localiser.tracks[m].owner)
        for m, s in heard.items():
            state = self.robots[m]
            self._clear(m, state, self.localiser.tracks[m].owner)
            state.agv.hear(self.t, s.pose, state.path, self.dt)
            self.commands += 1
        self._deadlocks()
        for m, state in self.robots.items():
            if m not in heard:
                state.agv.coast(self.t, self.dt)
            state.agv.step(self.t, self.dt)
        self._judge_bodies()

    def _progress(self, m: int, state: RobotState, pose: Pose) -> None:
        """How far along its cleared stretch the robot has got (within reach of a node, or past it)."""
        p = self.traffic.progress[m]
        visits = self.traffic.plans[m].visits
        if state.cleared <= p:
            return
        nodes = [visits[i].node for i in range(p, state.cleared + 1)]
        pts = self.roadmap.points[nodes]
        if len(pts) < 2:
            return
        k, f = along(pts, pose.x, pose.y)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        at = float(seg[:k].sum() + f * seg[k])
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        d = [math.hypot(*(pts[i] - (pose.x, pose.y))) for i in range(len(pts))]
        reached = [i for i in range(1, len(pts)) if arc[i] <= at + self.topts.reach_px and
                   (d[i] <= self.topts.reach_px or arc[i] < at - self.topts.reach_px)]
        if reached:
            self.traffic.advance(m, p + max(reached))

    def _clear(self, m: int, state: RobotState, owner: int) -> None:
        """The stretch ahead the robot may drive: visits whose order allows them, unblocked."""
        p = self.traffic.progress[m]
        visits = self.traffic.plans[m].visits
        ahead = self.opts.max_speed_px_s ** 2 / (2 * self.opts.max_accel_px_s2) + 2 * self.opts.lookahead_px
        limit = p + int(math.ceil(ahead / self.topts.grid_px)) + 1
        c = p
        for i in range(p + 1, min(limit, len(visits) - 1) + 1):
            v = visits[i]
            if v.node in self.blocked or any(e in self.blocked for e in v.extra):
                if i == p + 1 and self._blocked_ahead(m, state):
                    self._clear(m, state, owner)  # parked where it stands: its one-node plan now
                    return
                break
            if i == p + 1:
                state.blocked_since = None
            b = self.traffic.blocker(m, i, owner)
            if b is not None:
                if i == p + 1:  # stuck where it is: a wait (one further ahead only shortens its stretch)
                    self.waits[m] = b
                break
            c = i
        state.cleared = c
        nodes = []
        for i in range(p, c + 1):
            if not nodes or nodes[-1] != visits[i].node:
                nodes.append(visits[i].node)
        state.path = self.roadmap.points[nodes]

    def _blocked_ahead(self, m: int, state: RobotState) -> bool:
        """The robot's next node is reported blocked: it waits there; blocked for BLOCK_REPLAN_S,
        it parks where it stands (so does every robot promised its place) and plans around.
        Returns whether it was parked."""
        if state.blocked_since is None:
            state.blocked_since = self.t
            return False
        if self.t - state.blocked_since < BLOCK_REPLAN_S or state.leg not in ("to_pick", "to_drop"):
            return False
        parked = park_cascade(self.traffic, m, self._standing(), self.plan_step)
        self._replan(parked)
        self.events.append({"t": round(self.t, 2), "kind": "blocked_replan", "robot": m, "parked": parked})
        return True

    def _tasks(self, m: int, state: RobotState, pose: Pose, owner: int) -> None:
        """Legs of the robot's task: start one, dwell at the pick, finish at the drop."""
        if not self.traffic.parked(m):
            return
        end = self.roadmap.points[self.traffic.current(m).node]
        if math.hypot(end[0] - pose.x, end[1] - pose.y) > self.topts.reach_px + ARRIVE_PX:
            return  # still driving onto its last node
        if state.leg in ("to_pick", "to_drop"):
            task = state.tasks[0]
            if self.roadmap.nearest(*(task.pick if state.leg == "to_pick" else task.drop)) != self.traffic.current(m).node:
                # parked short of its goal (a blocked-node cascade, a broken cycle, a re-map): not there yet
                if self.t >= state.retry_at:
                    self._plan_leg(m, state, owner)
                return
        if state.leg == "to_pick" and state.tasks[0].trip:
            state.leg = "to_drop"  # a single trip: it ends where it picks
            state.tasks[0].picked = self.t
        elif state.leg == "to_pick":
            state.leg, state.dwell_until = "picking", self.t + DWELL_S
            state.tasks[0].picked = self.t
        elif state.leg == "to_drop":
            task = state.tasks.pop(0)
            task.done = self.t
            self.done.append(task)
            self.events.append({"t": round(self.t, 2), "kind": "task_done", "task": task.id, "robot": m})
            state.leg = "idle"
        if state.leg == "picking" and self.t >= state.dwell_until:
            state.leg = "to_drop"
            state.failing_since = None
        if state.leg == "idle" and not state.tasks and self.dispatcher is not None and self.t < self.dispatch_until:
            tid, pick, drop = self.dispatcher.next(m, self._taken(m))
            state.tasks.append(Task(tid, m, pick, drop))
        if state.leg == "idle" and state.tasks:
            state.leg, state.failing_since = "to_pick", None
            state.tasks[0].assigned = self.t
        if state.leg in ("to_pick", "to_drop") and self.t >= state.retry_at:
            self._plan_leg(m, state, owner)

    def _taken(self, m: int) -> list[tuple[float, float]]:
        """Where the other robots stand and are going (no new task goes there)."""
        out = []
        for r, other in self.robots.items():
            if r == m:
                continue
            out.append(tuple(self.roadmap.points[self.traffic.plans[r].visits[-1].node]))
            out.append((self.localiser.tracks[r].pose.x, self.localiser.tracks[r].pose.y))
            for task in other.tasks:
                out += [task.pick, task.drop]
        return out

    def _plan_leg(self, m: int, state: RobotState, owner: int) -> None:
        task = state.tasks[0]
        goal_xy = task.pick if state.leg == "to_pick" else task.drop
        start = self.traffic.current(m).node
        goal = self.roadmap.nearest(*goal_xy)
        problem = None
        if goal is None:
            problem = f"({goal_xy[0]:g}, {goal_xy[1]:g}) is where the cameras see no room for a robot"
        elif self.roadmap.component(goal) != self.roadmap.component(start):
            problem = f"({goal_xy[0]:g}, {goal_xy[1]:g}) cannot be reached from where robot {m} is"
        if problem is not None:
            self._impossible(m, state, problem)
            return
        if goal == start:
            state.leg = "picking" if state.leg == "to_pick" else state.leg
            if state.leg == "picking":
                task.picked, state.dwell_until = self.t, self.t + DWELL_S
            else:
                task.done = self.t
                self.done.append(state.tasks.pop(0))
                state.leg = "idle"
            return
        plan = None
        shut = None  # the blocked nodes: not entered, nor passed beside on a diagonal move (`_clear` stops for both)
        if self.blocked:
            shut = np.zeros(len(self.roadmap), dtype=bool)
            shut[list(self.blocked)] = True
        corridor = self._corridor(state, start, goal)
        if corridor is not None:
            plan = self.traffic.plan(m, start, self.plan_step, goal, corridor, shut)
            self.fallbacks += plan is None
        if plan is None:
            plan = self.traffic.plan(m, start, self.plan_step, goal, closed=shut)
        if plan is None:
            state.failing_since = state.failing_since if state.failing_since is not None else self.t
            state.retry_at = self.t + self.topts.retry_s
            if self.t - state.failing_since > GIVE_UP_S:
                self._impossible(m, state, f"no plan to ({goal_xy[0]:g}, {goal_xy[1]:g}) for {GIVE_UP_S:g} s")
            return
        self.traffic.commit(plan)
        state.cleared, state.failing_since = 0, None
        task.free_flow_s += free_flow_time([self.roadmap.points[v.node] for v in plan.visits], self.opts, self.dt,
                                         self.topts.reach_px + ARRIVE_PX)
        self.events.append({"t": round(self.t, 2), "kind": "plan", "robot": m, "leg": state.leg,
                            "steps": len(plan.steps), "visits": len(plan.visits)})

    def _corridor(self, state: RobotState, start: int, goal: int) -> np.ndarray | None:
        """Nodes near the D-A* route between start and goal (None without route graphs)."""
        if self.planners is None:
            return None
        a, b = self.roadmap.points[start], self.roadmap.points[goal]
        try:
            path = self.planners.plan("dastar", (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
        except PlanningError:
            return None
        self.dastar_requests += path.requests
        state.route = path.waypoints(self.route_free)
        allowed = self.roadmap.near_path(state.route, self.topts.corridor_px)
        allowed[[start, goal]] = True
        return allowed

    def _impossible(self, m: int, state: RobotState, problem: str) -> None:
        task = state.tasks.pop(0)
        task.impossible = problem
        self.done.append(task)
        self.events.append({"t": round(self.t, 2), "kind": "task_impossible", "task": task.id, "robot": m,
                            "problem": problem})
        state.leg = "idle"

    def _deadlocks(self) -> None:
        cycle = find_cycle(self.waits)
        if cycle is None:
            return
        self.deadlocks += 1
        parked = break_cycle(self.traffic, cycle, self._standing(), self.plan_step)
        self._replan(parked)
        self.deadlocks_broken += 1
        self.events.append({"t": round(self.t, 2), "kind": "deadlock", "cycle": cycle, "parked": parked})

    def _standing(self) -> dict[int, int]:
        """The node each robot can stand on next, from the cameras' last estimate of it: where it
        stands when still; when driving, the first node of the stretch it was cleared that lies
        beyond its braking distance (at the speed the camera measured), or the stretch's end. A
        robot driving at top speed needs 30 px to stop: parked on its nearest node, already behind
        it, it would brake while turning back and swerve off its lane (into a shelf)."""
        at = {}
        for r, state in self.robots.items():
            track = self.localiser.tracks[r]
            pose = track.pose
            at[r] = self.roadmap.nearest(pose.x, pose.y)
            if at[r] is None:
                at[r] = self.traffic.current(r).node
            speed = math.hypot(*track.velocity) * self.fps
            if speed * self.dt < self.topts.reach_px or r not in self.traffic.plans:
                continue
            p = self.traffic.progress[r]
            visits = self.traffic.plans[r].visits
            nodes = [visits[i].node for i in range(p, min(state.cleared, len(visits) - 1) + 1)]
            if len(nodes) < 2:
                continue
            pts = self.roadmap.points[nodes]
            k, f = along(pts, pose.x, pose.y)
            arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
            here = arc[k] + f * (arc[k + 1] - arc[k])
            # the estimate and its speed are a frame old, and the next command acts a frame on
            speed = min(self.opts.max_speed_px_s, speed + self.opts.max_accel_px_s2 * self.dt)
            brake = speed ** 2 / (2 * self.opts.max_accel_px_s2) + 2 * speed * self.dt
            beyond = [i for i in range(len(nodes)) if arc[i] >= here + brake]
            at[r] = nodes[beyond[0] if beyond else -1]
        return at

    def _replan(self, parked: list[int]) -> None:
        """Robots parked where they stand plan their leg again at once."""
        for r in parked:
            self.robots[r].cleared = 0
            self.robots[r].retry_at = self.t
            self.robots[r].blocked_since = None

    # --- the judge --------------------------------------------------------------------------
    def _judge_localisation(self, estimates: dict) -> None:
        j = self.judge
        for m, state in self.robots.items():
            j.expected += 1
            s = estimates.get(m)
            if s is None:
                continue
            j.seen += 1
            truth = state.agv.motion
            j.errors_px.append(math.hypot(s.pose.x - truth.x, s.pose.y - truth.y))
            j.errors_deg.append(abs(math.degrees((s.pose.heading - truth.heading + math.pi) % (2 * math.pi) - math.pi)))

    def _judge_bodies(self) -> None:
        j = self.judge
        r = self.opts.radius_px
        ids = sorted(self.robots)
        xy = np.array([[self.robots[m].agv.motion.x, self.robots[m].agv.motion.y] for m in ids])
        h, w = self.truth_clear.shape
        for k, m in enumerate(ids):
            x, y = xy[k]
            ix, iy = int(np.clip(round(x), 0, w - 1)), int(np.clip(round(y), 0, h - 1))
            clear = float(self.truth_clear[iy, ix]) - 0.5  # to the edge of the obstacle pixel
            j.min_clearance_px = min(j.min_clearance_px, clear)
            if clear < r and m not in j.touching:
                j.touches += 1
                j.touching.add(m)
                self.events.append({"t": round(self.t, 2), "kind": "touch", "robot": m, "at": [round(x, 1), round(y, 1)]})
            elif clear >= r:
                j.touching.discard(m)
            self._judge_movers(m, x, y)
        j.last_xy = {m: (float(xy[k][0]), float(xy[k][1])) for k, m in enumerate(ids)}
        if len(ids) < 2:
            return
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        iu = np.triu_indices(len(ids), 1)
        j.min_gap_px = min(j.min_gap_px, float(d[iu].min()) - 2 * r)
        for a, b in zip(*iu):
            pair = (ids[a], ids[b])
            if d[a, b] < 2 * r:
                if pair not in j.in_contact:
                    j.collisions += 1
                    j.in_contact.add(pair)
                    self.events.append({"t": round(self.t, 2), "kind": "collision", "robots": list(pair)})
            else:
                j.in_contact.discard(pair)

    def _judge_movers(self, m: int, x: float, y: float) -> None:
        """A person or forklift within the robot's radius: a touch when the robot's own motion
        over the frame closed more of the gap than the mover's (it drove into the mover's way),
        else a hit by the mover (it drove into the robot, which could not outrun it). Both are
        logged with the mover's kind; neither is hidden, they are counted apart."""
        j = self.judge
        r = self.opts.radius_px
        before = dict((k, body) for k, _, body in self.world.movers(self.t - self.dt))
        px, py = j.last_xy.get(m, (x, y))
        for k, kind, body in self.world.movers(self.t):
            if rect_distance(body, x, y) >= r:
                j.hit.discard((m, k))
                continue
            j.min_clearance_px = min(j.min_clearance_px, rect_distance(body, x, y))
            if (m, k) in j.hit:
                continue
            j.hit.add((m, k))
            old = before.get(k, body)
            by_robot = rect_distance(old, px, py) - rect_distance(old, x, y)
            by_mover = rect_distance(old, px, py) - rect_distance(body, px, py)
            event = {"t": round(self.t, 2), "robot": m, "at": [round(x, 1), round(y, 1)], "mover": kind}
            if by_robot >= by_mover:
                j.touches += 1
                self.events.append({**event, "kind": "touch"})
            else:
                j.mover_hits += 1
                self.events.append({**event, "kind": "hit_by_mover"})

    def busy(self) -> bool:
        """Whether any robot still has a task."""
        return any(s.tasks for s in self.robots.values())

    def run(self, seconds: float, drain_s: float, on_frame=None) -> None:
        """Hand out tasks for `seconds`, then let the robots finish theirs for at most `drain_s`."""
        self.dispatch_until = seconds
        while self.t < seconds or (self.busy() and self.t < seconds + drain_s):
            self.step()
            if on_frame is not None:
                on_frame(self)

    def summary(self, seconds: float) -> dict:
        """The run's outcome, judged by the truth (collisions, touches, localisation) and counted
        from the tasks (done in the first `seconds`, never finished)."""
        done = [t for t in self.done if t.done is not None]
        in_window = [t for t in done if t.done <= seconds]
        unfinished = sum(len(s.tasks) for s in self.robots.values())
        ratios = [(t.done - t.assigned) / (t.free_flow_s + (0.0 if t.trip else DWELL_S)) for t in done
                  if t.free_flow_s > 0]
        inter = sum(self.traffic.messages.values()) + self.handovers + self.dastar_requests
        j = self.judge
        return {
            "robots": len(self.robots), "simulated_s": round(self.t, 2), "tasks_done": len(in_window),
            "tasks_per_hour": round(len(in_window) / seconds * 3600.0, 1),
            "mean_task_ratio": round(float(np.mean(ratios)), 3) if ratios else None,
            "collisions": j.collisions, "obstacle_touches": j.touches, "hit_by_movers": j.mover_hits,
            "deadlocks_detected": self.deadlocks, "deadlocks_broken": self.deadlocks_broken,
            "unfinished": unfinished, "impossible": sum(t.impossible is not None for t in self.done),
            "messages_per_task": round(inter / max(1, len(done)), 1),
            "commands_per_task": round(self.commands / max(1, len(done)), 1),
            "loc_err_p95_px": round(float(np.percentile(j.errors_px, 95)), 3) if j.errors_px else None,
            "loc_err_p95_deg": round(float(np.percentile(j.errors_deg, 95)), 3) if j.errors_deg else None,
            "detection_rate": round(j.seen / max(1, j.expected), 4), "handovers": self.handovers,
            "min_gap_px": round(j.min_gap_px, 2) if math.isfinite(j.min_gap_px) else None,
            "min_clearance_px": round(j.min_clearance_px, 2), "corridor_fallbacks": self.fallbacks,
            "pixels_read_per_frame": round(self.pixels / max(1, self.frame)),
        }


@dataclass
class Floor:
    """A hall known only by its free mask: nothing to render (with `TruthPoses`)."""

    base: np.ndarray

    def movers(self, t: float) -> list:
        """Nobody walks or drives on it."""
        return []


class TruthPoses:
    """Robots located by the simulator's truth instead of by their markers, for runs whose robots
    are too small for one (`bench mapf`: a robot 0.8 of a Moving AI cell across): the owner is
    still the camera whose part holds the robot, handed over as it crosses."""

    def __init__(self, layout: Layout) -> None:
        from discmahn.robots.localise import Ownership, Track

        self.ownership, self._track = Ownership(layout), Track
        self.poses = dict  # the fleet sets this to its robots' true poses
        self.tracks: dict = {}

    def scan(self, render, t: float):
        return self.step(render, t)

    def step(self, render, t: float):
        from discmahn.robots.localise import FrameSightings, Sighting

        out = FrameSightings()
        for m, pose in self.poses().items():
            owner = self.ownership.owner(pose.x, pose.y)
            track = self.tracks.get(m)
            if track is None:
                self.tracks[m] = track = self._track(owner, pose, seen_at=t)
            elif owner is not None and owner != track.owner:
                out.handovers.append((m, track.owner, owner))
                track.owner = owner
            track.pose = pose
            out.estimates[m] = Sighting(m, pose, track.owner)
            out.seen_by[m] = 1
        return out


def carried(plan: Plan, progress: int, moved: np.ndarray, roadmap: Roadmap) -> Plan | None:
    """The plan from the robot's current visit on, on a new roadmap (`moved`: old node -> new
    node, -1 where it went), or None when a node or a move of it is gone. The visits behind the
    robot are left out: no one waits for a step it has moved past."""
    visits = plan.visits[progress:]
    nodes = [int(moved[v.node]) for v in visits]
    if min(nodes) < 0 or any(moved[e] < 0 for v in visits[1:] for e in v.extra):
        return None
    for a, b in zip(nodes, nodes[1:]):
        if not any(v == b for v, _, _ in roadmap.neighbours[a]):
            return None
    first = visits[0].start - plan.visits[0].start
    steps = [(int(moved[n]), tuple(int(moved[e]) for e in extra)) for n, extra in plan.steps[first:]]
    steps[0] = (steps[0][0], ())
    out = [Visit(m, v.start, v.end, tuple(int(moved[e]) for e in v.extra)) for m, v in zip(nodes, visits)]
    out[0].extra = ()
    return Plan(plan.robot, out, plan.made_at, steps)


def clearance(free: np.ndarray) -> np.ndarray:
    """Distance (px) from every pixel to the nearest obstacle pixel (the hall's edge counts)."""
    return cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]


def rect_distance(rect: Rect, x: float, y: float) -> float:
    """Distance (px) from (x, y) to the edge of a rectangle of pixels (0 inside), as `clearance`
    counts it to an obstacle pixel's edge."""
    x0, y0, w, h = rect
    dx = max(x0 - 0.5 - x, 0.0, x - (x0 + w - 0.5))
    dy = max(y0 - 0.5 - y, 0.0, y - (y0 + h - 0.5))
    return math.hypot(dx, dy)


def free_flow_time(points: list[np.ndarray], opts: RobotOptions, dt: float, reach: float) -> float:
    """The time the robot alone takes along the nodes of a plan (waits left out), from standing to
    standing within `reach` of the end (as the fleet counts arriving), at its own dynamics and
    controller on its true pose."""
    pts = [points[0]]
    for p in points[1:]:
        if not np.allclose(p, pts[-1]):
            pts.append(p)
    path = np.array(pts, dtype=np.float64)
    if len(path) < 2:
        return 0.0
    d = path[1] - path[0]
    agv = Agv(0, Pose(float(path[0][0]), float(path[0][1]), math.atan2(d[1], d[0])), opts)
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    limit = 10.0 * length / opts.max_speed_px_s + 10.0
    t = 0.0
    while t < limit:
        m = agv.motion
        if math.hypot(m.x - path[-1][0], m.y - path[-1][1]) <= reach:
            return t
        agv.hear(t, m.pose, path, dt)
        agv.step(t, dt)
        t += dt
    return t


def check_starts(starts: dict[int, Pose], free: np.ndarray, layout: Layout, opts: RobotOptions) -> None:
    """One-line errors for robots that cannot start: in an obstacle, outside every view, on top of
    another, a marker id the dictionary does not have."""
    from discmahn.robots.body import dictionary_size
    from discmahn.robots.localise import Ownership

    size = dictionary_size(opts.dictionary)
    clear = clearance(free)
    own = Ownership(layout)
    h, w = free.shape
    for m, p in starts.items():
        if not (0 <= m < size):
            raise InputError(f"robot marker {m} is not in {opts.dictionary} (ids 0..{size - 1})")
        if own.owner(p.x, p.y) is None:
            raise InputError(f"robot {m} starts at ({p.x:g}, {p.y:g}), outside every camera's view")
        ix, iy = int(round(p.x)), int(round(p.y))
        if not (0 <= ix < w and 0 <= iy < h) or clear[iy, ix] - 0.5 < opts.radius_px:
            raise InputError(f"robot {m} starts at ({p.x:g}, {p.y:g}), inside or against an obstacle")
    ids = sorted(starts)
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            if math.hypot(starts[a].x - starts[b].x, starts[a].y - starts[b].y) < 2 * opts.radius_px:
                raise InputError(f"robots {a} and {b} start on top of each other")
