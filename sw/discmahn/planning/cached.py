"""Beyond the paper: A* over the transition-point graph, each camera answering once with its table.

A camera's border table holds its costs between all of its transition points (computed once,
kept by the camera). The asker runs A* over the transition points (plus the start and the goal),
fetching a camera's table the first time the search settles one of its points. Since every
crossing between cameras passes a shared transition point, this search is exact on the joined
graph: the result equals the flat optimum for the same snapped start and goal. The path is then
rebuilt as in Algorithm 2, one `local_path` request per camera segment.

An asker that plans again and again may keep the tables between queries (`tables`, camera ->
table): a camera is then asked for its table only once. Whoever keeps them must drop a camera's
table when that camera's graph changes (`VersionedPlanners` does, by version), or the search
would cross the camera on costs of a map that is gone.
"""
from __future__ import annotations

import math

from discmahn.errors import PlanningError
from discmahn.hierarchy import ParentGraph
from discmahn.planning.links import Link, Network
from discmahn.planning.path import Path, assemble
from discmahn.planning.query import Anchor, open_query
from discmahn.search import Frontier

START, GOAL = "@start", "@goal"


def plan_cached(network: Network, parent: ParentGraph, start: tuple[float, float],
                goal: tuple[float, float], tables: dict[int, dict] | None = None) -> Path:
    """Exact path over the transition-point graph from start to goal (global pixels); the border
    tables come from `tables` where it has them, and those fetched are added to it."""
    link, s, g = open_query(network, parent, start, goal)
    search = _TableSearch(link, s, g, {} if tables is None else tables)
    pred = search.run()
    path = _rebuild(link, s, g, pred)
    path.requests, path.bytes = link.stats.requests, link.stats.bytes
    path.stats = {"tables": len(search.used), "tables_fetched": search.fetched}
    return path


class _TableSearch:
    def __init__(self, link: Link, s: Anchor, g: Anchor, kept: dict[int, dict]) -> None:
        self.link, self.s, self.g = link, s, g
        self.kept = kept  # camera -> border table, possibly from earlier queries
        self.used: set[int] = set()
        self.fetched = 0
        self.where: dict[str, tuple[tuple[float, float], set[int]]] = {}  # key -> point, its cameras
        self.dist: dict[str, float] = {START: 0.0}
        self.pred: dict[str, tuple[str, int]] = {}
        self.done: set[str] = set()
        self.frontier: Frontier[str] = Frontier()
        reply = link.request(g.camera, "point_costs", {"source": {"wp": g.waypoint}})
        self.to_goal = {k: c for k, c in zip(reply["keys"], reply["costs"]) if c is not None}
        self.frontier.push(0.0, START)

    def table(self, camera: int) -> dict:
        """A camera's border table, asked for only when no kept one exists."""
        t = self.kept.get(camera)
        if t is None:
            t = dict(self.link.request(camera, "border_table", {}))
            t["index"] = {k: i for i, k in enumerate(t["keys"])}
            self.kept[camera] = t
            self.fetched += 1
        if camera not in self.used:
            self.used.add(camera)
            for k, n, p in zip(t["keys"], t["neighbours"], t["points"]):
                self.where.setdefault(k, (tuple(p), set()))[1].update((camera, n))
        return t

    def _relax(self, node: str, via: str, camera: int, cost: float) -> None:
        if node in self.done or cost >= self.dist.get(node, math.inf):
            return
        self.dist[node] = cost
        self.pred[node] = (via, camera)
        if node == GOAL:
            h = 0.0
        else:
            (x, y), _ = self.where[node]
            h = math.hypot(x - self.g.point[0], y - self.g.point[1])
        self.frontier.push(cost + h, node)

    def run(self) -> dict[str, tuple[str, int]]:
        while self.frontier:
            _, node = self.frontier.pop()
            if node in self.done:
                continue
            if node == GOAL:
                return self.pred
            self.done.add(node)
            if node == START:
                self._expand_start()
            else:
                self._expand_tp(node)
        raise PlanningError(f"no path from the start in camera {self.s.camera} to the goal in camera {self.g.camera}")

    def _expand_start(self) -> None:
        s, g = self.s, self.g
        reply = self.link.request(s.camera, "point_costs", {"source": {"wp": s.waypoint}})
        self.table(s.camera)
        for k, c in zip(reply["keys"], reply["costs"]):
            if c is not None:
                self._relax(k, START, s.camera, c)
        if s.camera == g.camera:
            direct = self.link.request(s.camera, "local_cost", {"from": {"wp": s.waypoint}, "to": {"wp": g.waypoint}})
            if direct["cost"] is not None:
                self._relax(GOAL, START, s.camera, direct["cost"])

    def _expand_tp(self, key: str) -> None:
        base = self.dist[key]
        for camera in sorted(self.where[key][1]):
            t = self.table(camera)
            row = t["costs"][t["index"][key]]
            for other, c in zip(t["keys"], row):
                if c is not None and other != key:
                    self._relax(other, key, camera, base + c)
            if camera == self.g.camera and key in self.to_goal:
                self._relax(GOAL, key, camera, base + self.to_goal[key])


def _ref(node: str, s: Anchor, g: Anchor) -> dict:
    if node == START:
        return {"wp": s.waypoint}
    if node == GOAL:
        return {"wp": g.waypoint}
    return {"tp": node}


def _rebuild(link: Link, s: Anchor, g: Anchor, pred: dict[str, tuple[str, int]]) -> Path:
    """From the goal back to the start: each step of the search is one camera's local path."""
    segments, cameras = [], []
    node = GOAL
    while node != START:
        via, camera = pred[node]
        segments.append(link.request(camera, "local_path", {"from": _ref(via, s, g), "to": _ref(node, s, g)}))
        cameras.append(camera)
        node = via
    segments.reverse()
    cameras.reverse()
    return assemble(s.xy, g.xy, segments, (s.distance, g.distance), cameras)
