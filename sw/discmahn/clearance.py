"""The robot's clearance as part of the map: every camera's view once obstacles grow by it.

The gateways, the GNG samples, the waypoint graph and every planner work on these grown views, so
no part of a path comes closer to an obstacle than the robot's radius.
"""
from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit

from discmahn.errors import InputError
from discmahn.layout import Layout
from discmahn.lineofsight import inflate_obstacles, obstacle_distance_sq


def grown_views(views: dict[int, np.ndarray], layout: Layout, composed: np.ndarray,
                clearance: float) -> dict[int, np.ndarray]:
    """Each camera's free mask once obstacles grow by the clearance.

    A camera grows its own view's obstacles and those its neighbours see (`composed`, the global
    map) within `clearance` beyond its edges, so a robot near a view's edge keeps its distance from
    a shelf only the neighbour sees; inside the view only its own occupancy counts.
    """
    if clearance <= 0:
        return {cam.id: views[cam.id].copy() for cam in layout.cameras}
    r = int(math.ceil(clearance))
    out = {}
    for cam in layout.cameras:
        x0, y0, w, h = cam.rect
        ex, ey = max(0, x0 - r), max(0, y0 - r)
        around = composed[ey : y0 + h + r, ex : x0 + w + r].copy()
        around[y0 - ey : y0 - ey + h, x0 - ex : x0 - ex + w] = views[cam.id]
        grown = inflate_obstacles(around, clearance)
        out[cam.id] = grown[y0 - ey : y0 - ey + h, x0 - ex : x0 - ex + w].copy()
    return out


def check_room(grown: dict[int, np.ndarray], min_pixels: int, clearance: float) -> None:
    """Refuse a map where the robot fits nowhere: no free area of `min_pixels` in any grown view."""
    for safe in grown.values():
        sizes = cv2.connectedComponentsWithStats(safe.astype(np.uint8), connectivity=4)[2][1:, cv2.CC_STAT_AREA]
        if (sizes >= min_pixels).any():
            return
    robot = f" once obstacles grow by the {clearance:g} px clearance" if clearance > 0 else ""
    raise InputError(f"no free area of {min_pixels} px or more is left{robot}: the free space is all narrower "
                     "than the robot")


def corridor_half_widths(free: np.ndarray, pairs: list[tuple[tuple[int, int], tuple[int, int]]]) -> np.ndarray:
    """Per (start, goal) pixel pair (x, y), the half-width of the narrowest corridor the widest way
    between them passes through: the largest d such that 4-connected pixels, each at least d from
    every obstacle (centre to nearest occupied centre), join start and goal. 0 without a way.

    Why the widest way and not the optimal path's own pixels: an optimal path hugs the corners it
    turns round, so the distance along it says nothing about the corridor; the widest way's
    narrowest point is what a robot must fit through. Found for all pairs at once by adding the
    pixels from the most open down and joining neighbours (union-find): a pair's width is the
    level at which its ends first meet.
    """
    d2 = obstacle_distance_sq(free).astype(np.int64)
    ends = np.array([(sy * free.shape[1] + sx, gy * free.shape[1] + gx) for (sx, sy), (gx, gy) in pairs],
                    dtype=np.int64).reshape(-1, 2)
    order = np.argsort(-d2.ravel(), kind="stable")
    return np.sqrt(_meeting_levels(d2.ravel(), free.shape[1], order, ends))


def corridor_clearance(free: np.ndarray, pairs: list[tuple[tuple[int, int], tuple[int, int]]]) -> float:
    """The clearance of half the narrowest corridor the pairs use: the largest robot radius, to
    half a pixel, that keeps every pair that has a way joined (a corridor w pixels wide leaves
    (w - 1) / 2 px on either side of its middle pixel, and its half-width is (w + 1) / 2)."""
    widths = corridor_half_widths(free, pairs)
    widths = widths[widths > 0]
    if len(widths) == 0:
        raise InputError("no start and goal of the queries are joined by free space: no corridor to measure")
    return max(0.0, float(widths.min()) - 0.5)


@njit(cache=True)
def _meeting_levels(d2: np.ndarray, width: int, order: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Squared distance level at which each pair's two pixels first share a component as pixels
    are added in `order` (most open first), 0 for pairs never joined."""
    n = len(d2)
    parent = np.full(n, -1, dtype=np.int64)  # -1: not added yet
    level = np.zeros(len(ends), dtype=np.int64)
    open_pairs = np.ones(len(ends), dtype=np.bool_)
    i = 0
    while i < n and d2[order[i]] > 0:
        current = d2[order[i]]
        while i < n and d2[order[i]] == current:
            p = order[i]
            parent[p] = p
            y, x = p // width, p % width
            for q in (p - width if y > 0 else -1, p + width if p + width < n else -1,
                      p - 1 if x > 0 else -1, p + 1 if x + 1 < width else -1):
                if q >= 0 and parent[q] >= 0:
                    a, b = _root(parent, p), _root(parent, q)
                    if a != b:
                        parent[b] = a
            i += 1
        for k in range(len(ends)):
            s, g = ends[k, 0], ends[k, 1]
            if open_pairs[k] and parent[s] >= 0 and parent[g] >= 0 and _root(parent, s) == _root(parent, g):
                level[k] = current
                open_pairs[k] = False
    return level.astype(np.float64)


@njit(cache=True)
def _root(parent: np.ndarray, p: int) -> int:
    while parent[p] != p:
        parent[p] = parent[parent[p]]
        p = parent[p]
    return p
