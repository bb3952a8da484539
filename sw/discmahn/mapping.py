"""What each camera does before any robot asks: gateways, transition points, waypoints.

`build_camera_graphs` runs the whole mapping for every camera of a layout in one process; each
camera only ever reads its own view (from `sources`), and the only thing neighbours exchange is
their gateway rectangles. The networked camera runs `build_camera_graph` for itself. The `map`
command (`map_command`) writes the result through `graphfile`.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

import cv2
import numpy as np
from numba import njit

from discmahn.clearance import check_room, grown_views
from discmahn.config import MappingOptions
from discmahn.console import progress_bar
from discmahn.errors import InputError
from discmahn.gateways import Gateway, Transition, all_transitions, camera_gateways
from discmahn.gng import GrowingNeuralGas
from discmahn.gng.backends import Backend, make_backend
from discmahn.layout import Layout
from discmahn.lineofsight import inflate_obstacles
from discmahn.sources import compose, views_from_map
from discmahn.waypoints import (
    CameraGraph, TransitionPoint, add_sight_edges, corner_waypoints, cover_with_witnesses, free_components,
    graph_components, join_pieces, pocket_centres, point_free, prune, seed_orphan_components, trim_waypoints,
    visible_waypoints,
)


def check_views(views: dict[int, np.ndarray], layout: Layout) -> None:
    """Every camera must have a view of its subview's size (one with no free space gets an empty graph)."""
    for cam in layout.cameras:
        view = views.get(cam.id)
        if view is None or view.shape != (cam.rect[3], cam.rect[2]):
            raise InputError(f"camera {cam.id} has no {cam.rect[2]}x{cam.rect[3]} view")


TRAIN_SIDE_PX = 160  # the paper trains GNG on 160x120 downscales of 640x480 views


def auto_scale(shape: tuple[int, int]) -> float:
    """The paper's training resolution for any view: its longer side about 160 px, never upscaled."""
    return min(1.0, TRAIN_SIDE_PX / max(shape))


def gng_samples(free_local: np.ndarray, scale: float | None) -> tuple[np.ndarray, float]:
    """Coordinates to train on, at `scale` of the view, and the factor that maps them back.

    Every block of the view that one downscaled pixel covers gives one sample if any pixel
    under it is free: its most interior free pixel, in downscaled coordinates. So a passage
    narrower than a block (a one-cell door) keeps its samples, and every sample maps back onto a
    free pixel of the view (a block that is only partly free is never averaged onto a wall).
    """
    scale = auto_scale(free_local.shape) if scale is None else scale
    ys, xs = np.nonzero(free_local)
    if scale >= 1.0 or len(xs) == 0:
        return np.stack([xs, ys], axis=1).astype(np.float64), 1.0
    factor = free_local.shape[1] / max(1, round(free_local.shape[1] * scale))
    depth = cv2.distanceTransform(np.pad(free_local, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1][ys, xs]
    block = (ys / factor).astype(np.int64) * (free_local.shape[1] + 1) + (xs / factor).astype(np.int64)
    first = _deepest_per_block(block, depth.astype(np.float64), int(block.max()) + 1)
    picked = np.stack([xs[first], ys[first]], axis=1).astype(np.float64)
    return (picked + 0.5) / factor - 0.5, factor


@njit(cache=True)
def _deepest_per_block(block: np.ndarray, depth: np.ndarray, blocks: int) -> np.ndarray:
    """Per block that holds a pixel, in block order, the index of its deepest pixel (the first in
    raster order among equals; the pixels come in raster order). One pass instead of sorting every
    free pixel by block and depth, which was a tenth of a 500-waypoint build."""
    best = np.full(blocks, -1, dtype=np.int64)
    for i in range(len(block)):
        b = block[i]
        if best[b] < 0 or depth[i] > depth[best[b]]:
            best[b] = i
    return best[best >= 0]


def training_epochs(opts: MappingOptions, samples: int) -> int:
    """The epochs one view trains for: `opts.epochs`, or fewer when `opts.growth_rounds` times the
    updates that grow every node (max_nodes x n_iter_before_neuron_added) fit in fewer passes
    (growth_rounds 0: always `opts.epochs`).

    Why: a node is added every n_iter_before_neuron_added updates, so once the nodes are all there
    further passes only settle them, and a small node budget (a few tens per view, to compare with
    another generator at its node count) is grown and settled long before 20 epochs of a view's
    samples: training it that long was most of the build. The paper's own case (1000 nodes on a
    160x120 view, 12,576 samples) needs 32 passes by this rule, so it keeps its 20.
    """
    grow = opts.params.max_nodes * opts.params.n_iter_before_neuron_added
    if opts.growth_rounds == 0:
        return opts.epochs
    return min(opts.epochs, max(1, math.ceil(opts.growth_rounds * grow / max(1, samples))))


def train_waypoints(
    free_local: np.ndarray, opts: MappingOptions, seed: int, backend: Backend,
    on_epoch: Callable[[int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """GNG nodes and edges for one view, in the view's local full-resolution pixels.

    A view with fewer free pixels than the GNG's start nodes gets those pixels as its nodes."""
    need = max(2, opts.params.n_start_nodes)
    samples, factor = gng_samples(free_local, opts.gng_scale)
    if len(samples) < need:  # a view with almost no free space: train at full size
        samples, factor = gng_samples(free_local, 1.0)
    if len(samples) < need:
        return samples.reshape(-1, 2), np.zeros((0, 2), dtype=np.int64)
    gng = GrowingNeuralGas(opts.params, epochs=training_epochs(opts, len(samples)), seed=seed, backend=backend)
    gng.fit(samples, on_epoch=(lambda e, s, m: on_epoch(e)) if on_epoch else None)
    nodes = (gng.nodes_ + 0.5) * factor - 0.5
    return nodes, gng.edges_.astype(np.int64)


def camera_seed(seed: int, cam_id: int) -> int:
    """A distinct, reproducible seed per camera."""
    return int(np.random.SeedSequence([seed, cam_id]).generate_state(1)[0])


def build_camera_graph(
    cam_id: int, free_local: np.ndarray, layout: Layout, transitions: list[Transition],
    opts: MappingOptions, backend: Backend, on_epoch: Callable[[int], None] | None = None,
    safe_local: np.ndarray | None = None,
) -> tuple[CameraGraph, dict]:
    """One camera's pruned waypoint graph with its transition points attached, and its stats.

    `safe_local` is the view once obstacles grow by the clearance (`clearance.grown_views`); without it
    the camera grows its own view's obstacles. Everything after is on that mask, which the
    CameraGraph keeps for the planners: snapping, path rebuilding and shortcutting.
    """
    cam = layout.camera(cam_id)
    safe = inflate_obstacles(free_local, opts.clearance) if safe_local is None else safe_local
    origin = np.array(cam.rect[:2], dtype=np.float64)
    local_points = [(t.point[0] - origin[0], t.point[1] - origin[1]) for t in transitions]
    corners = (corner_waypoints(safe, opts.corner_spacing, opts.corner_tolerance) if opts.corner_waypoints
               else np.zeros((0, 2)))
    capped = opts.max_waypoints is not None and opts.corner_waypoints
    pockets = capped and len(corners) >= opts.max_waypoints  # the corners alone fill the budget: pocket centres at once
    if pockets:
        corners = pocket_centres(safe)
    raw_nodes, nodes, edges = _budgeted(safe, corners, local_points, opts, camera_seed(opts.seed, cam_id), backend,
                                        on_epoch)
    if capped and not pockets and len(nodes) > opts.max_waypoints:
        # the corners and the join alone overflow the budget: pocket centres instead of corners
        pocket = _budgeted(safe, pocket_centres(safe), local_points, opts, camera_seed(opts.seed, cam_id), backend)
        if len(pocket[1]) < len(nodes):
            raw_nodes, nodes, edges = pocket
    tps = []
    for t, local in zip(transitions, local_points):
        attached = visible_waypoints(nodes, safe, *local, k=opts.attach_k)
        tps.append(TransitionPoint(t.key, t.b if t.a == cam_id else t.a, t.point, attached))
    graph = CameraGraph(cam_id, cam.rect, list(cam.neighbours), nodes + origin, edges, tps, safe.copy())
    stats = {
        "gng_nodes": len(raw_nodes),
        "waypoints": len(nodes),
        "edges": len(edges),
        "free_components": free_components(safe),
        "graph_components": graph_components(len(nodes), edges),
    }
    return graph, stats


TRIMMED_SIGHT_FACTOR = 2  # a trimmed graph's sight edges reach this times sight_k nearest waypoints
TRIM_ROUNDS = 3  # with a waypoint budget, the times a camera thins its GNG nodes when the join overflows it
THIN_OVERSHOOT = 1.25  # ... each thinning drops this times the overflow (fewer GNG nodes leave more blind spots)



def _budgeted(safe: np.ndarray, corners: np.ndarray, local_points: list[tuple[float, float]], opts: MappingOptions,
              seed: int, backend: Backend, on_epoch: Callable[[int], None] | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The GNG nodes, waypoints and edges of a view from its GNG and these corners; with
    `opts.max_waypoints`, the GNG gets what the corners leave of it, and a join that overflows it is
    trimmed back (`_waypoints`, `trimmed`). Only should the trim find too few nodes it can take
    (every one a cut vertex or a pixel's only sight) is the GNG thinned (`_thin`, at most
    TRIM_ROUNDS times, by THIN_OVERSHOOT times the overflow) and the stages after it run again: on
    the shared ROS maps at clearance 3 and 6 the trim always reaches the cap."""
    if opts.max_waypoints is not None:
        opts = replace(opts, params=replace(opts.params, max_nodes=max(opts.params.n_start_nodes,
                                                                       opts.max_waypoints - len(corners))))
    raw_nodes, raw_edges = train_waypoints(safe, opts, seed, backend, on_epoch)
    nodes, edges = _waypoints(raw_nodes, raw_edges, corners, safe, local_points, opts)
    for _ in range(TRIM_ROUNDS if opts.max_waypoints is not None else 0):
        surplus = len(nodes) - opts.max_waypoints
        if surplus <= 0 or len(raw_nodes) <= opts.params.n_start_nodes:
            break
        raw_nodes, raw_edges = _thin(raw_nodes, raw_edges, corners,
                                     min(math.ceil(THIN_OVERSHOOT * surplus), len(raw_nodes) - opts.params.n_start_nodes))
        nodes, edges = _waypoints(raw_nodes, raw_edges, corners, safe, local_points, opts)
    return raw_nodes, nodes, edges


def _waypoints(raw_nodes: np.ndarray, raw_edges: np.ndarray, corners: np.ndarray, safe: np.ndarray,
               local_points: list[tuple[float, float]], opts: MappingOptions) -> tuple[np.ndarray, np.ndarray]:
    """A camera's waypoints and edges from its GNG and its corners: pruned, every sizeable free area
    seeded, transition points no waypoint sees made waypoints, blind spots covered, sight edges
    added and the pieces joined (local coordinates); with `opts.max_waypoints`, trimmed to it
    (`trimmed`, among the GNG's nodes) when the join overflows it."""
    nodes, edges = prune(raw_nodes, raw_edges, safe)
    gng = len(nodes)
    nodes = seed_orphan_components(nodes, safe, opts.min_component_px)
    nodes = np.vstack([nodes.reshape(-1, 2), corners.reshape(-1, 2)])
    # a transition point that no waypoint sees (a narrow gap) becomes a waypoint itself
    unseen = [p for p in local_points if point_free(safe, *p) and not visible_waypoints(nodes, safe, *p, k=1)]
    if unseen:
        nodes = np.vstack([nodes.reshape(-1, 2), np.array(unseen)])
    nodes, witness = cover_with_witnesses(nodes, safe)
    # sight edges before the join too: corner waypoints have no GNG edges, and joined alone each
    # would be a piece of its own, walked to along the grid with waypoints at every turn
    edges = add_sight_edges(nodes, edges, safe, opts.sight_k)
    before = len(nodes)
    nodes, edges = join_pieces(nodes, edges, safe)
    if opts.max_waypoints is not None and len(nodes) > opts.max_waypoints:
        nodes, edges, _ = trimmed(nodes, edges, safe, witness, np.arange(len(nodes)) < gng, local_points, opts)
    elif len(nodes) > before:
        edges = add_sight_edges(nodes, edges, safe, opts.sight_k)
    return nodes, edges


def trimmed(nodes: np.ndarray, edges: np.ndarray, safe: np.ndarray, witness: np.ndarray, removable: np.ndarray,
            local_points: list[tuple[float, float]], opts: MappingOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The graph without as many of its `removable` nodes as it has over `opts.max_waypoints`, each
    keeping the pieces and every pixel's sight of a waypoint (`trim_waypoints`), then its sight
    edges to TRIMMED_SIGHT_FACTOR times sight_k nearest; and which nodes it kept. The waypoints a
    transition point attaches to stay.
    Why: a capped build whose join overflows the cap thinned the GNG and ran the cover and the join
    again, a pass each time (two or three on the depot), as the join's waypoints cannot be foreseen;
    and a repair's relearned region may overflow it too. Why the wider sight edges: the trim takes
    the most crowded nodes, the ones routes ran straight through; reaching twice as many
    neighbours, the depot's mean route after shortcut at clearance 3 went 0.9557-0.9610 -> 0.9541-0.9601
    on query seeds 0-2 (SWAGGER 0.9573-0.9612) for about 5 ms."""
    removable = np.array(removable, dtype=bool)
    for p in local_points:
        removable[visible_waypoints(nodes, safe, *p, k=opts.attach_k)] = False
    kept = trim_waypoints(nodes, edges, safe, witness, removable, len(nodes) - opts.max_waypoints)
    index = np.cumsum(kept) - 1
    edges = index[edges[kept[edges].all(axis=1)]].reshape(-1, 2)
    return nodes[kept], add_sight_edges(nodes[kept], edges, safe, TRIMMED_SIGHT_FACTOR * opts.sight_k), kept


def _thin(raw_nodes: np.ndarray, raw_edges: np.ndarray, corners: np.ndarray, drop: int) -> tuple[np.ndarray, np.ndarray]:
    """The GNG nodes without the `drop` ones nearest another GNG node or corner, and their edges
    re-indexed. Why the nearest: a node beside another adds the least a route could snap to or
    turn at, and thinning the trained GNG costs the stages after it, not a second training."""
    both = np.vstack([raw_nodes.reshape(-1, 2), corners.reshape(-1, 2)])
    gap = np.hypot(*(raw_nodes[:, None, :] - both[None, :, :]).transpose(2, 0, 1))
    gap[np.arange(len(raw_nodes)), np.arange(len(raw_nodes))] = np.inf
    keep = np.ones(len(raw_nodes), dtype=bool)
    keep[np.argsort(gap.min(axis=1), kind="stable")[:drop]] = False
    index = np.cumsum(keep) - 1
    edges = raw_edges[keep[raw_edges].all(axis=1)] if len(raw_edges) else raw_edges
    return raw_nodes[keep], index[edges]


def build_camera_graphs(
    views: dict[int, np.ndarray] | np.ndarray, layout: Layout, opts: MappingOptions = MappingOptions(),
    backend: str | Backend = "cpu", progress: bool = False,
) -> tuple[list[CameraGraph], dict[tuple[int, int], list[Transition]], list[dict]]:
    """Map every camera of the layout from its own view (or crops of one global map): graphs,
    the agreed transitions, and per-camera stats."""
    if isinstance(views, np.ndarray):
        views = views_from_map(views, layout)
    check_views(views, layout)
    safe_views = grown_views(views, layout, compose(views, layout), opts.clearance)
    check_room(safe_views, opts.min_component_px, opts.clearance)
    gateways = exchange_gateways(safe_views, layout, opts)
    transitions = all_transitions(layout, gateways)
    kernel = make_backend(backend) if isinstance(backend, str) else backend
    graphs, stats = [], []
    try:
        with progress_bar(progress) as bar:
            for cam in layout.cameras:
                task = bar.add_task(f"camera {cam.id} GNG", total=opts.epochs) if bar else None
                mine = [t for pair, ts in transitions.items() if cam.id in pair for t in ts]
                g, s = build_camera_graph(
                    cam.id, views[cam.id], layout, mine, opts, kernel,
                    (lambda e, task=task: bar.update(task, completed=e)) if bar else None, safe_views[cam.id],
                )
                if bar:  # training may end before opts.epochs (training_epochs)
                    bar.update(task, completed=opts.epochs)
                graphs.append(g)
                stats.append(s)
    finally:
        if isinstance(backend, str):  # ours to stop (a simulator); a caller's backend stays open
            kernel.close()
    return graphs, transitions, stats


def exchange_gateways(views: dict[int, np.ndarray], layout: Layout, opts: MappingOptions) -> dict[int, dict[int, list[Gateway]]]:
    """Each camera's gateways toward each neighbour, computed from its own (planning) view only."""
    out = {}
    for cam in layout.cameras:
        out[cam.id] = camera_gateways(views[cam.id], layout, cam.id, border_width(layout, cam.id, opts))
    return out


def border_width(layout: Layout, cam_id: int, opts: MappingOptions) -> int:
    """The configured border, or by default as deep as the camera's deepest overlap."""
    if opts.border is not None:
        return opts.border
    cam = layout.camera(cam_id)
    depths = [1]
    for nb in cam.neighbours:
        o = layout.overlap(cam_id, nb)
        depths.append(min(o[2], o[3]))
    return max(depths)
