"""What a camera answers: the handlers behind `Link.request`, holding only its own child graph and P.

A node of a camera's graph is named in messages as `{"wp": index}` (one of its waypoints) or
`{"tp": key}` (one of its transition points), so names mean the same to both sides of a link.
Unreachable costs travel as null, never as infinity (which JSON does not have).
A camera computes its shortest-path trees from each of its transition points when it starts
(its graph does not change between queries), so requests from a transition point are lookups.
"""
from __future__ import annotations

from discmahn.errors import InputError, PlanningError
from discmahn.hierarchy import ChildGraph, ParentGraph, child_graph
from discmahn.planning.local import astar, dijkstra, snap, trace
from discmahn.waypoints import CameraGraph


class CameraAgent:
    """One camera's side of planning; `handle(kind, payload)` is what a network server calls."""

    HANDLERS = {
        "snap": "_snap", "crossing": "_crossing", "point_costs": "_point_costs", "local_cost": "_local_cost",
        "local_path": "_local_path", "greedy_step": "_greedy_step", "border_table": "_border",
    }
    KINDS = frozenset(HANDLERS)  # the request kinds a camera answers

    def __init__(self, child: ChildGraph, parent: ParentGraph) -> None:
        self.child = child
        self.parent = parent
        self._border_table: dict | None = None
        self._xy = child.points.tolist()
        self._trees = {t: dijkstra(child.adjacency, t) for t in range(child.n_waypoints, len(child.points))}
        first = next(iter(self._trees.values()), ({}, {}))[0]
        self._tps_connected = all(t in first for t in self._trees)
        # answers from a transition point never change, so they are prepared once
        self._exits = {t: self._exit_table(t) for t in self._trees}

    @classmethod
    def from_camera(cls, camera: CameraGraph, parent: ParentGraph) -> "CameraAgent":
        return cls(child_graph(camera), parent)

    def handle(self, kind: str, payload: dict) -> dict:
        method = self.HANDLERS.get(kind)
        if method is None:
            raise InputError(f"camera {self.child.camera_id} does not answer requests of kind {kind!r}")
        return getattr(self, method)(payload)

    # --- names <-> nodes ---------------------------------------------------------------------

    def node(self, ref: dict) -> int:
        """Local node index of a message's node name."""
        c = self.child
        wp = ref.get("wp")  # a boolean is an int to Python, never a waypoint index to us
        if isinstance(wp, int) and not isinstance(wp, bool) and 0 <= wp < c.n_waypoints:
            return wp
        if "tp" in ref and c.has_tp(ref["tp"]):
            return c.tp_node(ref["tp"])
        raise InputError(f"camera {c.camera_id} has no node {ref!r}")

    def _tree(self, source: int, targets: set[int] | None = None) -> tuple[dict[int, float], dict[int, int]]:
        """Costs and predecessors from `source`: kept for transition points, searched otherwise."""
        tree = self._trees.get(source)
        return tree if tree is not None else dijkstra(self.child.adjacency, source, targets)

    def _path(self, a: int, b: int) -> tuple[float, list[int]] | None:
        """Cheapest node path a..b, from a kept tree when either end is a transition point."""
        for src, dst, flip in ((a, b, False), (b, a, True)):
            tree = self._trees.get(src)
            if tree is not None:
                dist, pred = tree
                if dst not in dist:
                    return None
                nodes = trace(pred, src, dst)
                return dist[dst], nodes[::-1] if flip else nodes
        return astar(self.child.adjacency, self.child.points, a, b)

    def _exit_table(self, source: int) -> dict[int, list[list]]:
        """Per neighbour, `[neighbour, key, cost, x, y]` for each of its points `source` reaches."""
        c = self.child
        dist, _ = self._tree(source, set(range(c.n_waypoints, len(c.points))))
        return {n: [[n, c.tp_keys[t - c.n_waypoints], dist[t], *self._xy[t]]
                    for t in c.tps_toward(n) if t in dist and t != source] for n in set(c.tp_neighbours)}

    def _component(self, source: int) -> list[str] | None:
        """Keys of the transition points `source` reaches, or None when they all hang together."""
        if self._tps_connected:
            return None
        c = self.child
        reached, _ = self._tree(source)
        return [c.tp_keys[t - c.n_waypoints] for t in range(c.n_waypoints, len(c.points)) if t in reached]

    def _describe(self, nodes: list[int]) -> dict:
        c = self.child
        return {"points": [self._xy[n] for n in nodes],
                "transition": [n >= c.n_waypoints for n in nodes]}

    # --- handlers ----------------------------------------------------------------------------

    def _snap(self, payload: dict) -> dict:
        x, y = payload["point"]
        index, distance = snap(self.child, float(x), float(y), payload.get("what", "point"))
        return {"waypoint": index, "distance": distance, "point": self.child.points[index].tolist()}

    def _crossing(self, payload: dict) -> dict:
        """Algorithm 1's request: the cost of crossing this camera from the entry to its exits.

        Every transition point toward a neighbour in `toward` that the entry reaches is an exit,
        sent as a compact `[neighbour, tp key, cost, x, y]` (the message D-A* sends most). When
        this camera's transition points fall into several components of its graph (walls inside
        the view), `component` lists the keys the entry reaches, so the asker can tell which
        entries this answer already covers; otherwise it is null and covers the whole camera.
        """
        source = self.node(payload["entry"])
        table = self._exits.get(source)
        if table is None:
            table = self._exit_table(source)
        exits = [e for n in payload.get("toward", []) for e in table.get(int(n), ())]
        return {"exits": exits, "component": self._component(source)}

    def _point_costs(self, payload: dict) -> dict:
        """Costs between one node (the start or the goal) and every transition point of this camera."""
        c = self.child
        dist, _ = self._tree(self.node(payload["source"]), set(range(c.n_waypoints, len(c.points))))
        return {"keys": list(c.tp_keys),
                "costs": [dist.get(c.n_waypoints + i) for i in range(len(c.tp_keys))]}

    def _local_cost(self, payload: dict) -> dict:
        found = self._path(self.node(payload["from"]), self.node(payload["to"]))
        return {"cost": None if found is None else found[0]}

    def _local_path(self, payload: dict) -> dict:
        """Algorithm 2's request: this camera's part of the final path, between two of its nodes."""
        c = self.child
        found = self._path(self.node(payload["from"]), self.node(payload["to"]))
        if found is None:
            raise PlanningError(f"camera {c.camera_id} cannot connect {payload['from']} to {payload['to']}")
        cost, nodes = found
        return {"cost": cost, **self._describe(nodes)}

    def _greedy_step(self, payload: dict) -> dict:
        """Section 3.5.1 at this camera: reach the goal if it is here, else hand over to the
        neighbour whose centre is nearest the goal camera's centre (ties by id), through the
        cheapest transition point it can reach that does not lead back into covered ground.

        `visited` lists cameras already covered, `visited_entries` [camera, key] entries covered
        in cameras that walls split; `component` in the reply is as for `crossing`.
        """
        c = self.child
        source = self.node(payload["entry"])
        goal_camera = int(payload["goal_camera"])
        component = self._component(source)
        if payload.get("goal") is not None:
            found = self._path(source, self.node(payload["goal"]))
            if found is not None:
                return {"arrived": True, "next": None, "component": component, "cost": found[0],
                        **self._describe(found[1])}
        visited = set(payload.get("visited", []))
        entries = {(int(cam), key) for cam, key in payload.get("visited_entries", [])}
        candidates = sorted((self.parent.centre_distance(n, goal_camera), n)
                            for n in self.parent.neighbours[c.camera_id] if n not in visited)
        targets = {t for _, n in candidates for t in c.tps_toward(n)}
        dist, pred = self._tree(source, targets)
        for _, n in candidates:
            reached = [(dist[t], t) for t in c.tps_toward(n)
                       if t in dist and t != source and (n, c.tp_keys[t - c.n_waypoints]) not in entries]
            if reached:
                cost, t = min(reached)
                return {"arrived": False, "next": n, "tp": c.tp_keys[t - c.n_waypoints], "cost": cost,
                        "component": component, **self._describe(trace(pred, source, t))}
        return {"arrived": False, "next": None, "component": component}

    def _border(self, payload: dict) -> dict:
        """The cached variant's one answer: costs between all of this camera's transition points."""
        if self._border_table is None:
            c = self.child
            tps = list(range(c.n_waypoints, len(c.points)))
            rows = [[self._trees[t][0].get(u) for u in tps] for t in tps]
            self._border_table = {"camera": c.camera_id, "keys": list(c.tp_keys),
                                  "neighbours": list(c.tp_neighbours),
                                  "points": [c.points[t].tolist() for t in tps], "costs": rows}
        return self._border_table


def agents(cameras: list[CameraGraph], parent: ParentGraph) -> dict[int, CameraAgent]:
    """One agent per camera, each built from its own CameraGraph only."""
    return {cam.id: CameraAgent.from_camera(cam, parent) for cam in cameras}

