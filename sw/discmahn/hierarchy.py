"""The hierarchical graph of section 3.4: the parent graph P of cameras and each camera's child graph.

A child graph is one camera's waypoint graph plus its transition points as extra nodes, each joined
to the waypoints that see it; two neighbours' transition points with the same key are the two ends
of a zero-cost inter-region edge. A camera needs only its own child graph and P, so the same objects
serve one camera per process; `flat_graph` joins every child for the centralised optimum only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from discmahn.errors import InputError
from discmahn.waypoints import CameraGraph

Adjacency = list[list[tuple[int, float]]]


@dataclass(frozen=True)
class ParentGraph:
    """P: cameras as nodes, an edge between neighbours; every camera holds a copy.

    The subview rectangles are part of P so that any camera can tell which camera sees a point
    and how far apart two cameras are (the greedy rule and D-A*'s heuristic need no requests).
    """

    subviews: dict[int, tuple[int, int, int, int]]
    neighbours: dict[int, tuple[int, ...]]

    def restricted(self, alive: set[int]) -> "ParentGraph":
        """P with only the cameras in `alive` (the others are down, so impassable)."""
        return ParentGraph({c: r for c, r in self.subviews.items() if c in alive},
                           {c: tuple(n for n in ns if n in alive) for c, ns in self.neighbours.items() if c in alive})

    def centre(self, camera_id: int) -> tuple[float, float]:
        x0, y0, w, h = self.subviews[camera_id]
        return (x0 + (w - 1) / 2.0, y0 + (h - 1) / 2.0)

    def centre_distance(self, a: int, b: int) -> float:
        (ax, ay), (bx, by) = self.centre(a), self.centre(b)
        return math.hypot(ax - bx, ay - by)

    @cached_property
    def _boxes(self) -> tuple[np.ndarray, np.ndarray]:
        ids = np.array(sorted(self.subviews), dtype=np.int64)
        return ids, np.array([self.subviews[i] for i in ids], dtype=np.float64).reshape(-1, 4)

    def cameras_seeing(self, x: float, y: float) -> list[int]:
        """Cameras whose subview holds the point, nearest centre first (overlaps hold two or more)."""
        ids, b = self._boxes
        inside = (b[:, 0] - 0.5 <= x) & (x < b[:, 0] + b[:, 2] - 0.5) & (b[:, 1] - 0.5 <= y) & (y < b[:, 1] + b[:, 3] - 0.5)
        hits = [int(i) for i in ids[inside]]
        return sorted(hits, key=lambda cid: (math.hypot(self.centre(cid)[0] - x, self.centre(cid)[1] - y), cid))


@dataclass
class ChildGraph:
    """One camera's search graph: nodes 0..n_waypoints-1 are waypoints, the rest transition points."""

    camera_id: int
    subview: tuple[int, int, int, int]
    points: np.ndarray  # (n_waypoints + n_tps, 2) global pixels
    n_waypoints: int
    tp_keys: list[str]
    tp_neighbours: list[int]
    indptr: np.ndarray  # node u's arcs are heads[indptr[u]:indptr[u+1]], costs likewise (CSR)
    heads: np.ndarray
    costs: np.ndarray
    free: np.ndarray

    def __post_init__(self) -> None:
        self._tp_index = {key: i for i, key in enumerate(self.tp_keys)}
        self._toward: dict[int, list[int]] = {}
        for i, n in enumerate(self.tp_neighbours):
            self._toward.setdefault(n, []).append(self.n_waypoints + i)

    @cached_property
    def adjacency(self) -> Adjacency:
        """The arcs as lists of (neighbour, cost), for the searches written in Python (made on first use)."""
        arcs = list(zip(self.heads.tolist(), self.costs.tolist()))
        bounds = self.indptr.tolist()
        return [arcs[a:b] for a, b in zip(bounds, bounds[1:])]

    def tp_node(self, key: str) -> int:
        """Node index of the transition point `key` (KeyError when this camera has no such point)."""
        return self.n_waypoints + self._tp_index[key]

    def has_tp(self, key: str) -> bool:
        return key in self._tp_index

    def tps_toward(self, neighbour: int) -> list[int]:
        """Node indices of the transition points shared with `neighbour`."""
        return self._toward.get(neighbour, [])


def child_graph(camera: CameraGraph) -> ChildGraph:
    """The camera's waypoint graph with its transition points joined to the waypoints that see them.

    Node u's arcs are kept in the order of the joins that name u (edges first, then each
    transition point's attachments), as arrays (CSR) built without a Python loop over the edges:
    a planning agent is rebuilt with every change of its camera's map."""
    waypoints = np.asarray(camera.waypoints, dtype=np.float64).reshape(-1, 2)
    k = len(waypoints)
    tps = camera.transition_points
    points = np.vstack([waypoints, np.array([tp.point for tp in tps], dtype=np.float64).reshape(-1, 2)])
    edges = np.asarray(camera.edges, dtype=np.int64).reshape(-1, 2)
    bad = ~((edges >= 0) & (edges < k)).all(axis=1) | (edges[:, 0] == edges[:, 1])
    if bad.any():
        i, j = edges[np.argmax(bad)].tolist()
        raise InputError(f"camera {camera.id} has an edge ({i}, {j}) outside its {k} waypoints")
    attached = []
    for t, tp in enumerate(tps):
        if tp.neighbour not in camera.neighbours:
            raise InputError(f"camera {camera.id}: transition point {tp.key} faces {tp.neighbour}, not a neighbour")
        for w in tp.attached:
            if not 0 <= w < k:
                raise InputError(f"camera {camera.id}: transition point {tp.key} attached to missing waypoint {w}")
            attached.append((k + t, int(w)))
    joins = np.vstack([edges, np.array(attached, dtype=np.int64).reshape(-1, 2)])
    costs = np.hypot(*(points[joins[:, 0]] - points[joins[:, 1]]).T)
    tail = joins.ravel()  # join n gives the arcs i->j (at 2n) and j->i (at 2n + 1)
    order = np.argsort(tail, kind="stable")
    indptr = np.searchsorted(tail[order], np.arange(len(points) + 1)).astype(np.int64)
    return ChildGraph(camera.id, tuple(camera.subview), points, k, [tp.key for tp in tps],
                      [tp.neighbour for tp in tps], indptr, joins[:, ::-1].ravel()[order],
                      np.repeat(costs, 2)[order], camera.free)


def parent_graph(cameras: list[CameraGraph]) -> ParentGraph:
    """P from the cameras' subviews and neighbour lists; neighbour relations must be symmetric."""
    ids = {c.id for c in cameras}
    if len(ids) != len(cameras):
        raise InputError("camera ids are not unique")
    neighbours = {c.id: tuple(sorted(set(c.neighbours))) for c in cameras}
    for cid, ns in neighbours.items():
        for n in ns:
            if n not in ids:
                raise InputError(f"camera {cid} lists neighbour {n}, which does not exist")
            if cid not in neighbours[n]:
                raise InputError(f"camera {cid} lists {n} as a neighbour but not the other way round")
    return ParentGraph({c.id: tuple(int(v) for v in c.subview) for c in cameras}, neighbours)


@dataclass
class Hierarchy:
    """P and every child graph: the simulation's view of all cameras at once."""

    parent: ParentGraph
    children: dict[int, ChildGraph]


def build_hierarchy(cameras: list[CameraGraph]) -> Hierarchy:
    """P and the child graphs; every transition point must have its twin in the neighbour."""
    if not cameras:
        raise InputError("no cameras to build a hierarchy from")
    parent = parent_graph(cameras)
    children = {c.id: child_graph(c) for c in cameras}
    for child in children.values():
        for key, n in zip(child.tp_keys, child.tp_neighbours):
            if not children[n].has_tp(key):
                raise InputError(f"transition point {key} of camera {child.camera_id} is missing in camera {n}")
    return Hierarchy(parent, children)


@dataclass
class FlatGraph:
    """All child graphs joined by the zero-cost inter-region edges; node ids are offsets per camera."""

    points: np.ndarray
    adjacency: Adjacency
    offsets: dict[int, int]

    def node(self, camera_id: int, local: int) -> int:
        return self.offsets[camera_id] + local

    cameras: np.ndarray  # (N,) camera id of each flat node

    def owner(self, node: int) -> tuple[int, int]:
        """(camera id, local node index) of a flat node."""
        cid = int(self.cameras[node])
        return cid, node - self.offsets[cid]


def flat_graph(hierarchy: Hierarchy) -> FlatGraph:
    """The whole waypoint graph of all cameras, for the optimal reference path."""
    offsets: dict[int, int] = {}
    total = 0
    for cid in sorted(hierarchy.children):
        offsets[cid] = total
        total += len(hierarchy.children[cid].points)
    adjacency: Adjacency = []
    points = []
    for cid in sorted(hierarchy.children):
        child = hierarchy.children[cid]
        off = offsets[cid]
        points.append(child.points)
        adjacency.extend([[(off + j, w) for j, w in row] for row in child.adjacency])
    for cid, child in hierarchy.children.items():
        for key, n in zip(child.tp_keys, child.tp_neighbours):
            here = offsets[cid] + child.tp_node(key)
            there = offsets[n] + hierarchy.children[n].tp_node(key)
            adjacency[here].append((there, 0.0))
    owners = np.concatenate([np.full(len(hierarchy.children[cid].points), cid, dtype=np.int64)
                             for cid in sorted(hierarchy.children)])
    return FlatGraph(np.vstack(points), adjacency, offsets, owners)
