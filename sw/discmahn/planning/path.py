"""A planned path in global pixels, built from the cameras' local segments, and its shortcutting."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from discmahn.lineofsight import segment_clear


@dataclass
class Path:
    """Start, the waypoints and transition points the search went through, and the goal.

    `cost` is the graph cost the planner found (snapping legs included); `transition` marks the
    transition points, which `waypoints` replaces by the cameras' waypoints on either side.
    """

    points: np.ndarray  # (N, 2) global pixels
    transition: np.ndarray  # (N,) bool
    cost: float
    cameras: list[int]
    requests: int = 0
    bytes: int = 0
    stats: dict = field(default_factory=dict)

    def waypoints(self, free: np.ndarray | None = None) -> np.ndarray:
        """The path as the AGV drives it: transition points dropped, as the paper does.

        With the occupancy map `free` given (the one the planners use, obstacles grown by the
        clearance), a transition point stays where the waypoints on its two sides cannot see each
        other, so the path never cuts through an obstacle; and the AGV drives on past the waypoint
        its start (goal) snapped to when it sees the point after (before) it, so a short query is
        not a detour through two snapped waypoints.
        """
        keep = [0]
        pts, tr = self.points, self.transition
        for i in range(1, len(pts) - 1):
            if tr[i] and (free is None or _clear(free, pts[keep[-1]], pts[i + 1])):
                continue
            keep.append(i)
        if len(pts) > 1:
            keep.append(len(pts) - 1)
        driven = pts[keep]
        if free is not None:
            for snapped in (1, -2):  # the start's snapped waypoint, then the goal's
                if len(driven) > 2 and _clear(free, driven[snapped - 1], driven[snapped + 1]):
                    driven = np.delete(driven, snapped % len(driven), axis=0)
        return driven

    def length(self, free: np.ndarray | None = None) -> float:
        return polyline_length(self.waypoints(free))


def polyline_length(points: np.ndarray) -> float:
    if len(points) < 2:
        return 0.0
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


def _clear(free: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    return bool(segment_clear(free, float(a[0]), float(a[1]), float(b[0]), float(b[1])))


def shortcut(points: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Line-of-sight shortcutting: from each kept point, jump to the farthest later point it sees.

    Consecutive points of a valid path see each other, so the result is never longer.
    """
    if len(points) < 3:
        return points.copy()
    keep = [0]
    i = 0
    n = len(points)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not _clear(free, points[i], points[j]):
            j -= 1
        keep.append(j)
        i = j
    return points[keep]


def assemble(start: tuple[float, float], goal: tuple[float, float], segments: list[dict],
             legs: tuple[float, float], cameras: list[int]) -> Path:
    """Join the local segments (each `{"points", "transition", "cost"}`) into one path.

    A transition point ending one segment and starting the next appears once; `legs` are the
    start and goal snapping distances, added to the segments' costs.
    """
    pts: list[list[float]] = [list(start)]
    tr: list[bool] = [False]
    cost = legs[0] + legs[1]
    for seg in segments:
        cost += seg["cost"]
        for p, t in zip(seg["points"], seg["transition"]):
            if math.isclose(p[0], pts[-1][0]) and math.isclose(p[1], pts[-1][1]):
                tr[-1] = tr[-1] and t
                continue
            pts.append(list(p))
            tr.append(bool(t))
    if not (math.isclose(goal[0], pts[-1][0]) and math.isclose(goal[1], pts[-1][1])) or len(pts) == 1:
        pts.append(list(goal))
        tr.append(False)
    return Path(np.array(pts, dtype=np.float64), np.array(tr, dtype=bool), cost, cameras)
