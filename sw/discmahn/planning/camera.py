"""What a camera answers: the handlers behind `Link.request`, holding only its own child graph and P.

A node of a camera's graph is named in messages as `{"wp": index}` (one of its waypoints) or
`{"tp": key}` (one of its transition points), so names mean the same to both sides of a link.
Unreachable costs travel as null, never as infinity (which JSON does not have).
A camera keeps the shortest-path tree from each of its transition points once a request first
needs it (its graph does not change between queries; compiled, `trees.Csr`), so later requests
from that point are lookups; a tree from any other node is one compiled search. Building an agent
is therefore cheap, which is what a map that changes needs: a camera whose graph changed gets a
new agent, and only the trees its next queries touch are searched.
"""
from __future__ import annotations

import numpy as np

from discmahn.errors import InputError, PlanningError
from discmahn.hierarchy import ChildGraph, ParentGraph, child_graph
from discmahn.planning.local import astar, snap, trace
from discmahn.planning.trees import Csr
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
        self._csr = Csr(child.indptr, child.heads, child.costs)
        self._tp_nodes = range(child.n_waypoints, len(child.points))
        self._kept: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # transition point -> (costs, preds)
        self._exits: dict[int, dict[int, list[list]]] = {}  # answers from a transition point, made once
        self._connected: bool | None = None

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

    def _tree(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Costs (inf: unreachable) and predecessors from `source`: kept for transition points,
        searched otherwise."""
        tree = self._kept.get(source)
        if tree is None:
            dist, pred = self._csr.trees([source])
            tree = dist[0], pred[0]
            if source in self._tp_nodes:
                self._kept[source] = tree
        return tree

    def _path(self, a: int, b: int) -> tuple[float, list[int]] | None:
        """Cheapest node path a..b, from a transition point's tree when either end is one."""
        for src, dst, flip in ((a, b, False), (b, a, True)):
            if src in self._tp_nodes:
                dist, pred = self._tree(src)
                if dist[dst] == np.inf:
                    return None
                nodes = trace(pred, src, dst)
                return float(dist[dst]), nodes[::-1] if flip else nodes
        return astar(self.child.adjacency, self.child.points, a, b)

    def _tp_costs(self, source: int) -> list[float | None]:
        """Cost from `source` to each transition point (None: unreachable), in tp_keys order."""
        dist, _ = self._tree(source)
        return [None if d == np.inf else d for d in dist[self.child.n_waypoints:].tolist()]

    def _exit_table(self, source: int) -> dict[int, list[list]]:
        """Per neighbour, `[neighbour, key, cost, x, y]` for each of its points `source` reaches."""
        c = self.child
        costs = self._tp_costs(source)
        return {n: [[n, c.tp_keys[t - c.n_waypoints], costs[t - c.n_waypoints], *self._xy[t]]
                    for t in c.tps_toward(n) if costs[t - c.n_waypoints] is not None and t != source]
                for n in set(c.tp_neighbours)}

    def _component(self, source: int) -> list[str] | None:
        """Keys of the transition points `source` reaches, or None when they all hang together."""
        if self._connected is None:  # do all transition points hang together? (the first one's tree says)
            self._connected = not self._tp_nodes or None not in self._tp_costs(self._tp_nodes[0])
        if self._connected:
            return None
        return [key for key, cost in zip(self.child.tp_keys, self._tp_costs(source)) if cost is not None]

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
            if source in self._tp_nodes:
                self._exits[source] = table
        exits = [e for n in payload.get("toward", []) for e in table.get(int(n), ())]
        return {"exits": exits, "component": self._component(source)}

    def _point_costs(self, payload: dict) -> dict:
        """Costs between one node (the start or the goal) and every transition point of this camera."""
        return {"keys": list(self.child.tp_keys), "costs": self._tp_costs(self.node(payload["source"]))}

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
        dist, pred = self._tree(source)
        for _, n in candidates:
            reached = [(float(dist[t]), t) for t in c.tps_toward(n)
                       if dist[t] < np.inf and t != source and (n, c.tp_keys[t - c.n_waypoints]) not in entries]
            if reached:
                cost, t = min(reached)
                return {"arrived": False, "next": n, "tp": c.tp_keys[t - c.n_waypoints], "cost": cost,
                        "component": component, **self._describe(trace(pred, source, t))}
        return {"arrived": False, "next": None, "component": component}

    def _border(self, payload: dict) -> dict:
        """The cached variant's one answer: costs between all of this camera's transition points."""
        if self._border_table is None:
            c = self.child
            tps = self._tp_nodes
            rows = [self._tp_costs(t) for t in tps]  # every tree, searched now if not yet
            self._border_table = {"camera": c.camera_id, "keys": list(c.tp_keys),
                                  "neighbours": list(c.tp_neighbours),
                                  "points": [c.points[t].tolist() for t in tps], "costs": rows}
        return self._border_table


def agents(cameras: list[CameraGraph], parent: ParentGraph) -> dict[int, CameraAgent]:
    """One agent per camera, each built from its own CameraGraph only."""
    return {cam.id: CameraAgent.from_camera(cam, parent) for cam in cameras}

