"""Many robots at once: reservations in space and time, held by the cameras, and their order.

Planning (prioritised, in the spirit of Velagapudi, Sycara and Scerri 2010). A robot's plan is a
node of the roadmap per plan step (as long as a lattice step takes at top speed), found by a
safe-interval search (`Traffic.plan`) that avoids every reservation already made, so plans made
earlier have priority over later ones; the fleet keeps the search near the leg's D-A* route.
Each camera holds the reservations of the nodes it owns (`CameraTable`); a plan asks each camera
its search touches (one request and reply each), then reserves in each camera it crosses; the
cameras whose parts meet at a transition point hold the crossing between them, each for its own
nodes, so they agree it there. A robot standing on node u at step t reserves every node in
conflict with u at steps t-1, t and t+1 (a diagonal move, the two nodes beside it too, at the
step it starts): no other robot may be there then, which leaves one step between one robot
leaving a place and another entering it. A plan ends at its goal, kept for good (the robot parks
there) until the robot's next plan from there.

Execution (after Hoenig et al.'s action dependency graph, 2019). Robots never follow the clock:
a robot may start for the next node of its plan only when every other robot that reserved a
conflicting node at an earlier step has moved past that step (`Traffic.blocker`). So a late
robot makes the others wait for it instead of meeting it.

Why no robot is ever lost in a cycle of waits. Say robot A waits for B: A's next visit starts at
planned step s_A, and B holds a reservation in conflict with it at a step tau < s_A that it has
not moved past, so tau lies in B's current visit or a later one. Reservations of conflicting
nodes are at least two steps apart (the one-step gap): if tau is in B's current visit, that whole
visit ends before s_A - 1; if it is in a later visit, that visit starts no later than tau + 1 <
s_A. Either way B's next visit starts at s_B < s_A. Along a chain of waits A -> B -> C -> ... the
planned step of each waiting robot's next visit falls strictly; a cycle would need it to come
back to where it started, so there is none. A parked robot waits for no one, so a chain ends
there. This holds whatever the delays, because it only uses planned steps, and across plans made
at different times, because every plan avoids every reservation still held. A robot that cannot
get a plan (its way closed by parked robots) stays parked and tries again every `retry_s`; it is
no one's wait.

What could still close a cycle: a robot whose plan was dropped mid-way (a deadlock being broken,
a camera reporting its way blocked for good) parks where it stands, on nodes others had been
promised after it left. So each frame the cameras follow the waits (each robot waits for at most
one other; the owner camera knows it, and the chain is followed from camera to camera) and a
cycle found is broken (`break_cycle`): the robot in it with the latest plan drops its plan and
parks where it is; every robot still holding a reservation on a node in conflict with it drops
its plan and parks too (and so on), and they all plan again from where they stand, one after
the other, each against the others' parked places and every plan still held.
"""
from __future__ import annotations

import bisect
import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from discmahn.config import TrafficOptions
from discmahn.robots.roadmap import STEP_COST, Roadmap
from discmahn.search import Frontier

FOREVER = 1 << 60
EXTRA_WAIT = 50  # a diagonal move waits at most this many steps for the nodes beside it


@dataclass
class Visit:
    """A stay on one node: from plan step `start` to `end` (FOREVER when parked there)."""

    node: int
    start: int
    end: int
    extra: tuple[int, ...] = ()  # the nodes beside a diagonal move into this node


@dataclass
class Plan:
    robot: int
    visits: list[Visit]
    made_at: int  # the plan step it was made at: later plans have lower priority
    steps: list[tuple[int, tuple[int, ...]]] = field(default_factory=list)  # per step: node, extra nodes


class CameraTable:
    """One camera's reservations, for the nodes it owns."""

    def __init__(self, cam_id: int) -> None:
        self.id = cam_id
        self.marks: dict[int, dict[int, set[int]]] = {}  # node -> step -> robots (one step either side)
        self.forever: dict[int, dict[int, int]] = {}  # node -> robot -> first step it is kept for good
        self.covers: dict[int, dict[int, list[int]]] = {}  # node -> robot -> steps it reserved it (ascending)

    def taken(self, node: int, t: int, robot: int) -> bool:
        """Whether another robot holds node at step t."""
        who = self.marks.get(node, {}).get(t)
        if who and (len(who) > 1 or robot not in who):
            return True
        return any(r != robot and start <= t for r, start in self.forever.get(node, {}).items())

    def last_taken(self, node: int, robot: int) -> int:
        """The last step another robot holds node at (FOREVER when someone keeps it for good)."""
        if any(r != robot for r in self.forever.get(node, {})):
            return FOREVER
        steps = [t for t, who in self.marks.get(node, {}).items() if who - {robot}]
        return max(steps, default=-FOREVER)


class Traffic:
    """Every camera's table over one roadmap, the robots' plans and where each robot has got to."""

    def __init__(self, roadmap: Roadmap, camera_ids: list[int], opts: TrafficOptions = TrafficOptions()) -> None:
        self.roadmap, self.opts = roadmap, opts
        self.tables = {c: CameraTable(c) for c in camera_ids}
        self.plans: dict[int, Plan] = {}
        self.progress: dict[int, int] = {}  # robot -> index of its current visit
        self.messages: Counter = Counter()

    def table(self, node: int) -> CameraTable:
        return self.tables[int(self.roadmap.owner[node])]

    # --- reservations -----------------------------------------------------------------------
    def park(self, robot: int, node: int, t: int) -> None:
        """A robot with no plan: it keeps `node` for good from step t."""
        self.release(robot)
        plan = Plan(robot, [Visit(node, t, FOREVER)], t, [(node, ())])
        self._reserve(plan)

    def release(self, robot: int) -> None:
        """Every reservation of the robot removed (its plan is done with)."""
        plan = self.plans.pop(robot, None)
        self.progress.pop(robot, None)
        if plan is None:
            return
        for t, u in occupancy(plan):
            for w in self.roadmap.conflicts[u]:
                table = self.table(w)
                for dt in (-1, 0, 1):
                    who = table.marks.get(w, {}).get(t + dt)
                    if who is not None:
                        who.discard(robot)
                table.covers.get(w, {}).pop(robot, None)
        last = plan.visits[-1]
        if last.end == FOREVER:
            for w in self.roadmap.conflicts[last.node]:
                self.table(w).forever.get(w, {}).pop(robot, None)

    def _reserve(self, plan: Plan) -> None:
        robot = plan.robot
        touched: set[int] = set()
        for t, u in occupancy(plan):
            for w in self.roadmap.conflicts[u]:
                w = int(w)
                table = self.table(w)
                touched.add(table.id)
                marks = table.marks.setdefault(w, {})
                for dt in (-1, 0, 1):
                    marks.setdefault(t + dt, set()).add(robot)
                steps = table.covers.setdefault(w, {}).setdefault(robot, [])
                if not steps or steps[-1] < t:
                    steps.append(t)
                elif t < steps[-1]:
                    bisect.insort(steps, t)
        last = plan.visits[-1]
        if last.end == FOREVER:
            for w in self.roadmap.conflicts[last.node]:
                table = self.table(int(w))
                touched.add(table.id)
                table.forever.setdefault(int(w), {})[robot] = last.start - 1
        self.plans[robot] = plan
        self.progress[robot] = 0
        self.messages["reserve"] += len(touched)

    def free(self, robot: int, node: int, t: int) -> bool:
        return not self.table(node).taken(node, t, robot)

    # --- planning ---------------------------------------------------------------------------
    def plan(self, robot: int, start: int, t0: int, goal: int, allowed: np.ndarray | None = None,
             closed: np.ndarray | None = None) -> Plan | None:
        """The earliest space-time path from (start, t0) to goal that every reservation of the
        other robots allows and after which goal stays free for good; None when the search finds
        none within `max_expansions`. Only through `allowed` nodes when given; with `closed`
        (nodes a static map change took away), through none of them, not even beside a diagonal
        move (its body sweeps the two nodes beside it).

        Safe-interval path planning (Phillips and Likhachev 2011): a search state is a node and
        one of its runs of steps free of other robots, reached at the earliest step, so waiting
        costs no states; a move leaves its node at any step of the node's interval."""
        rm = self.roadmap
        if self.table(goal).last_taken(goal, robot) == FOREVER:
            return None  # a robot is parked there: no plan until it leaves
        h = rm.distances(goal, allowed)
        if not math.isfinite(h[start]):
            return None
        intervals: dict[int, list[tuple[int, int]]] = {}

        def safe(v: int) -> list[tuple[int, int]]:
            if v not in intervals:
                intervals[v] = self._safe_intervals(robot, v, t0)
            return intervals[v]

        own = safe(start)
        first = next(((a, b) for a, b in own if a <= t0 <= b), (t0, own[0][0] - 1 if own else FOREVER))
        states: list[tuple[int, int, int, tuple[int, ...], tuple[int, int]]] = [(start, t0, -1, (), first)]
        frontier: Frontier[int] = Frontier()  # states by (f, -g): ties go deepest first, then in push order
        frontier.push((h[start], 0.0), 0)
        done: set[tuple[int, int]] = set()
        expansions = 0
        found = None
        while frontier and expansions < self.opts.max_expansions:
            (_, neg_g), k = frontier.pop()
            node, t, _, _, (lo, hi) = states[k]
            if (node, lo) in done:
                continue
            done.add((node, lo))
            expansions += 1
            if node == goal and hi >= FOREVER:
                found = k
                break
            g = -neg_g
            for v, length, extra in rm.neighbours[node]:
                if allowed is not None and not allowed[v]:
                    continue
                if closed is not None and (closed[v] or any(closed[e] for e in extra)):
                    continue
                for c, d in safe(v):
                    if c > hi + 1 or d < t + 1:
                        continue
                    arrive = max(t + 1, c)
                    latest = min(hi + 1, d, arrive + EXTRA_WAIT)
                    while arrive <= latest and any(not self.free(robot, e, arrive - 1) for e in extra):
                        arrive += 1
                    if arrive > latest or (v, c) in done:
                        continue
                    ng = g + STEP_COST * (arrive - t) + length
                    states.append((v, arrive, k, extra, (c, d)))
                    frontier.push((ng + h[v], -ng), len(states) - 1)
        self.messages["plan"] += 2 * len({int(rm.owner[n]) for n in intervals})
        return None if found is None else self._plan_from(robot, states, found)

    def _safe_intervals(self, robot: int, node: int, t0: int) -> list[tuple[int, int]]:
        """The maximal runs of steps from t0 on when no other robot holds the node."""
        table = self.table(node)
        end = min((start for r, start in table.forever.get(node, {}).items() if r != robot), default=FOREVER)
        taken = sorted(t for t, who in table.marks.get(node, {}).items() if t0 <= t < end and who - {robot})
        out, lo = [], t0
        for t in taken:
            if t > lo:
                out.append((lo, t - 1))
            lo = max(lo, t + 1)
        if lo < end:
            out.append((lo, end - 1 if end < FOREVER else FOREVER))
        return out

    def _plan_from(self, robot: int, states: list, k: int) -> Plan:
        """The plan of the search's chain of states: the robot waits on each node until it moves."""
        chain = []
        while k >= 0:
            node, t, parent, extra, _ = states[k]
            chain.append((node, t, extra))
            k = parent
        chain.reverse()
        t0 = chain[0][1]
        steps: list[tuple[int, tuple[int, ...]]] = []
        for i, (node, t, extra) in enumerate(chain):
            steps.append((node, extra))
            stay = chain[i + 1][1] - t - 1 if i + 1 < len(chain) else 0
            steps.extend((node, ()) for _ in range(stay))
        visits: list[Visit] = []
        for i, (node, extra) in enumerate(steps):
            if visits and visits[-1].node == node:
                visits[-1].end = t0 + i
            else:
                visits.append(Visit(node, t0 + i, t0 + i, extra))
        visits[-1].end = FOREVER
        return Plan(robot, visits, t0, steps)

    def commit(self, plan: Plan) -> None:
        """The plan's reservations made in every camera it crosses (the robot's old ones freed)."""
        self.release(plan.robot)
        self._reserve(plan)

    # --- execution --------------------------------------------------------------------------
    def current(self, robot: int) -> Visit:
        return self.plans[robot].visits[self.progress[robot]]

    def blocker(self, robot: int, index: int, asking: int) -> int | None:
        """The robot that must move on first before `robot` may start visit `index` of its plan
        (one with a conflicting reservation at an earlier step it has not moved past), or None.
        `asking` is the camera that asks: a node of another camera's costs a message."""
        visit = self.plans[robot].visits[index]
        for u, start in [(visit.node, visit.start)] + [(e, visit.start - 1) for e in visit.extra]:
            table = self.table(u)
            if table.id != asking:
                self.messages["order"] += 1
            for other, since in table.forever.get(u, {}).items():
                if other != robot and since < start:
                    return other
            for other, steps in table.covers.get(u, {}).items():
                if other == robot or other not in self.plans:
                    continue
                i = bisect.bisect_left(steps, start) - 1
                if i >= 0 and steps[i] >= self.current(other).start:
                    return other
        return None

    def advance(self, robot: int, index: int) -> None:
        """The robot has reached visit `index` of its plan."""
        self.progress[robot] = max(self.progress[robot], index)

    def parked(self, robot: int) -> bool:
        """Whether the robot stands on the last node of its plan (kept for good)."""
        plan = self.plans.get(robot)
        return plan is not None and self.progress[robot] == len(plan.visits) - 1


def occupancy(plan: Plan) -> list[tuple[int, int]]:
    """(step, node) of everything the plan occupies: its node at each step, and the two nodes
    beside a diagonal move at the step the move starts (the move is over when the robot stands on
    its node, so a robot that has arrived holds them no more)."""
    start = plan.visits[0].start
    out = []
    for k, (node, extra) in enumerate(plan.steps):
        out.append((start + k, node))
        out.extend((start + k - 1, e) for e in extra)
    return out


def find_cycle(waits: dict[int, int]) -> list[int] | None:
    """A cycle in the waits (robot -> the robot it waits for), or None."""
    done: set[int] = set()
    for start in waits:
        path, where = [], {}
        r = start
        while r in waits and r not in done and r not in where:
            where[r] = len(path)
            path.append(r)
            r = waits[r]
        if r in where:
            return path[where[r]:]
        done.update(path)
    return None


def break_cycle(traffic: Traffic, cycle: list[int], at: dict[int, int], t: int) -> list[int]:
    """Break a cycle of waits: the robot in it with the latest plan parks where it stands (`at`:
    robot -> the node it stands on), with `park_cascade`. Returns the robots parked."""
    return park_cascade(traffic, max(cycle, key=lambda r: (traffic.plans[r].made_at, r)), at, t)


def park_cascade(traffic: Traffic, first: int, at: dict[int, int], t: int) -> list[int]:
    """Park a robot where it stands, and every robot still to come by a reservation in conflict
    with a parked robot's node (and so on): none of them is then promised a place another stands
    on. Returns the robots parked (to plan again from where they are)."""
    parked, todo = [], [first]
    while todo:
        r = todo.pop()
        if r in parked:
            continue
        parked.append(r)
        traffic.park(r, at[r], t)
        for w in traffic.roadmap.conflicts[at[r]]:
            for other, steps in traffic.table(int(w)).covers.get(int(w), {}).items():
                if other not in parked and other in traffic.plans and steps and steps[-1] >= traffic.current(other).start \
                        and not traffic.parked(other):
                    todo.append(other)
    return parked
