"""A camera's waypoint graph: GNG nodes pruned against occupancy, with its transition points.

Everything here is in global pixel coordinates (x = column, y = row, pixel centres on integers),
so graphs of neighbouring cameras can be drawn and joined without knowing the subviews.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import cv2
import networkx as nx
import numpy as np
from numba import njit

from discmahn.lineofsight import obstacle_distance_sq, segment_clear
from discmahn.search import best_first


@dataclass
class TransitionPoint:
    """A point two neighbouring cameras agreed on, at the centroid of one transition region.

    `key` names the point the same way in both cameras ("a-b-k" with a < b, k the region's
    index in the pair's canonical order), which is how the inter-region edges are found.
    `attached` lists the waypoints of this camera that see the point in a straight line.
    """

    key: str
    neighbour: int
    point: tuple[float, float]
    attached: list[int] = field(default_factory=list)


@dataclass
class CameraGraph:
    """What one camera knows of its own view: its pruned waypoint graph and transition points.

    `free` is the camera's own subview of the occupancy map (rows x cols, True = free), kept so
    that the camera can snap starts and goals to waypoints it can see.
    """

    id: int
    subview: tuple[int, int, int, int]  # x0, y0, width, height in global pixels
    neighbours: list[int]
    waypoints: np.ndarray  # (K, 2) float64, global pixels
    edges: np.ndarray  # (E, 2) int64, indices into waypoints, i < j
    transition_points: list[TransitionPoint]
    free: np.ndarray  # (height, width) bool

    def to_local(self, xy: np.ndarray) -> np.ndarray:
        """Global pixel coordinates to this camera's subview coordinates."""
        return np.asarray(xy, dtype=np.float64) - np.array(self.subview[:2], dtype=np.float64)

    def contains(self, x: float, y: float) -> bool:
        """True when the global point lies inside this camera's subview."""
        x0, y0, w, h = self.subview
        return x0 - 0.5 <= x < x0 + w - 0.5 and y0 - 0.5 <= y < y0 + h - 0.5


def point_free(free: np.ndarray, x: float, y: float) -> bool:
    """True when every pixel the point touches is free (local coordinates)."""
    return bool(segment_clear(free, x, y, x, y))


def prune(nodes: np.ndarray, edges: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop nodes on occupied pixels and edges whose segment touches one (local coordinates).

    Exact: segments are walked cell by cell (lineofsight.segment_clear), never sampled.
    Returns the kept nodes and their edges re-indexed.
    """
    nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    keep, clear = _clear_parts(np.ascontiguousarray(free, dtype=np.bool_), np.ascontiguousarray(nodes),
                               np.ascontiguousarray(edges))
    kept = (np.cumsum(keep) - 1)[edges[clear]].reshape(-1, 2)
    return nodes[keep], kept[np.lexsort((kept[:, 1], kept[:, 0]))]


@njit(cache=True)
def _clear_parts(free: np.ndarray, nodes: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which nodes are free points, and which edges join two of them along a clear segment
    (compiled: one call per node and edge from Python cost more than the walks)."""
    keep = np.empty(len(nodes), dtype=np.bool_)
    for i in range(len(nodes)):
        keep[i] = segment_clear(free, nodes[i, 0], nodes[i, 1], nodes[i, 0], nodes[i, 1])
    clear = np.empty(len(edges), dtype=np.bool_)
    for e in range(len(edges)):
        i, j = edges[e, 0], edges[e, 1]
        clear[e] = keep[i] and keep[j] and segment_clear(free, nodes[i, 0], nodes[i, 1], nodes[j, 0], nodes[j, 1])
    return keep, clear


JOIN_STRETCH = 1.2  # a grid path becomes edges when the graph's way round is this much longer


def join_pieces(nodes: np.ndarray, edges: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Join every graph piece inside one 4-connected free area of `free` into one, and close the
    detours pruning left (local coordinates).

    The nodes grow together over the free pixels: a breadth-first search from every node's pixel
    at once tells each free pixel which node reaches it first, and along which path
    (`_grow_from_nodes`). Two nodes whose pixels touch (4-adjacent pixels, or one node's pixel
    claimed by another) are neighbours in free space, at the grid distance between them through
    the touching pixels. Cheapest first, such a pair becomes the grid path between them, pulled
    tight into straight segments (`_pull`, its turns new waypoints, every new edge checked by the
    exact cell walk) when the graph's own way from one to the other is more than `JOIN_STRETCH`
    times that distance, or when there is none (a wall pruned the GNG's edges, a door vanished).

    Why no piece is left behind: the search reaches every pixel of every free area that holds a
    node, and a free area is 4-connected, so between any two of its pieces there is a chain of
    4-adjacent pixels, each step staying with one node or crossing a touching pair: the pairs
    join all of an area's nodes, and every pair between two pieces still apart when its turn
    comes is joined (no way round at all). Pieces in different areas never touch, so they stay
    apart. Two 4-adjacent free pixel centres always see each other, and a node sees the centre of
    its own pixel, so pulling a path tight always advances and every segment it keeps is clear.
    """
    n = len(nodes)
    if n < 2:
        return nodes, edges
    px = np.rint(nodes).astype(np.int64)
    grid = np.ascontiguousarray(free, dtype=np.bool_)
    seed, dist, pred = _grow_from_nodes(grid, px[:, 0], px[:, 1])
    width = free.shape[1]
    points = [tuple(p) for p in nodes.tolist()]
    adjacency: dict[int, dict[int, float]] = {i: {} for i in range(n)}
    for i, j in edges.tolist():
        adjacency[i][j] = adjacency[j][i] = math.dist(points[i], points[j])
    links = []
    for steps, a, pa, b, pb in _touching_pairs(seed, dist, px):
        if b in adjacency[a] or _graph_distance(adjacency, points, a, b, JOIN_STRETCH * steps) <= JOIN_STRETCH * steps:
            continue
        chain = np.vstack([nodes[a], _trace_pixels(pred, pa, width)[::-1], _trace_pixels(pred, pb, width), nodes[b]])
        keep = _pull(chain, grid)
        ids = [a]
        for k in keep[1:-1]:
            points.append(tuple(chain[k]))
            adjacency[len(points) - 1] = {}
            ids.append(len(points) - 1)
        for u, v in zip(ids, ids[1:] + [b]):
            adjacency[u][v] = adjacency[v][u] = math.dist(points[u], points[v])
            links.append((u, v))
    joined = unique_edges(np.vstack([edges.reshape(-1, 2), np.array(links, dtype=np.int64).reshape(-1, 2)]), len(points))
    return np.array(points, dtype=np.float64).reshape(-1, 2), joined


def _graph_distance(adjacency: dict[int, dict[int, float]], points: list[tuple[float, float]],
                    a: int, b: int, bound: float) -> float:
    """Shortest graph distance from a to b, or infinity when it exceeds `bound` (A*, Euclidean h)."""
    target = points[b]
    dist, _, done = best_first(lambda u: adjacency[u].items(), a, lambda v, d: d + math.dist(points[v], target),
                               lambda u: u == b, limit=bound)
    return dist[b] if b in done else math.inf


def _touching_pairs(seed: np.ndarray, dist: np.ndarray, px: np.ndarray) -> list[tuple[int, int, int, int, int]]:
    """Pairs of nodes whose searches touch, cheapest first: (grid steps between them, node a, its
    touching pixel, node b, its touching pixel), one per pair, pixels as flat indices.

    Touching means two 4-adjacent pixels reached from different nodes (steps: both search
    distances plus one; a is the left or upper pixel's node), or a node whose own pixel another
    node's search claimed (0 steps, no pixel on its own side: -1). Of a pair's touchings the least
    (steps, a, pa, b, pb) stands for it, and the pairs come in that order.
    """
    rows = _least_touchings(seed, dist, np.ascontiguousarray(px, dtype=np.int64))
    rows = rows[np.lexsort(rows.T[::-1])]
    return [tuple(r) for r in rows.tolist()]


@njit(cache=True)
def _least_touchings(seed: np.ndarray, dist: np.ndarray, px: np.ndarray) -> np.ndarray:
    """Every touching (steps, a, pa, b, pb) of `_touching_pairs`, reduced to the least per pair
    (compiled: the 4-adjacent pixel pairs along every boundary between two nodes' searches are
    tens of thousands, and sorting them all as rows was a tenth of a 500-waypoint build)."""
    h, w = seed.shape
    n = len(px)
    total = 0
    for y in range(h):
        for x in range(w):
            s = seed[y, x]
            if s >= 0:
                total += (x + 1 < w and seed[y, x + 1] >= 0 and seed[y, x + 1] != s)
                total += (y + 1 < h and seed[y + 1, x] >= 0 and seed[y + 1, x] != s)
    total += n
    cand = np.empty((total, 5), dtype=np.int64)
    c = 0
    for y in range(h):
        for x in range(w):
            s = seed[y, x]
            if s >= 0 and x + 1 < w and seed[y, x + 1] >= 0 and seed[y, x + 1] != s:
                cand[c, 0], cand[c, 1], cand[c, 2] = dist[y, x] + dist[y, x + 1] + 1, s, y * w + x
                cand[c, 3], cand[c, 4] = seed[y, x + 1], y * w + x + 1
                c += 1
            if s >= 0 and y + 1 < h and seed[y + 1, x] >= 0 and seed[y + 1, x] != s:
                cand[c, 0], cand[c, 1], cand[c, 2] = dist[y, x] + dist[y + 1, x] + 1, s, y * w + x
                cand[c, 3], cand[c, 4] = seed[y + 1, x], (y + 1) * w + x
                c += 1
    for k in range(n):
        owner = seed[px[k, 1], px[k, 0]]
        if owner != k:
            cand[c, 0], cand[c, 1], cand[c, 2], cand[c, 3], cand[c, 4] = 0, k, -1, owner, px[k, 1] * w + px[k, 0]
            c += 1
    cand = cand[:c]
    pair = np.minimum(cand[:, 1], cand[:, 3]) * n + np.maximum(cand[:, 1], cand[:, 3])
    order = np.argsort(pair)
    out = np.empty((c, 5), dtype=np.int64)
    found = 0
    i = 0
    while i < c:
        best = order[i]
        j = i + 1
        while j < c and pair[order[j]] == pair[best]:
            r = order[j]
            for col in range(5):
                if cand[r, col] != cand[best, col]:
                    if cand[r, col] < cand[best, col]:
                        best = r
                    break
            j += 1
        out[found] = cand[best]
        found += 1
        i = j
    return out[:found]


@njit(cache=True)
def _grow_from_nodes(free: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Multi-source 4-connected BFS over free pixels from each node's pixel (earlier nodes win ties).

    Per pixel: the node whose search reached it (-1: none), its distance in steps, and the flat
    index of the pixel it was reached from (-1 at a node's own pixel).
    """
    h, w = free.shape
    seed = np.full((h, w), -1, dtype=np.int64)
    dist = np.zeros((h, w), dtype=np.int64)
    pred = np.full(h * w, -1, dtype=np.int64)
    queue = np.empty(h * w, dtype=np.int64)
    tail = 0
    for k in range(len(xs)):
        if seed[ys[k], xs[k]] < 0:
            seed[ys[k], xs[k]] = k
            queue[tail] = ys[k] * w + xs[k]
            tail += 1
    head = 0
    while head < tail:
        p = queue[head]
        head += 1
        y, x = p // w, p % w
        for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            ny, nx = y + dy, x + dx
            if 0 <= ny < h and 0 <= nx < w and free[ny, nx] and seed[ny, nx] < 0:
                seed[ny, nx] = seed[y, x]
                dist[ny, nx] = dist[y, x] + 1
                pred[ny * w + nx] = p
                queue[tail] = ny * w + nx
                tail += 1
    return seed, dist, pred


def _trace_pixels(pred: np.ndarray, pixel: int, width: int) -> np.ndarray:
    """Pixel centres (x, y) from `pixel` back to the node pixel its search started at (none for -1)."""
    out = []
    while pixel >= 0:
        out.append((pixel % width, pixel // width))
        pixel = int(pred[pixel])
    return np.array(out, dtype=np.float64).reshape(-1, 2)


@njit(cache=True)
def _pull(chain: np.ndarray, free: np.ndarray) -> list[int]:
    """Indices of the points kept when a chain of mutually visible neighbours is pulled tight:
    from each kept point, the farthest point of an unbroken clear run ahead. (Compiled: a chain
    is tens of pixels, each step one exact cell walk.)"""
    keep = [0]
    i, last = 0, len(chain) - 1
    while i < last:
        j = i + 1
        while j < last and segment_clear(free, chain[i, 0], chain[i, 1], chain[j + 1, 0], chain[j + 1, 1]):
            j += 1
        keep.append(j)
        i = j
    return keep


CORNER_SHARPNESS_PX = 3  # a corner's sharpness: the free share of the (2r+1)^2 pixels round it


def corner_waypoints(free: np.ndarray, spacing: int = 1, tolerance: float = 0.0) -> np.ndarray:
    """(x, y) of free pixels at obstacles' convex corners: diagonal to an occupied pixel whose two
    sides toward it are free (local coordinates; beyond the view counts as occupied, so a view's
    own edges make no corners), no two closer than `spacing` px (Chebyshev), the sharpest kept.

    Why: a shortest way round obstacles bends only at their convex corners, so waypoints there let
    a route turn as tightly as the robot's clearance allows, where GNG nodes sit about half their
    spacing from every wall: on two-cell maze corridors at 8 px per cell that gap alone costs 5 %.
    Why a spacing: a grown speck or pillar is a digital disc with a corner every pixel or two, and
    a noisy scan wall a staircase of them; a route wrapping round it bends within a pixel or two of
    one kept corner either way, so spacing them out keeps the routes and drops most of the nodes
    (the ROS maps at clearance 3 and spacing 3: 45 % fewer corners). Sharpest first (the most free
    pixels round it: a pillar's or a wall end's tip before a step of a staircase), because that is
    where routes wrap tightest.
    With a `tolerance` (px, > 0) the corners are `outline_corners` instead, and `spacing` is unused.
    """
    if tolerance > 0:
        return outline_corners(free, tolerance)
    h, w = free.shape
    pad = np.pad(free, 1)
    here = pad[1:-1, 1:-1]
    found = np.zeros((h, w), dtype=bool)
    for dy in (-1, 1):
        for dx in (-1, 1):
            diagonal = pad[1 + dy : h + 1 + dy, 1 + dx : w + 1 + dx]
            side_x = pad[1:-1, 1 + dx : w + 1 + dx]
            side_y = pad[1 + dy : h + 1 + dy, 1:-1]
            found |= here & ~diagonal & side_x & side_y
    pts = np.argwhere(found)[:, ::-1].reshape(-1, 2)
    if spacing > 1 and len(pts) > 1:
        side = 2 * CORNER_SHARPNESS_PX + 1
        sharp = cv2.boxFilter(free.astype(np.float32), -1, (side, side), borderType=cv2.BORDER_CONSTANT)
        order = np.lexsort((np.arange(len(pts)), -sharp[pts[:, 1], pts[:, 0]]))  # sharpest, then raster order
        pts = pts[np.sort(_spaced(pts.astype(np.int64), order.astype(np.int64), spacing, h, w))]
    return pts.astype(np.float64).reshape(-1, 2)


OUTLINE_REACH_PX = 4.0  # outline_corners: a corner moves at most this (plus the tolerance) from its outline vertex


def outline_corners(free: np.ndarray, tolerance: float) -> np.ndarray:
    """(x, y) of the convex corners of a polygon drawn round every obstacle, its edges within
    `tolerance` px of the obstacle's outline and just clear of it (local coordinates; beyond the
    view counts as occupied, and corners there are dropped).

    How: each obstacle's outline (its outer and hole borders of occupied pixel centres) is
    simplified by Douglas-Peucker at `tolerance`; every edge of the simplified outline is moved
    toward the free side until the border pixels it replaced all lie at least one pixel behind it
    (where the free pixels beside them are), and a corner sits where two such edges meet at a
    vertex that turns round the obstacle.
    Why: pixel corners (`corner_waypoints`) sit on the obstacle's own boundary, so on a round or
    slanted obstacle (a grown pillar, a scan wall) two of them a few pixels apart do not see each
    other (the chord cuts the obstacle) and a route round it needs many; spacing them out leaves
    routes wrapping the obstacle through the join's detours. Moving the edges out instead gives an
    obstacle a ring of corners whose neighbours see each other, as few as the tolerance lets a
    route stray from the boundary (a pillar of the turtlebot3 world at clearance 3: about 8), and
    on a straight-sided obstacle (a shelf) the corners stay diagonal to its corner pixels. Every
    corner is a free point; whether two see each other is left to the exact cell walk of the edges.
    """
    grid = np.ascontiguousarray(free, dtype=np.bool_)
    occupied = np.pad(~grid, 1, constant_values=True).astype(np.uint8)
    contours, hierarchy = cv2.findContours(occupied, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    out: list[np.ndarray] = []
    for k, contour in enumerate(contours):
        ring = contour.reshape(-1, 2).astype(np.float64) - 1.0
        vertices = _outline_vertices(contour, cv2.approxPolyDP(contour, tolerance, True).reshape(-1, 2))
        if len(vertices) < 3:
            continue
        # the polygon's inside is left of its edges when its area is positive; it is free space
        # for a hole border (a free area inside an obstacle), the obstacle for an outer one
        free_left = (cv2.contourArea(contour, oriented=True) > 0) == (hierarchy[0][k][3] >= 0)
        out.append(_ring_corners(grid, ring, np.array(vertices, dtype=np.int64), free_left, tolerance))
    pts = np.vstack(out) if out else np.zeros((0, 2))
    if len(pts) == 0:
        return pts
    px = np.rint(pts).astype(np.int64)
    _, first = np.unique(px[:, 1] * (grid.shape[1] + 1) + px[:, 0], return_index=True)  # one per pixel
    return pts[np.sort(first)]


def _outline_vertices(contour: np.ndarray, simplified: np.ndarray) -> list[int]:
    """The contour indices of the simplified outline's vertices, in the contour's order (a pixel
    that a one-pixel-thin wall puts on the contour twice is matched on the walk, not by value)."""
    pts = contour.reshape(-1, 2).tolist()
    wanted = [tuple(p) for p in simplified.tolist()]
    if not wanted:
        return []
    start = pts.index(list(wanted[0]))
    n, found, i = len(pts), [], start
    for p in wanted:
        for _ in range(n):
            if tuple(pts[i]) == p:
                break
            i = (i + 1) % n
        found.append(i)
    return found if len(set(found)) == len(found) else []


@njit(cache=True)
def _ring_corners(free: np.ndarray, ring: np.ndarray, vertices: np.ndarray, free_left: bool,
                  tolerance: float) -> np.ndarray:
    """The corners of one simplified outline (contour indices `vertices` into `ring`, its border
    pixel centres), in vertex order.

    Each edge, from vertex a to the next, b, is moved toward the free side until every border pixel
    between them is a pixel behind it: an axis-parallel edge then runs through the free pixel
    centres beside the obstacle, and no edge meets a border pixel's square (half a diagonal, 0.71
    px). At each vertex where the outline turns round the obstacle (away from the free side) the two
    moved edges meet; that point, moved on outward until it is a free point, is a corner (compiled:
    a map's outlines have thousands of vertices, and this per vertex in Python was most of the
    corners' time).
    """
    m, count = len(vertices), len(ring)
    at = np.zeros((m, 2))
    along = np.zeros((m, 2))
    side = np.zeros((m, 2))
    valid = np.zeros(m, dtype=np.bool_)
    for e in range(m):
        a, b = vertices[e], vertices[(e + 1) % m]
        ax, ay = ring[a, 0], ring[a, 1]
        length = math.hypot(ring[b, 0] - ax, ring[b, 1] - ay)
        if length == 0:
            continue
        dx, dy = (ring[b, 0] - ax) / length, (ring[b, 1] - ay) / length
        nx, ny = (-dy, dx) if free_left else (dy, -dx)
        push = 0.0
        i = a
        while True:
            push = max(push, (ring[i, 0] - ax) * nx + (ring[i, 1] - ay) * ny)
            if i == b:
                break
            i = (i + 1) % count
        at[e, 0], at[e, 1] = ax + nx * (push + 1.0), ay + ny * (push + 1.0)
        along[e, 0], along[e, 1], side[e, 0], side[e, 1] = dx, dy, nx, ny
        valid[e] = True
    h, w = free.shape
    out = np.empty((m, 2))
    found = 0
    for e in range(m):
        f = (e - 1) % m  # the edge before the vertex
        if not valid[f] or not valid[e]:
            continue
        cross = along[f, 0] * along[e, 1] - along[f, 1] * along[e, 0]
        if along[e, 0] * side[f, 0] + along[e, 1] * side[f, 1] >= 0 or abs(cross) < 1e-9:
            continue  # turns toward the free side, or goes straight on
        ox, oy = side[f, 0] + side[e, 0], side[f, 1] + side[e, 1]
        norm = max(math.hypot(ox, oy), 1e-9)
        ox, oy = ox / norm, oy / norm
        t = ((at[e, 0] - at[f, 0]) * along[e, 1] - (at[e, 1] - at[f, 1]) * along[e, 0]) / cross
        cx, cy = at[f, 0] + along[f, 0] * t, at[f, 1] + along[f, 1] * t
        vx, vy = ring[vertices[e], 0], ring[vertices[e], 1]
        if math.hypot(cx - vx, cy - vy) > OUTLINE_REACH_PX + tolerance:  # a hairpin: the edges meet far out
            cx, cy = vx + ox * (1.0 + tolerance), vy + oy * (1.0 + tolerance)
        for _ in range(int(2 * OUTLINE_REACH_PX)):
            if not (0 <= cx <= w - 1 and 0 <= cy <= h - 1):
                break
            if segment_clear(free, cx, cy, cx, cy):
                out[found, 0], out[found, 1] = cx, cy
                found += 1
                break
            cx, cy = cx + ox * 0.5, cy + oy * 0.5
    return out[:found]


@njit(cache=True)
def _spaced(pts: np.ndarray, order: np.ndarray, spacing: int, h: int, w: int) -> np.ndarray:
    """Indices of the points kept in `order` when each must be `spacing` px (Chebyshev) from every
    point kept before it."""
    taken = np.zeros((h, w), dtype=np.bool_)
    keep = np.empty(len(order), dtype=np.int64)
    found = 0
    r = spacing - 1
    for i in order:
        x, y = pts[i, 0], pts[i, 1]
        clear = True
        for yy in range(max(0, y - r), min(h, y + r + 1)):
            for xx in range(max(0, x - r), min(w, x + r + 1)):
                if taken[yy, xx]:
                    clear = False
                    break
            if not clear:
                break
        if clear:
            taken[y, x] = True
            keep[found] = i
            found += 1
    return keep[:found]


def add_sight_edges(nodes: np.ndarray, edges: np.ndarray, free: np.ndarray, k: int) -> np.ndarray:
    """The edges, plus one from every node to each of its `k` nearest nodes it sees in a straight
    line (local coordinates; exact cell walk, so every new edge is clear).

    Why: the GNG's edges join near neighbours only, so a route along them zigzags between the
    nodes spread across a corridor's width and rounds every corner through its middle: 9 % over
    the optimum on a maze of two-cell corridors. Joining nodes that see each other lets a route
    run straight past the nodes in between, and it can only get shorter: every edge added is one
    the robot can drive. Nearest neighbours by count, not by distance, so the rule needs no
    scale: the same k serves dense nodes in a corridor and sparse ones in a hall.
    """
    n = len(nodes)
    if n < 2 or k < 1:
        return edges
    pts = np.ascontiguousarray(nodes, dtype=np.float64)
    near = _nearest(pts, min(k, n - 1))
    seen = _seen_pairs(np.ascontiguousarray(free, dtype=np.bool_), pts, near)
    return unique_edges(np.vstack([edges.reshape(-1, 2), seen.reshape(-1, 2)]), n)


def unique_edges(pairs: np.ndarray, n: int) -> np.ndarray:
    """The distinct edges among node pairs (i, j) of n nodes, each as i < j, sorted, no self-loops.
    (One integer key per pair: np.unique over rows sorts them as records, ten times slower.)"""
    pairs = np.sort(pairs.astype(np.int64).reshape(-1, 2), axis=1)
    key = np.unique(pairs[pairs[:, 0] != pairs[:, 1]] @ np.array([n, 1], dtype=np.int64))
    return np.stack([key // n, key % n], axis=1).astype(np.int64).reshape(-1, 2)


@njit(cache=True)
def _nearest(pts: np.ndarray, k: int) -> np.ndarray:
    """Per node, its k nearest other nodes (ties to the lower index): `_k_nearest` with the node
    itself left out, O(n^2) distances, no n x n matrix."""
    n = len(pts)
    near = np.empty((n, k), dtype=np.int64)
    best = np.empty(k, dtype=np.float64)
    others = np.ones(n, dtype=np.bool_)
    for i in range(n):
        others[i] = False
        _k_nearest(pts, others, pts[i, 0], pts[i, 1], near[i], best)
        others[i] = True
    return near


@njit(cache=True)
def _seen_pairs(free: np.ndarray, pts: np.ndarray, near: np.ndarray) -> np.ndarray:
    """(i, j), i < j, for every j in near[i] that i sees; each pair walked once."""
    out = np.empty((near.shape[0] * near.shape[1], 2), dtype=np.int64)
    found = 0
    for i in range(near.shape[0]):
        for j in near[i]:
            a, b = min(i, j), max(i, j)
            if a == b:
                continue
            if i == b:  # walked already from the other end when it listed this node too
                listed = False
                for m in near[a]:
                    if m == b:
                        listed = True
                        break
                if listed:
                    continue
            if segment_clear(free, pts[a, 0], pts[a, 1], pts[b, 0], pts[b, 1]):
                out[found, 0] = a
                out[found, 1] = b
                found += 1
    return out[:found]


POCKET_RADIUS_PX = 3  # pocket_centres: a centre is the farthest pixel from obstacles within this (Chebyshev)


def pocket_centres(free: np.ndarray) -> np.ndarray:
    """(x, y) of free pixels farthest from any obstacle within POCKET_RADIUS_PX: the local maxima of
    the distance to the nearest occupied pixel, one per plateau (local coordinates).

    Why: where grown obstacles leave only narrow gaps between pockets of free space (the turtlebot3
    world's pillars at clearance 6), a route goes pocket to pocket through the gaps, and the centre
    of each pocket sees its neighbours' through the gap between them, along the middle where the
    passage is widest; corners there line every gap with waypoints that do not see past the next
    pillar, and the join then walks each gap with a waypoint at every turn. A few pocket centres
    (18 on that map) do what 60-80 corner and join waypoints did.
    """
    depth = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    window = np.ones((2 * POCKET_RADIUS_PX + 1, 2 * POCKET_RADIUS_PX + 1), np.uint8)
    peak = (depth >= cv2.dilate(depth, window)) & free
    count, labels, _, centres = cv2.connectedComponentsWithStats(peak.astype(np.uint8), connectivity=8)
    ys, xs = np.nonzero(peak)
    # each plateau's centroid, or where that is not on it (a bent ridge), its pixel nearest the centroid
    off = np.hypot(xs - centres[labels[ys, xs], 0], ys - centres[labels[ys, xs], 1])
    order = np.lexsort((off, labels[ys, xs]))
    _, first = np.unique(labels[ys, xs][order], return_index=True)
    out = centres[1:count].copy()
    on = peak[np.round(out[:, 1]).astype(int), np.round(out[:, 0]).astype(int)]
    out[~on] = np.column_stack([xs[order][first], ys[order][first]])[~on]
    return out


COVER_NEAREST = 16  # a pixel that does not see its nearest waypoint by the grid tries this many by distance
TOUCH_REACH_PX = 0.7072  # a pixel a segment touches has its centre within sqrt(2)/2 of the segment (rounded up)


def cover_blind_spots(nodes: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The nodes, plus a waypoint at free pixels no node sees in a straight line until every free
    pixel of an area that holds a node sees one (local coordinates; exact cell walk).

    Why: a start or goal snaps to the nearest waypoint it sees, so a pixel that sees none cannot be
    planned from, however well the graph is joined; with the GNG's thousand nodes per view that
    never happened, but at a budget of a few hundred waypoints for a whole map a nook behind a
    shelf's end can be seen by none (1 query in 200 on the AWS warehouse). Each pixel first tries
    the node whose grid search reaches it first, then its COVER_NEAREST nearest; the blind pixels
    left are covered greedily in raster order, each new waypoint covering every blind pixel it sees.
    A pixel farther from every obstacle (and the view's edge) than from that first node plus
    TOUCH_REACH_PX sees it without a walk: every pixel the segment touches lies in that obstacle-free
    disc (most of a hall's pixels; the walks were most of the cover's time).
    """
    return cover_with_witnesses(nodes, free)[0]


def cover_with_witnesses(nodes: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`cover_blind_spots`, and per pixel the node it was found to see (its witness; -1 where its
    area holds no node): what `trim_waypoints` needs to know which pixels a removal could blind."""
    grid = np.ascontiguousarray(free, dtype=np.bool_)
    if len(nodes) == 0:
        return nodes, np.full(grid.shape, -1, dtype=np.int64)
    px = np.rint(nodes).astype(np.int64)
    seed, _, _ = _grow_from_nodes(grid, px[:, 0], px[:, 1])
    extra, witness = _cover(grid, np.ascontiguousarray(nodes, dtype=np.float64), seed, obstacle_room(grid),
                            COVER_NEAREST)
    return (np.vstack([nodes.reshape(-1, 2), extra]) if len(extra) else nodes), witness


def obstacle_room(free: np.ndarray) -> np.ndarray:
    """Per pixel, the squared distance to the nearest occupied pixel or beyond the view's edge
    (contiguous, for the compiled sight tests' shortcut)."""
    return np.ascontiguousarray(obstacle_distance_sq(np.pad(free, 1))[1:-1, 1:-1])


@njit(cache=True)
def _sees(free: np.ndarray, room: np.ndarray, x: int, y: int, px: float, py: float) -> bool:
    """Whether pixel (x, y) sees point (px, py): without a walk when the point is nearer than the
    nearest obstacle by TOUCH_REACH_PX (every pixel the segment touches then lies in that free disc)."""
    reach = math.hypot(px - x, py - y) + TOUCH_REACH_PX
    return reach * reach < room[y, x] or segment_clear(free, float(x), float(y), px, py)


@njit(cache=True)
def _cover(free: np.ndarray, nodes: np.ndarray, seed: np.ndarray, room: np.ndarray, k: int
           ) -> tuple[np.ndarray, np.ndarray]:
    h, w = free.shape
    witness = np.full((h, w), -1, dtype=np.int64)
    blind = []
    near = np.empty(k, dtype=np.int64)
    best = np.empty(k, dtype=np.float64)
    every = np.ones(len(nodes), dtype=np.bool_)
    for y in range(h):
        for x in range(w):
            s = seed[y, x]
            if s < 0:
                continue
            if _sees(free, room, x, y, nodes[s, 0], nodes[s, 1]):
                witness[y, x] = s
                continue
            found = _k_nearest(nodes, every, float(x), float(y), near, best)
            for m in range(found):
                i = near[m]
                if segment_clear(free, float(x), float(y), nodes[i, 0], nodes[i, 1]):
                    witness[y, x] = i
                    break
            if witness[y, x] < 0:
                blind.append((x, y))
    added = np.empty((len(blind), 2), dtype=np.float64)
    covered = np.zeros(len(blind), dtype=np.bool_)
    n = 0
    for a in range(len(blind)):
        if covered[a]:
            continue
        ax, ay = blind[a]
        added[n, 0], added[n, 1] = ax, ay
        witness[ay, ax] = len(nodes) + n
        for b in range(a + 1, len(blind)):
            if not covered[b] and segment_clear(free, float(ax), float(ay), float(blind[b][0]), float(blind[b][1])):
                covered[b] = True
                witness[blind[b][1], blind[b][0]] = len(nodes) + n
        n += 1
    return added[:n], witness


TRIM_HOPS = 3  # trim_waypoints: a removed node's graph neighbours must reach each other within this many hops


def trim_waypoints(nodes: np.ndarray, edges: np.ndarray, free: np.ndarray, witness: np.ndarray,
                   removable: np.ndarray, drop: int) -> np.ndarray:
    """Which nodes to keep when up to `drop` of the `removable` ones go, each removal keeping the
    graph's pieces and every pixel's sight of a waypoint (local coordinates; `witness` from
    `cover_with_witnesses`, for the nodes' first indices). Most crowded first: the node nearest
    another kept node (recomputed as nodes go).

    A node goes only when its kept graph neighbours still reach each other without it, within
    TRIM_HOPS hops, so every path through it has a way round and no piece splits; and when every
    pixel whose witness it is sees another kept node (one of those neighbours, or its COVER_NEAREST
    nearest; the exact cell walk), which becomes the pixel's witness. Why: a capped build whose
    join overflows the cap used to thin the GNG and run the cover and the join again, two or three
    times a map, each pass as costly as the GNG; this touches only the removed nodes' pixels.
    """
    n = len(nodes)
    if n == 0 or drop <= 0:
        return np.ones(n, dtype=bool)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    both = np.concatenate([edges, edges[:, ::-1]])
    both = both[np.argsort(both[:, 0], kind="stable")]
    indptr = np.searchsorted(both[:, 0], np.arange(n + 1))
    grid = np.ascontiguousarray(free, dtype=np.bool_)
    return _trim(grid, obstacle_room(grid), np.ascontiguousarray(nodes, dtype=np.float64), indptr.astype(np.int64),
                 np.ascontiguousarray(both[:, 1]), np.ascontiguousarray(witness, dtype=np.int64).ravel(),
                 np.asarray(removable, dtype=np.bool_), drop, COVER_NEAREST, TRIM_HOPS)


@njit(cache=True)
def _trim(free: np.ndarray, room: np.ndarray, nodes: np.ndarray, indptr: np.ndarray, indices: np.ndarray,
          witness: np.ndarray, removable: np.ndarray, drop: int, k: int, hops: int) -> np.ndarray:
    h, w = free.shape
    n = len(nodes)
    kept = np.ones(n, dtype=np.bool_)
    head = np.full(n, -1, dtype=np.int64)  # each node's witnessed pixels, as linked lists
    nxt = np.full(h * w, -1, dtype=np.int64)
    for p in range(h * w):
        if 0 <= witness[p] < n:
            nxt[p] = head[witness[p]]
            head[witness[p]] = p
    heap = [(math.inf, -1)]  # typed by its first item, which goes at once
    heap.pop()
    for i in range(n):
        if removable[i]:
            heapq.heappush(heap, (_nearest_kept(nodes, kept, i), i))
    stamp = np.zeros(n, dtype=np.int64)
    mate = np.zeros(n, dtype=np.int64)
    level = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    near = np.empty(k, dtype=np.int64)
    best = np.empty(k, dtype=np.float64)
    moved_px = np.empty(h * w, dtype=np.int64)
    moved_to = np.empty(h * w, dtype=np.int64)
    removed, tried = 0, 0
    while removed < drop and len(heap) > 0:
        d, r = heapq.heappop(heap)
        now = _nearest_kept(nodes, kept, r)
        if now > d:  # its neighbour went: back in line at its new distance
            heapq.heappush(heap, (now, r))
            continue
        tried += 1
        kept[r] = False
        # its kept neighbours must reach each other without it, within `hops`
        first, want = -1, 0
        for e in range(indptr[r], indptr[r + 1]):
            if kept[indices[e]] and mate[indices[e]] != tried:
                mate[indices[e]] = tried
                want += 1
                if first < 0:
                    first = indices[e]
        ok = True
        if want >= 2:
            stamp[first] = tried
            level[first] = 0
            queue[0] = first
            head_q, tail_q, reached = 0, 1, 1
            while head_q < tail_q and reached < want:
                u = queue[head_q]
                head_q += 1
                if level[u] == hops:
                    continue
                for e in range(indptr[u], indptr[u + 1]):
                    v = indices[e]
                    if kept[v] and stamp[v] != tried:
                        stamp[v] = tried
                        level[v] = level[u] + 1
                        queue[tail_q] = v
                        tail_q += 1
                        reached += mate[v] == tried
            ok = reached == want
        # every pixel it witnessed must see another kept node
        # (its neighbours least likely to go first, so a pixel seldom moves twice)
        mates = np.array([q for q in indices[indptr[r] : indptr[r + 1]] if kept[q]], dtype=np.int64)
        stay = np.array([math.inf if not removable[q] else _nearest_kept(nodes, kept, q) for q in mates])
        mates = mates[np.argsort(-stay, kind="mergesort")]
        moved = 0
        p = head[r]
        last = -1
        while ok and p >= 0:
            x, y = p % w, p // w
            to = -1
            if last >= 0 and _sees(free, room, x, y, nodes[last, 0], nodes[last, 1]):
                to = last  # the node the pixel before it (mostly a neighbour) sees
            for q in mates[: len(mates) if to < 0 else 0]:
                if _sees(free, room, x, y, nodes[q, 0], nodes[q, 1]):
                    to = q
                    break
            if to < 0:
                found = _k_nearest(nodes, kept, float(x), float(y), near, best)
                for m in range(found):
                    q = near[m]
                    if segment_clear(free, float(x), float(y), nodes[q, 0], nodes[q, 1]):
                        to = q
                        break
            if to < 0:
                ok = False
                break
            moved_px[moved] = p
            moved_to[moved] = to
            last = to
            moved += 1
            p = nxt[p]
        if not ok:
            kept[r] = True
            continue
        head[r] = -1
        for m in range(moved):
            p, q = moved_px[m], moved_to[m]
            nxt[p] = head[q]
            head[q] = p
        removed += 1
    return kept


@njit(cache=True)
def _nearest_kept(nodes: np.ndarray, kept: np.ndarray, i: int) -> float:
    """The squared distance from node i to the nearest other kept node (infinity: none)."""
    best = math.inf
    for j in range(len(nodes)):
        if j != i and kept[j]:
            d = (nodes[i, 0] - nodes[j, 0]) ** 2 + (nodes[i, 1] - nodes[j, 1]) ** 2
            if d < best:
                best = d
    return best


@njit(cache=True)
def _k_nearest(pts: np.ndarray, kept: np.ndarray, x: float, y: float, near: np.ndarray, best: np.ndarray) -> int:
    """Fill `near` with the indices of the len(near) kept points nearest (x, y), nearest first (ties
    to the lower index), and return how many there are: one pass keeping a sorted buffer, not a
    sort of every point per pixel."""
    k = len(near)
    filled = 0
    for j in range(len(pts)):
        if not kept[j]:
            continue
        d = (pts[j, 0] - x) ** 2 + (pts[j, 1] - y) ** 2
        if filled == k and d >= best[k - 1]:
            continue
        at = filled if filled < k else k - 1
        while at > 0 and best[at - 1] > d:
            if at < k:
                best[at] = best[at - 1]
                near[at] = near[at - 1]
            at -= 1
        best[at] = d
        near[at] = j
        filled = min(filled + 1, k)
    return filled


def seed_orphan_components(nodes: np.ndarray, free: np.ndarray, min_pixels: int) -> np.ndarray:
    """Add a node at the most interior pixel of every free component of at least `min_pixels`
    that holds no node, so no sizeable free area is left unreachable by the graph."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free.astype(np.uint8), connectivity=4)
    px = np.rint(np.asarray(nodes, dtype=np.float64).reshape(-1, 2)).astype(np.int64)
    held = np.zeros(n, dtype=bool)
    held[labels[px[:, 1], px[:, 0]]] = True
    depth = None
    extra = []
    for k in np.nonzero(~held & (stats[:, cv2.CC_STAT_AREA] >= min_pixels))[0].tolist():
        if k == 0:
            continue
        if depth is None:
            depth = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
        x0, y0, w, h = stats[k, :4]  # the component's box: its pixels in the same raster order, fewer to look at
        ys, xs = np.nonzero(labels[y0 : y0 + h, x0 : x0 + w] == k)
        best = int(np.argmax(depth[y0 : y0 + h, x0 : x0 + w][ys, xs]))
        extra.append((float(xs[best] + x0), float(ys[best] + y0)))
    if not extra:
        return nodes
    return np.vstack([nodes.reshape(-1, 2), np.array(extra)])


def visible_waypoints(nodes: np.ndarray, free: np.ndarray, x: float, y: float, k: int) -> list[int]:
    """Indices of up to k nearest nodes with a clear straight line to (x, y) (local coordinates)."""
    if len(nodes) == 0:
        return []
    order = np.argsort(np.hypot(nodes[:, 0] - x, nodes[:, 1] - y), kind="stable")
    return _first_visible(np.ascontiguousarray(free, dtype=np.bool_), float(x), float(y),
                          np.ascontiguousarray(nodes, dtype=np.float64), order, k).tolist()


@njit(cache=True)
def _first_visible(free: np.ndarray, x: float, y: float, nodes: np.ndarray, order: np.ndarray, k: int) -> np.ndarray:
    """The first k of `order` whose node sees (x, y): a node that sees nothing scans them all."""
    seen = np.empty(k, dtype=np.int64)
    found = 0
    for i in order:
        if segment_clear(free, x, y, nodes[i, 0], nodes[i, 1]):
            seen[found] = i
            found += 1
            if found == k:
                break
    return seen[:found]


def free_components(free: np.ndarray) -> int:
    """Number of 4-connected free components of a mask."""
    return cv2.connectedComponents(free.astype(np.uint8), connectivity=4)[0] - 1


def graph_components(n_nodes: int, edges: np.ndarray) -> int:
    """Number of connected components of a graph given as an edge list."""
    return len(set(piece_labels(n_nodes, edges).tolist()))


def piece_labels(n_nodes: int, edges: np.ndarray) -> np.ndarray:
    """The connected piece each node belongs to, numbered from 0 in node order (compiled union-find:
    a graph with sight edges has tens of edges per node, and building a networkx graph of them
    for the mapping's statistics took a seventh of a 500-waypoint build)."""
    return _union_find(n_nodes, np.ascontiguousarray(edges, dtype=np.int64).reshape(-1, 2))


@njit(cache=True)
def _union_find(n: int, edges: np.ndarray) -> np.ndarray:
    parent = np.arange(n)
    for e in range(len(edges)):
        a, b = edges[e, 0], edges[e, 1]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            parent[max(a, b)] = min(a, b)
    label = np.full(n, -1, dtype=np.int64)
    out = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        root = i
        while parent[root] != root:
            root = parent[root]
        if label[root] < 0:
            label[root] = k
            k += 1
        out[i] = label[root]
    return out


def to_networkx(cam: CameraGraph) -> nx.Graph:
    """The camera's graph for networkx and GraphML: waypoints then transition points as nodes,
    Euclidean edge weights, each node with x, y (global px) and kind."""
    g = nx.Graph(camera=cam.id, subview=" ".join(map(str, cam.subview)))
    for i, (x, y) in enumerate(cam.waypoints):
        g.add_node(f"w{i}", x=float(x), y=float(y), kind="waypoint")
    for i, j in cam.edges:
        g.add_edge(f"w{i}", f"w{j}", weight=float(np.hypot(*(cam.waypoints[i] - cam.waypoints[j]))))
    for tp in cam.transition_points:
        g.add_node(tp.key, x=float(tp.point[0]), y=float(tp.point[1]), kind="transition", neighbour=tp.neighbour)
        for i in tp.attached:
            g.add_edge(tp.key, f"w{i}", weight=float(np.hypot(*(cam.waypoints[i] - np.array(tp.point)))))
    return g


def pieces_per_area(cam: CameraGraph, min_pixels: int) -> list[int]:
    """For each 4-connected free area of at least `min_pixels` in the camera's (planning) view, how
    many connected pieces of its graph hold a waypoint in it (1 everywhere is what mapping promises)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cam.free.astype(np.uint8), connectivity=4)
    local = np.rint(cam.to_local(cam.waypoints)).astype(np.int64).reshape(-1, 2)
    piece = piece_labels(len(local), cam.edges).tolist()
    held: dict[int, set[int]] = {}
    for i, (x, y) in enumerate(local.tolist()):
        held.setdefault(int(labels[y, x]), set()).add(piece[i])
    return [len(held.get(k, ())) for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= min_pixels]
