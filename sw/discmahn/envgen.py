"""The built-in test environment: a warehouse seen by a rows x cols grid of overhead cameras.

The paper evaluates on a simulated warehouse covered by overlapping 640x480 camera views. This
module draws such a warehouse as a free mask in global pixels: an outer wall, long shelf rows
separated by aisles, cross aisles that run through every camera column, and a loading area with
pallets and, where it fits, an office. Sizes are in full-resolution pixels and chosen so that a
25% downsample still has obstacles several pixels thick and aisles at least 10 pixels wide.

Two properties hold by construction and are what the rest of the pipeline relies on: the free
space is one 4-connected component, and free space crosses every border between neighbouring
views (horizontal aisles cross the vertical borders, cross aisles the horizontal ones), so
cameras always have gateways to each other.
"""
from __future__ import annotations

import cv2
import numpy as np

from discmahn.config import CameraGrid
from discmahn.errors import InputError

WALL_PX = 8  # outer wall thickness; the border pixels are always occupied
MIN_AISLE_PX = 40  # narrowest aisle drawn (10 px at 25%)
MIN_OBSTACLE_PX = 24  # shortest shelf segment or pallet side kept
SHELF_DEPTHS = (24, 32, 40)  # single- and double-deep racks
MIN_VIEW = (160, 120)
_GRID = CameraGrid()  # the paper's 3x3 grid of 640x480 views, 20 px overlaps


def builtin_size(
    rows: int = _GRID.rows, cols: int = _GRID.cols, view: tuple[int, int] = _GRID.view, overlap: int = _GRID.overlap
) -> tuple[int, int]:
    """Global (width, height) of a rows x cols camera grid whose neighbours overlap by `overlap`."""
    _check_grid(rows, cols, view, overlap)
    w, h = view
    return cols * w - (cols - 1) * overlap, rows * h - (rows - 1) * overlap


def warehouse(
    rows: int = _GRID.rows,
    cols: int = _GRID.cols,
    view: tuple[int, int] = _GRID.view,
    overlap: int = _GRID.overlap,
    seed: int = 0,
) -> np.ndarray:
    """Free mask (height, width) of a seeded warehouse covering a rows x cols camera grid."""
    width, height = builtin_size(rows, cols, view, overlap)
    rng = np.random.default_rng(seed)
    free = np.ones((height, width), dtype=bool)
    _draw_walls(free)
    loading_top = height - WALL_PX - _loading_depth(height, rng)
    cross = _cross_aisles(cols, view, overlap, rng)
    side = int(rng.integers(MIN_AISLE_PX, 57))
    _draw_shelf_rows(free, WALL_PX + side, width - WALL_PX - side, loading_top, cross, rng)
    _draw_loading_area(free, loading_top, cross, rng)
    return _keep_largest_free_component(free)


def _check_grid(rows: int, cols: int, view: tuple[int, int], overlap: int) -> None:
    if not (isinstance(rows, int) and isinstance(cols, int)) or rows < 1 or cols < 1:
        raise InputError(f"camera grid must be at least 1x1, got rows={rows} cols={cols}")
    if len(view) != 2 or view[0] < MIN_VIEW[0] or view[1] < MIN_VIEW[1]:
        raise InputError(f"view must be at least {MIN_VIEW[0]}x{MIN_VIEW[1]} pixels, got {view}")
    if overlap < 0 or 4 * overlap > min(view):
        raise InputError(f"overlap must be between 0 and a quarter of the view, got {overlap}")


def _draw_walls(free: np.ndarray) -> None:
    free[:WALL_PX, :] = False
    free[-WALL_PX:, :] = False
    free[:, :WALL_PX] = False
    free[:, -WALL_PX:] = False


def _loading_depth(height: int, rng: np.random.Generator) -> int:
    """Depth of the loading area along the bottom wall: about a sixth of the hall."""
    base = int(np.clip(height // 6, 64, 200))
    return base + int(rng.integers(0, 17))


def _cross_aisles(
    cols: int, view: tuple[int, int], overlap: int, rng: np.random.Generator
) -> list[tuple[int, int]]:
    """One cross aisle (x0, x1) inside each camera column, away from the overlaps.

    A cross aisle runs from the top aisle to the loading area, so it crosses every horizontal
    border between two camera rows inside that camera column.
    """
    w = view[0]
    aisles = []
    for j in range(cols):
        lo, hi = j * (w - overlap) + overlap, j * (w - overlap) + w - overlap
        aisle_w = int(rng.integers(44, 73))
        aisle_w = min(aisle_w, hi - lo)
        x0 = int(rng.integers(lo, hi - aisle_w + 1))
        aisles.append((x0, x0 + aisle_w))
    return aisles


def _draw_shelf_rows(
    free: np.ndarray,
    x_start: int,
    x_end: int,
    y_limit: int,
    cross: list[tuple[int, int]],
    rng: np.random.Generator,
) -> None:
    """Horizontal shelf rows from below the top aisle down to the aisle above the loading area."""
    y = WALL_PX + int(rng.integers(MIN_AISLE_PX, 57))
    while True:
        depth = int(rng.choice(SHELF_DEPTHS))
        if y + depth + MIN_AISLE_PX > y_limit:
            return
        gaps = list(cross)
        if rng.random() < 0.4:
            gap_w = int(rng.integers(32, 49))
            gx = int(rng.integers(x_start, max(x_start + 1, x_end - gap_w)))
            gaps.append((gx, gx + gap_w))
        for x0, x1 in _segments(x_start, x_end, gaps):
            free[y : y + depth, x0:x1] = False
        y += depth + int(rng.integers(MIN_AISLE_PX, 65))


def _segments(x_start: int, x_end: int, gaps: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """[x_start, x_end) minus the gaps, dropping pieces too short to be a shelf."""
    pieces = []
    x = x_start
    for g0, g1 in sorted(gaps):
        if g0 > x:
            pieces.append((x, min(g0, x_end)))
        x = max(x, g1)
    if x < x_end:
        pieces.append((x, x_end))
    return [(a, b) for a, b in pieces if b - a >= MIN_OBSTACLE_PX]


def _draw_loading_area(
    free: np.ndarray, top: int, cross: list[tuple[int, int]], rng: np.random.Generator
) -> None:
    """An office block in one corner and pallets staged in rows, clear of the cross aisles."""
    height, width = free.shape
    depth = height - WALL_PX - top
    keep_clear = [(x0 - MIN_AISLE_PX, x1 + MIN_AISLE_PX) for x0, x1 in cross]
    office_w, office_h = int(rng.integers(96, 161)), depth // 2
    office_x = WALL_PX if rng.random() < 0.5 else width - WALL_PX - office_w
    if office_h >= MIN_OBSTACLE_PX and _clear_of(office_x, office_x + office_w, keep_clear):
        free[height - WALL_PX - office_h : height - WALL_PX, office_x : office_x + office_w] = False
        keep_clear.append((office_x - MIN_AISLE_PX, office_x + office_w + MIN_AISLE_PX))
    side = MIN_OBSTACLE_PX + 8
    y0 = top + MIN_AISLE_PX
    if y0 + side + MIN_AISLE_PX > height - WALL_PX:
        return
    x = WALL_PX + MIN_AISLE_PX
    while x + side + MIN_AISLE_PX <= width - WALL_PX:
        if rng.random() < 0.5 and _clear_of(x, x + side, keep_clear):
            free[y0 : y0 + side, x : x + side] = False
        x += side + MIN_AISLE_PX + int(rng.integers(0, 25))


def _clear_of(x0: int, x1: int, spans: list[tuple[int, int]]) -> bool:
    return all(x1 <= a or x0 >= b for a, b in spans)


def _keep_largest_free_component(free: np.ndarray) -> np.ndarray:
    """Fill any free pocket cut off from the main floor, so the map is one navigable region."""
    n, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    if n <= 2:
        return free
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    return labels == int(np.argmax(counts))
