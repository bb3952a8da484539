"""Local repair of one camera's waypoint graph after its occupancy changed in part of the view.

The mapping pipeline's steps, each run on the changed part only (local view coordinates):
1. the waypoints inside the changed pixels plus `relearn_margin_px` are relearned: a GNG starts
   from them (`GrowingNeuralGas.warm_start`) and `partial_fit`s samples of that region only, so
   every node elsewhere stays where it was; a freed region that held no node grows one from scratch;
2. relearned nodes and edges are pruned against the new occupancy (`prune`: the exact cell walk),
   and so is every old edge whose box meets the changed pixels;
   the region's corner waypoints (`corner_waypoints`) join the relearned nodes;
3. orphan seeding (`seed_orphan_components`), transition points no waypoint sees become
   waypoints, and `join_pieces` on a window round the change (the region, the ends of every edge
   that went, the new waypoints); should any free area still hold more than one graph piece (a
   piece cut off beyond the window), `join_pieces` runs on the whole view; then the window's
   sight edges (`add_sight_edges`); before the join, the window's pixels that no waypoint sees get
   waypoints (`cover_blind_spots`);
4. with `MappingOptions.max_waypoints`, a graph over it is trimmed back (`mapping.trimmed`);
5. transition points near the change, or whose waypoints went, are attached again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from discmahn.config import GngParams, LiveOptions, MappingOptions
from discmahn.gng import GrowingNeuralGas
from discmahn.gng.backends import Backend
from discmahn.lineofsight import segment_clear
from discmahn.mapping import auto_scale, gng_samples, trimmed
from discmahn.waypoints import (
    CameraGraph, TransitionPoint, add_sight_edges, corner_waypoints, cover_blind_spots, cover_with_witnesses, join_pieces,
    piece_labels, point_free, prune, seed_orphan_components, visible_waypoints,
)

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive), local pixels


@dataclass
class RepairResult:
    """The repaired graph and what changed in it."""

    graph: CameraGraph
    removed: int  # waypoints that went
    added: int  # waypoints that came
    full_join: bool  # the whole-view join had to run


def repair_graph(graph: CameraGraph, safe: np.ndarray, changed: np.ndarray, opts: MappingOptions,
                 live: LiveOptions, backend: Backend, seed: int) -> RepairResult:
    """The graph of `graph`'s camera on its new planning mask `safe`, relearned where `changed` (the
    pixels whose free state changed, local view mask) plus a margin; elsewhere untouched."""
    origin = np.array(graph.subview[:2], dtype=np.float64)
    nodes = graph.waypoints - origin
    box = mask_box(changed)
    if box is None:
        return RepairResult(graph, 0, 0, False)
    region, rbox = _region(changed, box, live.relearn_margin_px)
    inside = _inside(nodes, region)
    keep = np.nonzero(~inside)[0]
    cut = _cut_edges(nodes, graph.edges, inside, safe, box)
    remap = np.full(len(nodes), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    old_edges = graph.edges[~cut & ~inside[graph.edges].any(axis=1)]
    kept_edges = remap[old_edges]
    density = len(nodes) / max(1, int(graph.free.sum()))
    fresh, fresh_edges = _relearn(nodes[inside], _edges_within(graph.edges, inside), safe, region, rbox,
                                  density, opts, live, backend, seed)
    fresh, fresh_edges = prune(fresh, fresh_edges, safe)
    if opts.corner_waypoints:
        fresh = np.vstack([fresh.reshape(-1, 2), _corners_in(safe, region, rbox, opts)])
    all_nodes = np.vstack([nodes[keep], fresh]).reshape(-1, 2)
    all_edges = np.vstack([kept_edges, fresh_edges + len(keep)]).reshape(-1, 2).astype(np.int64)
    n_before_extra = len(all_nodes)
    areas = FreeAreas(safe, opts.min_component_px)
    all_nodes = areas.seed_orphans(all_nodes)
    near = _grow(rbox, live.relearn_margin_px, safe.shape)
    gone = (remap < 0).tolist()
    concerned = [tp for tp in graph.transition_points
                 if _in_box(tp.point[0] - origin[0], tp.point[1] - origin[1], near) or any(gone[i] for i in tp.attached)]
    all_nodes = _unseen_transition_points(all_nodes, concerned, origin, safe)
    ends = nodes[graph.edges[cut].ravel()] if cut.any() else np.zeros((0, 2))
    window = _grow(_union(rbox, _points_box(np.vstack([ends, all_nodes[n_before_extra:]]))),
                   live.relearn_margin_px, safe.shape)
    all_nodes = _cover_in(all_nodes, safe, window)
    all_nodes, all_edges = _join_in(all_nodes, all_edges, safe, window)
    full = not areas.one_piece_each(all_nodes, all_edges)
    if full:
        all_nodes, all_edges = join_pieces(all_nodes, all_edges, safe)
    all_edges = _sight_in(all_nodes, all_edges, safe, window, opts.sight_k)
    if opts.max_waypoints is not None and len(all_nodes) > opts.max_waypoints:
        all_nodes, all_edges, remap = _capped(all_nodes, all_edges, safe, remap, graph.transition_points, origin, opts)
    tps = _reattach(graph.transition_points, remap, origin, all_nodes, safe, window, opts.attach_k)
    new = CameraGraph(graph.id, graph.subview, graph.neighbours, all_nodes + origin, _canonical(all_edges), tps,
                      safe.copy())
    removed = int((remap < 0).sum())
    return RepairResult(new, removed, len(all_nodes) - (len(nodes) - removed), full)


def _capped(nodes: np.ndarray, edges: np.ndarray, safe: np.ndarray, remap: np.ndarray, tps: list[TransitionPoint],
            origin: np.ndarray, opts: MappingOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The repaired graph back within `opts.max_waypoints` (`mapping.trimmed`, any node but those a
    transition point attaches to; every pixel's witness from a cover of the whole view), and the old
    nodes' new indices (-1: gone). Why: the relearned region gets the camera's node density plus its
    corners, the cover's and the join's waypoints, so a capped camera's repair overflowed its cap."""
    _, witness = cover_with_witnesses(nodes, safe)
    points = [(tp.point[0] - origin[0], tp.point[1] - origin[1]) for tp in tps]
    nodes, edges, kept = trimmed(nodes, _canonical(edges), safe, witness, np.ones(len(nodes), dtype=bool), points, opts)
    index = np.where(kept, np.cumsum(kept) - 1, -1)
    return nodes, edges, np.where(remap >= 0, index[remap], -1)


def attach_transition_points(graph: CameraGraph, points: list[TransitionPoint], opts: MappingOptions) -> CameraGraph:
    """The graph with `points` as its transition points: unseen ones become waypoints (joined in
    locally) and every point is attached to the `attach_k` nearest waypoints it sees."""
    origin = np.array(graph.subview[:2], dtype=np.float64)
    safe = graph.free
    nodes = graph.waypoints - origin
    # a point's waypoints depend on where it is, not on its key (keys are renumbered when a pair
    # agrees again), so a point already attached keeps its waypoints
    had = {tp.point: tp.attached for tp in graph.transition_points}
    fresh = [p for p in points if p.point not in had]
    grown = _unseen_transition_points(nodes, fresh, origin, safe)
    edges = graph.edges
    if len(grown) > len(nodes):
        box = _grow(_points_box(grown[len(nodes):]), 48, safe.shape)
        grown, edges = _join_in(grown, edges, safe, box)
        if not FreeAreas(safe, opts.min_component_px).one_piece_each(grown, edges):
            grown, edges = join_pieces(grown, edges, safe)
        edges = _canonical(edges)
    tps = [TransitionPoint(p.key, p.neighbour, p.point, had[p.point] if p.point in had else
                           visible_waypoints(grown, safe, p.point[0] - origin[0], p.point[1] - origin[1], opts.attach_k))
           for p in points]
    return CameraGraph(graph.id, graph.subview, graph.neighbours, grown + origin, edges, tps, safe)


def _in_box(x: float, y: float, box: Box) -> bool:
    return box[0] <= x < box[2] and box[1] <= y < box[3]


def mask_box(mask: np.ndarray) -> Box | None:
    """The bounding box of a mask's True pixels, None when there is none (from its rows and
    columns: a view-sized np.nonzero costs a few ms, this a fraction)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def _grow(box: Box, margin: int, shape: tuple[int, int]) -> Box:
    x0, y0, x1, y1 = box
    return max(0, x0 - margin), max(0, y0 - margin), min(shape[1], x1 + margin), min(shape[0], y1 + margin)


def _union(a: Box, b: Box | None) -> Box:
    if b is None:
        return a
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def _points_box(points: np.ndarray) -> Box | None:
    if len(points) == 0:
        return None
    lo = np.floor(points.min(axis=0)).astype(int)
    hi = np.ceil(points.max(axis=0)).astype(int) + 1
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def _region(changed: np.ndarray, box: Box, margin: int) -> tuple[np.ndarray, Box]:
    """The changed pixels grown by `margin` (a view-sized mask) and its box."""
    rbox = _grow(box, margin, changed.shape)
    x0, y0, x1, y1 = rbox
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * margin + 1, 2 * margin + 1))
    region = np.zeros(changed.shape, dtype=bool)
    region[y0:y1, x0:x1] = cv2.dilate(changed[y0:y1, x0:x1].astype(np.uint8), kernel).astype(bool)
    return region, rbox


def _inside(nodes: np.ndarray, region: np.ndarray) -> np.ndarray:
    if len(nodes) == 0:
        return np.zeros(0, dtype=bool)
    px = np.clip(np.rint(nodes).astype(np.int64), 0, [region.shape[1] - 1, region.shape[0] - 1])
    return region[px[:, 1], px[:, 0]]


def _cut_edges(nodes: np.ndarray, edges: np.ndarray, inside: np.ndarray, safe: np.ndarray, box: Box) -> np.ndarray:
    """Old edges between two kept nodes that the change now blocks (only those whose box meets it)."""
    cut = np.zeros(len(edges), dtype=bool)
    if len(edges) == 0:
        return cut
    a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    near = ~inside[edges].any(axis=1) & (hi[:, 0] >= box[0] - 1) & (lo[:, 0] <= box[2]) & \
        (hi[:, 1] >= box[1] - 1) & (lo[:, 1] <= box[3])
    for k in np.nonzero(near)[0]:
        cut[k] = not segment_clear(safe, *a[k], *b[k])
    return cut


def _edges_within(edges: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Edges with both ends inside, re-indexed among the inside nodes."""
    index = np.cumsum(inside) - 1
    both = inside[edges].all(axis=1) if len(edges) else np.zeros(0, dtype=bool)
    return index[edges[both]].reshape(-1, 2)


def _relearn(start: np.ndarray, start_edges: np.ndarray, safe: np.ndarray, region: np.ndarray, rbox: Box,
             density: float, opts: MappingOptions, live: LiveOptions, backend: Backend,
             seed: int) -> tuple[np.ndarray, np.ndarray]:
    """GNG nodes and edges for the region (view coordinates): `start` moved by `partial_fit` on the
    region's samples, with as many more nodes as the camera's density gives its free pixels."""
    x0, y0, x1, y1 = rbox
    free = safe[y0:y1, x0:x1] & region[y0:y1, x0:x1]
    scale = auto_scale(safe.shape) if opts.gng_scale is None else opts.gng_scale
    samples, factor = gng_samples(free, scale)
    if len(samples) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2), dtype=np.int64)
    target = max(2, int(round(density * free.sum())))
    params = GngParams(**{**opts.params.__dict__, "max_nodes": max(target, len(start), opts.params.n_start_nodes)})
    per_epoch = len(samples)
    growth = max(0, target - len(start)) * params.n_iter_before_neuron_added
    epochs = min(max(opts.epochs, live.relearn_epochs), max(live.relearn_epochs, math.ceil(growth / per_epoch) + 1))
    gng = GrowingNeuralGas(params, epochs=epochs, seed=seed, backend=backend)
    local = (start - np.array([x0, y0]) + 0.5) / factor - 0.5
    if len(start) >= 2:
        gng.warm_start(local, start_edges).partial_fit(samples, epochs=epochs)
    else:
        gng.fit(samples)
    nodes = (gng.nodes_ + 0.5) * factor - 0.5 + np.array([x0, y0])
    return nodes, gng.edges_.astype(np.int64)


def _corners_in(safe: np.ndarray, region: np.ndarray, rbox: Box, opts: MappingOptions) -> np.ndarray:
    """The corner waypoints (`corner_waypoints`) of the relearned region, view coordinates: the
    nodes there went with the rest of the region's, so the repaired area turns as tightly as at
    start-up."""
    x0, y0, x1, y1 = rbox
    corners = corner_waypoints(safe[y0:y1, x0:x1], opts.corner_spacing, opts.corner_tolerance) + np.array([x0, y0])
    return corners[_inside(corners, region)] if len(corners) else corners


def _cover_in(nodes: np.ndarray, safe: np.ndarray, window: Box) -> np.ndarray:
    """The nodes plus `cover_blind_spots`' waypoints for the window's pixels that no node inside it sees."""
    x0, y0, x1, y1 = window
    inside = (nodes[:, 0] >= x0) & (nodes[:, 0] <= x1 - 1) & (nodes[:, 1] >= y0) & (nodes[:, 1] <= y1 - 1)
    ids = np.nonzero(inside)[0]
    if len(ids) == 0:
        return nodes
    covered = cover_blind_spots(nodes[ids] - np.array([x0, y0]), safe[y0:y1, x0:x1])
    return np.vstack([nodes, covered[len(ids):] + np.array([x0, y0])])


def _sight_in(nodes: np.ndarray, edges: np.ndarray, safe: np.ndarray, window: Box, k: int) -> np.ndarray:
    """The edges plus `add_sight_edges` among the nodes inside the window (the repaired area and
    its surroundings), so new waypoints join those they see as at start-up."""
    x0, y0, x1, y1 = window
    inside = (nodes[:, 0] >= x0) & (nodes[:, 0] <= x1 - 1) & (nodes[:, 1] >= y0) & (nodes[:, 1] <= y1 - 1)
    ids = np.nonzero(inside)[0]
    if len(ids) < 2 or k < 1:
        return edges
    seen = add_sight_edges(nodes[ids] - np.array([x0, y0]), np.zeros((0, 2), dtype=np.int64), safe[y0:y1, x0:x1], k)
    return np.vstack([edges.reshape(-1, 2), ids[seen].reshape(-1, 2)]).astype(np.int64)


def _unseen_transition_points(nodes: np.ndarray, tps: list[TransitionPoint], origin: np.ndarray,
                              safe: np.ndarray) -> np.ndarray:
    """As at start-up: a transition point no waypoint sees (a narrow gap) becomes a waypoint."""
    extra = []
    for tp in tps:
        x, y = tp.point[0] - origin[0], tp.point[1] - origin[1]
        if point_free(safe, x, y) and not visible_waypoints(nodes, safe, x, y, k=1):
            extra.append((x, y))
    return np.vstack([nodes.reshape(-1, 2), np.array(extra)]) if extra else nodes


def _join_in(nodes: np.ndarray, edges: np.ndarray, safe: np.ndarray, window: Box) -> tuple[np.ndarray, np.ndarray]:
    """`join_pieces` on the nodes inside the window, the rest of the graph as it was."""
    x0, y0, x1, y1 = window
    inside = (nodes[:, 0] >= x0) & (nodes[:, 0] <= x1 - 1) & (nodes[:, 1] >= y0) & (nodes[:, 1] <= y1 - 1)
    ids = np.nonzero(inside)[0]
    if len(ids) < 2:
        return nodes, edges
    local_edges = _edges_within(edges, inside)
    joined, joined_edges = join_pieces(nodes[ids] - np.array([x0, y0]), local_edges, safe[y0:y1, x0:x1])
    new_ids = np.concatenate([ids, np.arange(len(nodes), len(nodes) + len(joined) - len(ids))])
    outside_edges = edges[~inside[edges].all(axis=1)] if len(edges) else edges
    out_nodes = np.vstack([nodes, joined[len(ids):] + np.array([x0, y0])])
    return out_nodes, np.vstack([outside_edges.reshape(-1, 2), new_ids[joined_edges].reshape(-1, 2)])


class FreeAreas:
    """The 4-connected free areas of a view, labelled once per repair: orphan seeding and the
    one-piece-per-area check both read them, so the whole view is labelled only once."""

    def __init__(self, safe: np.ndarray, min_px: int) -> None:
        self.safe = safe
        self.n, self.labels, stats, _ = cv2.connectedComponentsWithStats(safe.astype(np.uint8), connectivity=4)
        self.boxes = stats[:, :4]
        self.big = stats[:, cv2.CC_STAT_AREA] >= min_px
        self.big[0] = False
        self.min_px = min_px

    def _area_of(self, nodes: np.ndarray) -> np.ndarray:
        px = np.rint(nodes).astype(np.int64).reshape(-1, 2)
        return self.labels[px[:, 1], px[:, 0]]

    def seed_orphans(self, nodes: np.ndarray) -> np.ndarray:
        """`seed_orphan_components` for every big area without a node, each run on that area alone."""
        held = np.zeros(self.n, dtype=bool)
        held[self._area_of(nodes)] = True
        for k in np.nonzero(self.big & ~held)[0]:
            x, y, w, h = (int(v) for v in self.boxes[k])
            alone = self.labels[y : y + h, x : x + w] == k
            seeded = seed_orphan_components(np.zeros((0, 2)), alone, self.min_px)
            nodes = np.vstack([nodes.reshape(-1, 2), seeded + np.array([x, y])])
        return nodes

    def one_piece_each(self, nodes: np.ndarray, edges: np.ndarray) -> bool:
        """True when every free area of `min_px` or more holds exactly one graph piece."""
        if len(nodes) == 0:
            return not self.big.any()
        area = self._area_of(nodes)
        piece = piece_labels(len(nodes), edges)
        on_floor = area > 0
        pairs = np.unique(area[on_floor] * len(nodes) + piece[on_floor])
        per_area = np.bincount(pairs // len(nodes), minlength=self.n)
        return bool((per_area[self.big] == 1).all())


def _reattach(tps: list[TransitionPoint], remap: np.ndarray, origin: np.ndarray, nodes: np.ndarray,
              safe: np.ndarray, window: Box, k: int) -> list[TransitionPoint]:
    """Transition points with their waypoints re-indexed, attached again where the change reaches."""
    around = _grow(window, 8, safe.shape)
    out = []
    for tp in tps:
        x, y = tp.point[0] - origin[0], tp.point[1] - origin[1]
        kept = [int(remap[i]) for i in tp.attached if remap[i] >= 0]
        near = _in_box(x, y, around)
        if near or len(kept) < len(tp.attached) or not kept:
            kept = visible_waypoints(nodes, safe, x, y, k)
        out.append(TransitionPoint(tp.key, tp.neighbour, tp.point, kept))
    return out


def _canonical(edges: np.ndarray) -> np.ndarray:
    """Edges as sorted unique (i < j) rows, the pipeline's form."""
    e = np.sort(np.asarray(edges, dtype=np.int64).reshape(-1, 2), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    if len(e) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    key = np.unique(e[:, 0] * (int(e.max()) + 1) + e[:, 1])
    return np.stack([key // (int(e.max()) + 1), key % (int(e.max()) + 1)], axis=1)
