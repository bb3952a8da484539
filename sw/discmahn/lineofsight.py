"""Exact segment-versus-grid tests: which pixels a straight segment passes through.

Pixel (x, y) is the closed unit square centred on integer coordinates (x, y); points are in
the same pixel coordinates (column x, row y). A segment is clear when every pixel whose
square it touches is free. A segment through a pixel corner touches all pixels at that
corner, so diagonal squeezes between two occupied pixels are never clear (no corner cutting).
"""
from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit


@njit(cache=True)
def segment_clear(free: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> bool:
    """True when the segment (x0, y0)-(x1, y1) touches only free pixels of `free` (rows, cols).

    Walks the cells the segment crosses (Amanatides-Woo), adding the cells it only touches:
    both sides of a grid line it runs along, all four cells of a corner it passes through.
    Pixels outside the array count as occupied.
    """
    h, w = free.shape
    # shift so that pixel (i, j) covers [i, i+1] x [j, j+1]
    ax, ay, bx, by = x0 + 0.5, y0 + 0.5, x1 + 0.5, y1 + 0.5
    if not _cells_free(free, ax, ay, h, w) or not _cells_free(free, bx, by, h, w):
        return False
    dx, dy = bx - ax, by - ay
    if dx == 0.0 and dy == 0.0:
        return True
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    # the cell the segment enters first: moving toward -x from a boundary means the lower cell
    cx = int(math.floor(ax)) if (dx >= 0 or ax != math.floor(ax)) else int(ax) - 1
    cy = int(math.floor(ay)) if (dy >= 0 or ay != math.floor(ay)) else int(ay) - 1
    # crossing times are recomputed from the exact boundary each step (never accumulated),
    # so a segment through a corner sees tx == ty exactly
    nbx = float(cx + 1 if sx > 0 else cx)
    nby = float(cy + 1 if sy > 0 else cy)
    # a segment lying on a grid line touches the cells on both sides of it all along
    on_row_line = dy == 0.0 and ay == math.floor(ay)
    on_col_line = dx == 0.0 and ax == math.floor(ax)
    steps = int(abs(bx - ax)) + int(abs(by - ay)) + 4
    for _ in range(steps):
        if not _free_at(free, cx, cy, h, w):
            return False
        if on_row_line and not _free_at(free, cx, cy - 1, h, w):
            return False
        if on_col_line and not _free_at(free, cx - 1, cy, h, w):
            return False
        tmx = (nbx - ax) / dx if dx != 0.0 else math.inf
        tmy = (nby - ay) / dy if dy != 0.0 else math.inf
        if min(tmx, tmy) >= 1.0:
            return True
        if tmx == tmy:
            # through a corner: the two side cells are touched as well
            if not _free_at(free, cx + sx, cy, h, w) or not _free_at(free, cx, cy + sy, h, w):
                return False
            cx += sx
            cy += sy
            nbx += sx
            nby += sy
        elif tmx < tmy:
            cx += sx
            nbx += sx
        else:
            cy += sy
            nby += sy
    return True


@njit(cache=True)
def _free_at(free: np.ndarray, cx: int, cy: int, h: int, w: int) -> bool:
    if cx < 0 or cy < 0 or cx >= w or cy >= h:
        return False
    return free[cy, cx]


@njit(cache=True)
def _cells_free(free: np.ndarray, px: float, py: float, h: int, w: int) -> bool:
    """All cells touched by a point: one, two (on an edge) or four (on a corner)."""
    fx, fy = math.floor(px), math.floor(py)
    xs0 = int(fx) - 1 if px == fx else int(fx)
    ys0 = int(fy) - 1 if py == fy else int(fy)
    for cy in range(ys0, int(fy) + 1):
        for cx in range(xs0, int(fx) + 1):
            if not _free_at(free, cx, cy, h, w):
                return False
    return True


def inflate_obstacles(free: np.ndarray, radius_px: float) -> np.ndarray:
    """Free mask shrunk by a disc of `radius_px`, so a point robot on it keeps that clearance:
    a pixel stays free when no occupied pixel's centre lies within `radius_px` of its centre.

    From the exact Euclidean distance transform, its squared distances (integers) rounded and
    compared with the squared radius, so the disc is exact; time and memory do not grow with the
    radius, so any clearance costs one pass.
    """
    if radius_px <= 0 or free.all():
        return free.copy()
    return obstacle_distance_sq(free) > radius_px * radius_px


def obstacle_distance_sq(free: np.ndarray) -> np.ndarray:
    """Per pixel, the squared distance from its centre to the nearest occupied pixel's centre
    (an integer, exact; 0 on an obstacle): a pixel keeps a robot of radius r when it exceeds r^2."""
    dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.rint(dist.astype(np.float64) ** 2)
