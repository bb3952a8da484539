"""Searches inside one waypoint graph, and snapping a start or goal to a waypoint it can see.

Edge costs are Euclidean, so the straight-line distance is an admissible, consistent heuristic;
every search settles each node at most once, so it ends on any graph.
"""
from __future__ import annotations

import math

import numpy as np

from discmahn.errors import ObstacleError, PlanningError
from discmahn.hierarchy import Adjacency, ChildGraph
from discmahn.lineofsight import segment_clear
from discmahn.search import best_first

# A camera holds its view with the obstacles grown by the clearance, so it cannot tell the two apart;
# either is the same in every camera's view, so no other camera is asked.
ON_OBSTACLE = "is on an obstacle or within the robot's clearance of one"


def astar(adjacency: Adjacency, points: np.ndarray, source: int, target: int) -> tuple[float, list[int]] | None:
    """Shortest node path from source to target, or None when target is unreachable."""
    tx, ty = points[target]
    pts = points.tolist()
    dist, pred, done = best_first(adjacency.__getitem__, source,
                                  lambda v, cost: cost + math.hypot(pts[v][0] - tx, pts[v][1] - ty),
                                  lambda u: u == target)
    if target not in done:
        return None
    return dist[target], trace(pred, source, target)


def trace(pred: dict[int, int] | np.ndarray, source: int, target: int) -> list[int]:
    """Node list source..target from a predecessor map (a dict, or an array indexed by node)."""
    path = [target]
    while path[-1] != source:
        path.append(int(pred[path[-1]]))
    path.reverse()
    return path


def snap(child: ChildGraph, x: float, y: float, what: str) -> tuple[int, float]:
    """The nearest waypoint of this camera that sees (x, y) in a straight line, and its distance.

    `what` ("start" or "goal") names the point in the error messages.
    """
    if child.n_waypoints == 0:
        raise PlanningError(f"camera {child.camera_id} has no waypoints, so it cannot place the {what}")
    x0, y0 = child.subview[:2]
    lx, ly = x - x0, y - y0
    ix, iy = int(round(lx)), int(round(ly))
    h, w = child.free.shape
    if not (0 <= ix < w and 0 <= iy < h):
        raise PlanningError(f"{what} ({x:g}, {y:g}) is outside camera {child.camera_id}'s view")
    if not child.free[iy, ix]:
        raise ObstacleError(f"{what} ({x:g}, {y:g}) {ON_OBSTACLE}")
    wps = child.points[: child.n_waypoints]
    d = np.hypot(wps[:, 0] - x, wps[:, 1] - y)
    for i in np.argsort(d, kind="stable"):
        if segment_clear(child.free, lx, ly, wps[i, 0] - x0, wps[i, 1] - y0):
            return int(i), float(d[i])
    raise PlanningError(f"no waypoint of camera {child.camera_id} sees the {what} ({x:g}, {y:g})")
