"""Synthetic camera graphs: section 4.2's simulated hierarchies, and lattice graphs of a real map.

`synthetic_cameras` builds the paper's simulation: a square grid of parents (cameras), each with
random children; `lattice_cameras` is a deterministic stand-in for GNG on an occupancy map.

The paper gives the grid sizes, 15 to 20 children per parent and the edge probabilities; the rest is
our choice, stated here:
- Parent (r, c) has id r * grid + c and the subview [c * cell, r * cell, cell + overlap, cell + overlap],
  so 4-neighbours overlap in a strip `overlap` pixels wide. The map is all free.
- Children (waypoints) are uniform in the parent's core, the part of its view no neighbour sees.
- Each pair of children of one parent is joined with probability `connectivity`; the components
  left are then joined by their shortest possible edge, until the parent's graph is connected,
  so that every parent can be crossed (otherwise start-goal pairs would have no path).
- Each pair of 4-neighbour parents shares 1 to 3 transition points (uniform), placed uniformly
  in their overlap strip away from the corners; each is attached to the `attach` nearest
  children on each side.
"""
from __future__ import annotations

import cv2
import numpy as np
from networkx.utils import UnionFind

from discmahn.errors import InputError
from discmahn.lineofsight import segment_clear
from discmahn.waypoints import CameraGraph, TransitionPoint


def synthetic_cameras(grid: int, connectivity: float, *, seed: int, children: tuple[int, int] = (15, 20),
                      cell_px: int = 100, overlap: int = 10, border_points: tuple[int, int] = (1, 3),
                      attach: int = 2) -> list[CameraGraph]:
    """The CameraGraphs of one simulated hierarchy (a grid x grid parent graph)."""
    if grid < 1 or not 0.0 <= connectivity <= 1.0 or not 0 < overlap < cell_px // 2:
        raise InputError(f"bad simulation parameters: grid {grid}, connectivity {connectivity}, overlap {overlap}")
    if children[0] < 1 or children[1] < children[0]:
        raise InputError(f"bad children range {children}")
    rng = np.random.default_rng(seed)
    size = cell_px + overlap
    cams: list[CameraGraph] = []
    for r in range(grid):
        for c in range(grid):
            x0, y0 = c * cell_px, r * cell_px
            k = int(rng.integers(children[0], children[1] + 1))
            lo = np.array([x0 + overlap, y0 + overlap], dtype=np.float64)
            wps = lo + rng.random((k, 2)) * (cell_px - overlap - 1)
            neighbours = [r2 * grid + c2 for r2, c2 in ((r - 1, c), (r, c - 1), (r, c + 1), (r + 1, c))
                          if 0 <= r2 < grid and 0 <= c2 < grid]
            cams.append(CameraGraph(r * grid + c, (x0, y0, size, size), neighbours, wps,
                                    _child_edges(wps, connectivity, rng), [], np.ones((size, size), dtype=bool)))
    for cam in cams:
        for n in cam.neighbours:
            if n > cam.id:
                _share_points(cam, cams[n], cell_px, overlap, border_points, attach, rng)
    return cams


def _child_edges(points: np.ndarray, p: float, rng: np.random.Generator) -> np.ndarray:
    """Random pairs with probability p, then the shortest edges that join what is left over."""
    k = len(points)
    i, j = np.triu_indices(k, 1)
    chosen = rng.random(len(i)) < p
    edges = [(int(a), int(b)) for a, b in zip(i[chosen], j[chosen])]
    pieces = UnionFind(range(k))
    for a, b in edges:
        pieces.union(a, b)
    lengths = np.hypot(*(points[i] - points[j]).T)
    for e in np.argsort(lengths, kind="stable"):  # Kruskal: the shortest edge that joins two pieces
        a, b = int(i[e]), int(j[e])
        if pieces[a] != pieces[b]:
            pieces.union(a, b)
            edges.append((a, b))
    return np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)


def _share_points(a: CameraGraph, b: CameraGraph, cell: int, overlap: int, count: tuple[int, int],
                  attach: int, rng: np.random.Generator) -> None:
    """Transition points in the overlap strip of a (left or top) and b (right or bottom)."""
    horizontal = b.id == a.id + 1
    ax, ay = a.subview[:2]
    for k in range(int(rng.integers(count[0], count[1] + 1))):
        across = rng.random() * (overlap - 1) + cell
        along = rng.random() * (cell - overlap - 1) + overlap
        point = (ax + across, ay + along) if horizontal else (ax + along, ay + across)
        key = f"{a.id}-{b.id}-{k}"
        for cam, other in ((a, b), (b, a)):
            d = np.hypot(cam.waypoints[:, 0] - point[0], cam.waypoints[:, 1] - point[1])
            near = [int(v) for v in np.argsort(d, kind="stable")[:attach]]
            cam.transition_points.append(TransitionPoint(key, other.id, point, near))


def random_queries(cameras: list[CameraGraph], n: int, *, seed: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """n start-goal pairs: a random child of one random parent to one of another parent."""
    if len(cameras) < 2:
        raise InputError("random queries need at least two cameras")
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(n):
        a, b = rng.choice(len(cameras), size=2, replace=False)
        pa = cameras[a].waypoints[rng.integers(len(cameras[a].waypoints))]
        pb = cameras[b].waypoints[rng.integers(len(cameras[b].waypoints))]
        pairs.append(((float(pa[0]), float(pa[1])), (float(pb[0]), float(pb[1]))))
    return pairs


def lattice_cameras(free: np.ndarray, rows: int, cols: int, *, overlap: int = 10,
                    spacing: int = 8) -> list[CameraGraph]:
    """CameraGraphs of a real occupancy map with lattice waypoints instead of GNG nodes.

    A deterministic stand-in for the mapping pipeline (for tests and quick checks): the map is
    split into rows x cols overlapping views; each view's waypoints are the free lattice points
    `spacing` pixels apart, joined to their 8 lattice neighbours when the segment is clear; each
    4-connected free region of an overlap strip gives one transition point (the free pixel nearest
    its centroid), attached to every waypoint of either camera that sees it.
    """
    h, w = free.shape
    if rows < 1 or cols < 1 or spacing < 1 or overlap < 1:
        raise InputError(f"bad lattice layout: {rows}x{cols}, overlap {overlap}, spacing {spacing}")
    xs, ys = _splits(w, cols, overlap), _splits(h, rows, overlap)
    cams = []
    for r, (y0, vh) in enumerate(ys):
        for c, (x0, vw) in enumerate(xs):
            sub = free[y0:y0 + vh, x0:x0 + vw]
            neighbours = [r2 * cols + c2 for r2, c2 in ((r - 1, c), (r, c - 1), (r, c + 1), (r + 1, c))
                          if 0 <= r2 < rows and 0 <= c2 < cols]
            wps, edges = _lattice(sub, spacing)
            cams.append(CameraGraph(r * cols + c, (x0, y0, vw, vh), neighbours, wps + [x0, y0], edges, [], sub.copy()))
    for a in cams:
        for n in a.neighbours:
            if n > a.id:
                _strip_points(free, a, cams[n])
    return cams


def _splits(size: int, parts: int, overlap: int) -> list[tuple[int, int]]:
    """(start, length) of `parts` views along one axis, neighbours overlapping by `overlap`."""
    if size < parts * (overlap + 1) + overlap:
        raise InputError(f"a map {size} pixels long cannot hold {parts} views overlapping by {overlap}")
    step = (size - overlap) / parts
    starts = [round(i * step) for i in range(parts + 1)]
    return [(starts[i], starts[i + 1] - starts[i] + overlap) for i in range(parts)]


def _lattice(sub: np.ndarray, spacing: int) -> tuple[np.ndarray, np.ndarray]:
    vh, vw = sub.shape
    grid = {(i, j): (x, y) for i, x in enumerate(range(spacing // 2, vw, spacing))
            for j, y in enumerate(range(spacing // 2, vh, spacing)) if sub[y, x]}
    index = {ij: k for k, ij in enumerate(grid)}
    edges = []
    for (i, j), k in index.items():
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            m = index.get((i + di, j + dj))
            if m is not None:
                (ax, ay), (bx, by) = grid[(i, j)], grid[(i + di, j + dj)]
                if segment_clear(sub, float(ax), float(ay), float(bx), float(by)):
                    edges.append((min(k, m), max(k, m)))
    wps = np.array(list(grid.values()), dtype=np.float64).reshape(-1, 2)
    return wps, np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)


def _strip_points(free: np.ndarray, a: CameraGraph, b: CameraGraph) -> None:
    ax, ay, aw, ah = a.subview
    bx, by, bw, bh = b.subview
    x0, y0 = max(ax, bx), max(ay, by)
    x1, y1 = min(ax + aw, bx + bw), min(ay + ah, by + bh)
    strip = free[y0:y1, x0:x1].astype(np.uint8)
    count, labels = cv2.connectedComponents(strip, connectivity=4)
    for k in range(1, count):
        yy, xx = np.nonzero(labels == k)
        i = int(np.argmin((xx - xx.mean()) ** 2 + (yy - yy.mean()) ** 2))
        point = (float(xx[i] + x0), float(yy[i] + y0))
        key = f"{a.id}-{b.id}-{k - 1}"
        for cam, other in ((a, b), (b, a)):
            cx, cy = cam.subview[:2]
            seen = [int(v) for v, (wx, wy) in enumerate(cam.waypoints)
                    if segment_clear(cam.free, point[0] - cx, point[1] - cy, wx - cx, wy - cy)]
            cam.transition_points.append(TransitionPoint(key, other.id, point, seen))
