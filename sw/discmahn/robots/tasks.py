"""Where the robots start and what they are asked to do: seeded starts and pick-and-drop tasks.

The warehouse's management, not the cameras, knows its stations: picks are in the aisles (lattice
points with a robot's room to the shelves but no room to pass it), drops in the open areas (room
for two robots side by side). A new task never sends a robot where another robot is, or is
going: two robots never share a goal, and no goal is in conflict with another robot's.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from discmahn.config import RobotOptions, TrafficOptions
from discmahn.errors import InputError
from discmahn.layout import Layout
from discmahn.robots.body import Pose, dictionary_size
from discmahn.robots.roadmap import owners


def stations(free: np.ndarray, layout: Layout, robot: RobotOptions, traffic: TrafficOptions) -> tuple[np.ndarray, np.ndarray]:
    """(picks, drops): lattice points (global px) where a robot fits, in aisles and in open floor,
    inside some view and off the overlap strips (where only straight crossings are allowed)."""
    clear = cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    g = traffic.grid_px
    ys, xs = np.mgrid[g // 2 : free.shape[0] : g, g // 2 : free.shape[1] : g]
    c = clear[ys, xs]
    fit = robot.radius_px + traffic.node_margin_px + 1.0
    pts = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)
    c = c.ravel()
    ok = (c >= fit) & (owners(layout, pts) >= 0) & ~_in_strips(layout, pts)
    passing = 2 * robot.radius_px + traffic.conflict_margin_px + fit
    return pts[ok & (c < passing)], pts[ok & (c >= passing)]


def _in_strips(layout: Layout, pts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(pts), dtype=bool)
    for cam in layout.cameras:
        for nb in cam.neighbours:
            o = layout.overlap(cam.id, nb)
            if o is not None:
                x0, y0, w, h = o
                out |= (pts[:, 0] >= x0 - 12) & (pts[:, 0] < x0 + w + 12) & (pts[:, 1] >= y0 - 12) & (pts[:, 1] < y0 + h + 12)
    return out


def random_starts(points: np.ndarray, n: int, robot: RobotOptions, traffic: TrafficOptions, seed: int) -> dict[int, Pose]:
    """n robots (markers 0..n-1) on distinct points, no two in conflict, facing along +x."""
    if n > dictionary_size(robot.dictionary):
        raise InputError(f"{n} robots need more marker ids than {robot.dictionary} has")
    rng = np.random.default_rng(seed)
    apart = 2 * robot.radius_px + traffic.conflict_margin_px + traffic.grid_px
    chosen: list[np.ndarray] = []
    for i in rng.permutation(len(points)):
        p = points[i]
        if all(math.hypot(*(p - q)) >= apart for q in chosen):
            chosen.append(p)
            if len(chosen) == n:
                break
    if len(chosen) < n:
        raise InputError(f"the hall has room for only {len(chosen)} robots apart, not {n}")
    return {m: Pose(float(p[0]), float(p[1]), 0.0) for m, p in enumerate(chosen)}


def reachable(points: np.ndarray, roadmap) -> np.ndarray:
    """The points whose nearest roadmap node lies in the roadmap's largest piece (where the
    cameras see room to drive), so a task between two of them is never impossible."""
    pieces = np.array([roadmap.component(n) for n in range(len(roadmap))])
    main = np.bincount(pieces).argmax()
    keep = []
    for p in points:
        n = roadmap.nearest(float(p[0]), float(p[1]))
        keep.append(n is not None and pieces[n] == main)
    return points[np.array(keep, dtype=bool)] if len(points) else points


class Dispatcher:
    """Seeded random pick-and-drop tasks, handed out one at a time to idle robots."""

    def __init__(self, picks: np.ndarray, drops: np.ndarray, robot: RobotOptions, traffic: TrafficOptions,
                 seed: int) -> None:
        if not len(picks) or not len(drops):
            raise InputError("the hall has no room for pick or drop stations")
        self.picks, self.drops = picks, drops
        self.rng = np.random.default_rng(seed)
        self.apart = 2 * robot.radius_px + traffic.conflict_margin_px + traffic.grid_px
        self.count = 0

    def next(self, robot: int, taken: list[tuple[float, float]]) -> tuple[int, tuple[float, float], tuple[float, float]]:
        """(task id, pick, drop) for a robot, both away from the places in `taken` (where the
        others are or are going)."""
        pick = self._draw(self.picks, taken)
        drop = self._draw(self.drops, taken + [pick])
        self.count += 1
        return self.count - 1, pick, drop

    def _draw(self, points: np.ndarray, taken: list[tuple[float, float]]) -> tuple[float, float]:
        for _ in range(200):
            p = points[self.rng.integers(len(points))]
            if all(math.hypot(p[0] - x, p[1] - y) >= self.apart for x, y in taken):
                return float(p[0]), float(p[1])
        raise InputError("no station is free of the other robots: too many robots for the hall")
