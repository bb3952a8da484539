"""The lattice the robots' traffic is planned on: nodes every `grid_px` where a robot fits.

Inside the overlap strip between two views, the only moves are straight across it: a marker
turned 45 degrees is 23 px across, more than a 20 px overlap, and would be seen whole by neither
camera; crossing straight, it is seen whole by at least one of them all the way.

A node is a lattice point whose distance to the nearest obstacle of the cameras' occupancy is at
least the robot's radius plus `node_margin_px`; nodes join their 8 neighbours (a diagonal only
when both nodes beside it are nodes too, so no corner is cut) when the midpoint of the move keeps
the same clearance. Each node belongs to the camera that owns its point (`localise.Ownership`): that
camera holds the node's reservations.

Two nodes conflict when they are closer than two radii plus `conflict_margin_px`: two robots
standing on them could touch. A diagonal move occupies the two nodes beside it as well, so two
diagonal moves never cross. Two robots on non-conflicting nodes at both ends of a plan step, each
moving at most s px in it, stay at least sqrt(D^2 - s^2) apart in between (D the conflict
distance): in the hall, with the defaults, 33 px > 26 px, two bodies. On a coarse lattice (Moving
AI cells, D one cell) the reservations' one-step gap (`traffic`) keeps a robot from entering a
node a conflicting robot is leaving; the simulator's ground truth checks the bodies either way.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from discmahn.config import RobotOptions, TrafficOptions
from discmahn.layout import Layout
from discmahn.planning.trees import Csr

MOVES = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
STEP_COST = 100.0  # a plan step's cost in the search; moving adds its length in px, so time comes first


class Roadmap:
    """Lattice nodes (global px), their moves, owners and conflicts."""

    def __init__(self, free: np.ndarray, layout: Layout, robot: RobotOptions, traffic: TrafficOptions,
                 offset: float | None = None, straight_strips: bool = True) -> None:
        self.robot, self.traffic = robot, traffic
        g = traffic.grid_px
        o = g // 2 if offset is None else offset
        self.origin = float(o)
        h, w = free.shape
        clear = cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        self.clearance = clear
        need = robot.radius_px + traffic.node_margin_px
        xs, ys = np.arange(o, w, g), np.arange(o, h, g)
        self.shape = (len(ys), len(xs))
        ok = _sample(clear, xs[None, :].repeat(len(ys), 0), ys[:, None].repeat(len(xs), 1)) >= need
        self.index = np.full(self.shape, -1, dtype=np.int64)
        iy, ix = np.nonzero(ok)
        self.index[iy, ix] = np.arange(len(iy))
        self.cells = np.stack([ix, iy], axis=1)
        self.points = np.stack([xs[ix], ys[iy]], axis=1).astype(np.float64)
        self.strips = strips(layout) if straight_strips else []
        self.neighbours = self._moves(clear, need)
        self.owner = owners(layout, self.points)
        self.conflicts = self._conflicts()
        self._components = None
        self._csr = None

    def __len__(self) -> int:
        return len(self.points)

    def _moves(self, clear: np.ndarray, need: float) -> list[list[tuple[int, float, tuple[int, ...]]]]:
        """Per node: (neighbour, length px, extra nodes the move occupies) of each move."""
        g = self.traffic.grid_px
        out: list[list[tuple[int, float, tuple[int, ...]]]] = [[] for _ in range(len(self.points))]
        ny, nx = self.shape
        ix, iy = self.cells[:, 0], self.cells[:, 1]
        for dx, dy in MOVES:
            jx, jy = ix + dx, iy + dy
            inside = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
            to = np.full(len(ix), -1, dtype=np.int64)
            to[inside] = self.index[jy[inside], jx[inside]]
            ok = to >= 0
            a = np.full(len(ix), -1, dtype=np.int64)
            b = np.full(len(ix), -1, dtype=np.int64)
            if dx and dy:
                a[inside] = self.index[iy[inside], jx[inside]]
                b[inside] = self.index[jy[inside], ix[inside]]
                ok &= (a >= 0) & (b >= 0)
            mid = (self.points + self.points[np.maximum(to, 0)]) / 2.0
            ok &= _sample(clear, mid[:, 0], mid[:, 1]) >= need
            for (x0, y0, w, h), across in self.strips:
                if (dy if across == "x" else dx) == 0:
                    continue  # this move crosses the strip straight
                for pts in (self.points, self.points[np.maximum(to, 0)]):
                    ok &= ~((pts[:, 0] >= x0) & (pts[:, 0] < x0 + w) & (pts[:, 1] >= y0) & (pts[:, 1] < y0 + h))
            length = g * math.hypot(dx, dy)
            for n in np.nonzero(ok)[0]:
                out[n].append((int(to[n]), length, (int(a[n]), int(b[n])) if dx and dy else ()))
        return out

    def conflict_distance(self) -> float:
        return 2.0 * self.robot.radius_px + self.traffic.conflict_margin_px

    def _conflicts(self) -> list[np.ndarray]:
        """Per node: every node closer than the conflict distance (itself included)."""
        g = self.traffic.grid_px
        d = self.conflict_distance()
        k = int(math.ceil(d / g))
        offsets = [(dx, dy) for dx in range(-k, k + 1) for dy in range(-k, k + 1) if g * math.hypot(dx, dy) < d]
        ny, nx = self.shape
        ix, iy = self.cells[:, 0], self.cells[:, 1]
        columns = []
        for dx, dy in offsets:
            jx, jy = ix + dx, iy + dy
            inside = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
            col = np.full(len(ix), -1, dtype=np.int64)
            col[inside] = self.index[jy[inside], jx[inside]]
            columns.append(col)
        table = np.stack(columns, axis=1)
        return [row[row >= 0] for row in table]

    def nearest(self, x: float, y: float) -> int | None:
        """The node nearest (x, y) within one lattice step, None when there is none."""
        g = self.traffic.grid_px
        ix, iy = int(round((x - self.origin) / g)), int(round((y - self.origin) / g))
        best, best_d = None, g * math.sqrt(0.5) + 1e-6
        for jy in range(iy - 1, iy + 2):
            for jx in range(ix - 1, ix + 2):
                if 0 <= jy < self.shape[0] and 0 <= jx < self.shape[1] and self.index[jy, jx] >= 0:
                    n = int(self.index[jy, jx])
                    d = math.hypot(self.points[n][0] - x, self.points[n][1] - y)
                    if d <= best_d:
                        best, best_d = n, d
        return best

    def component(self, n: int) -> int:
        """Which connected piece of the roadmap node n lies in."""
        if self._components is None:
            labels = np.full(len(self.points), -1, dtype=np.int64)
            piece = 0
            for s in range(len(self.points)):
                if labels[s] >= 0:
                    continue
                labels[s] = piece
                stack = [s]
                while stack:
                    u = stack.pop()
                    for v, _, _ in self.neighbours[u]:
                        if labels[v] < 0:
                            labels[v] = piece
                            stack.append(v)
                piece += 1
            self._components = labels
        return int(self._components[n])

    def distances(self, goal: int, allowed: np.ndarray | None = None) -> np.ndarray:
        """Search cost from every node to `goal` (STEP_COST per move plus its px), inf where it
        cannot be reached; only through `allowed` nodes when given."""
        if self._csr is None:
            indptr = np.zeros(len(self.points) + 1, dtype=np.int64)
            indptr[1:] = np.cumsum([len(n) for n in self.neighbours])
            to = np.array([v for n in self.neighbours for v, _, _ in n], dtype=np.int64)
            cost = np.array([STEP_COST + length for n in self.neighbours for _, length, _ in n], dtype=np.float64)
            self._csr = Csr(indptr, to, cost)
        return self._csr.trees([goal], allowed)[0][0]

    def near_path(self, path: np.ndarray, width: float) -> np.ndarray:
        """Nodes within `width` px of a polyline (global px): the corridor round a route."""
        g = self.traffic.grid_px
        ny, nx = self.shape
        canvas = np.zeros((ny, nx), np.uint8)
        pts = np.rint((path - self.origin) / g * 16).astype(np.int32)
        cv2.polylines(canvas, [pts.reshape(-1, 1, 2)], False, 1, max(1, int(2 * width / g) + 1), cv2.LINE_8, shift=4)
        return canvas[self.cells[:, 1], self.cells[:, 0]].astype(bool)


def strips(layout: Layout) -> list[tuple[tuple[int, int, int, int], str]]:
    """The overlap strips between neighbouring views, each with the axis a robot crosses it along
    ("x" for a strip between views side by side)."""
    out = []
    for cam in layout.cameras:
        for nb in cam.neighbours:
            if nb < cam.id:
                continue
            o = layout.overlap(cam.id, nb)
            if o is not None:
                out.append((o, "x" if o[2] < o[3] else "y"))
    return out


def owners(layout: Layout, points: np.ndarray) -> np.ndarray:
    """`Ownership.owner` of many points at once (-1 outside every view)."""
    best = np.full(len(points), np.inf)
    out = np.full(len(points), -1, dtype=np.int64)
    for cam in layout.cameras:
        x0, y0, w, h = cam.rect
        x, y = points[:, 0], points[:, 1]
        inside = (x >= x0 - 0.5) & (x <= x0 + w - 0.5) & (y >= y0 - 0.5) & (y <= y0 + h - 0.5)
        d = (x - (x0 + w / 2.0)) ** 2 + (y - (y0 + h / 2.0)) ** 2
        take = inside & (d < best)
        best[take], out[take] = d[take], cam.id
    return out


def _sample(clear: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The clearance at (possibly fractional) points, nearest pixel."""
    h, w = clear.shape
    ix = np.clip(np.rint(xs).astype(np.int64), 0, w - 1)
    iy = np.clip(np.rint(ys).astype(np.int64), 0, h - 1)
    return clear[iy, ix]
