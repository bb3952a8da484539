"""Exact segment traversal against a brute-force closed-square intersection test."""
from __future__ import annotations

import numpy as np
import pytest

from discmahn.lineofsight import inflate_obstacles, segment_clear


def _touches(cx: int, cy: int, ax: float, ay: float, bx: float, by: float) -> bool:
    """Does the segment meet the closed square [cx-0.5, cx+0.5] x [cy-0.5, cy+0.5]?"""
    lo_x, hi_x, lo_y, hi_y = cx - 0.5, cx + 0.5, cy - 0.5, cy + 0.5
    if max(ax, bx) < lo_x or min(ax, bx) > hi_x or max(ay, by) < lo_y or min(ay, by) > hi_y:
        return False
    nx, ny = -(by - ay), bx - ax
    side = [nx * (px - ax) + ny * (py - ay) for px in (lo_x, hi_x) for py in (lo_y, hi_y)]
    return min(side) <= 0 <= max(side)


def brute_clear(free: np.ndarray, ax: float, ay: float, bx: float, by: float) -> bool:
    h, w = free.shape
    for cy in range(int(np.floor(min(ay, by))) - 1, int(np.ceil(max(ay, by))) + 2):
        for cx in range(int(np.floor(min(ax, bx))) - 1, int(np.ceil(max(ax, bx))) + 2):
            if _touches(cx, cy, ax, ay, bx, by) and not (0 <= cx < w and 0 <= cy < h and free[cy, cx]):
                return False
    return True


@pytest.mark.parametrize("grid_points", [False, True])
def test_matches_brute_force(grid_points):
    rng = np.random.default_rng(11)
    for _ in range(4000):
        free = rng.random((10, 10)) > 0.1
        if grid_points:  # on centres, edges and corners, where ties live
            pts = rng.integers(0, 10, 4) + rng.integers(0, 2, 4) * 0.5
        else:
            pts = rng.uniform(-0.4, 9.4, 4)
        assert segment_clear(free, *pts) == brute_clear(free, *pts), pts


def test_no_corner_cutting():
    free = np.ones((3, 3), dtype=bool)
    free[0, 1] = free[1, 0] = False  # diagonal squeeze between (0,0) and (1,1)
    free[0, 0] = True
    assert not segment_clear(free, 0.0, 0.0, 1.0, 1.0)
    assert segment_clear(free, 1.0, 1.0, 2.0, 2.0)


def test_outside_is_blocked():
    free = np.ones((4, 4), dtype=bool)
    assert not segment_clear(free, 1.0, 1.0, 5.0, 1.0)
    assert segment_clear(free, 0.0, 0.0, 3.0, 3.0)


def test_inflate_keeps_clearance():
    free = np.ones((21, 21), dtype=bool)
    free[10, 10] = False
    safe = inflate_obstacles(free, 3.0)
    assert not safe[10, 13] and safe[10, 14] and not safe[12, 12] and safe[13, 13]
    np.testing.assert_array_equal(inflate_obstacles(free, 0), free)


def test_inflate_is_the_exact_disc_for_any_radius():
    rng = np.random.default_rng(3)
    for radius in (0.5, 1.0, 2 ** 0.5, 2.5, 5 ** 0.5, 4.0, 7.9):
        free = rng.random((40, 50)) > 0.05
        ys, xs = np.nonzero(~free)
        yy, xx = np.mgrid[0:40, 0:50]
        near = np.zeros_like(free)
        for y, x in zip(ys, xs):  # brute force: an obstacle centre within the radius
            near |= (yy - y) ** 2 + (xx - x) ** 2 <= radius * radius
        np.testing.assert_array_equal(inflate_obstacles(free, radius), ~near)
    free = np.ones((30, 30), dtype=bool)
    free[3, 3] = False
    assert not inflate_obstacles(free, 1e12).any()  # a huge radius costs no memory
