"""What each camera does before any robot asks: occupancy, gateways, transition points, waypoints.

`build_camera_graphs` runs the whole mapping for every camera of a layout in one process; each
camera only ever reads its own subview, and the only thing neighbours exchange is their gateway
rectangles. `discmahn-soc map` (here) writes the result as graph.json, GraphML and a PNG.
"""
from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from discmahn import cliargs
from discmahn.bench.report import progress_bar
from discmahn.clearance import check_room, grown_views
from discmahn.errors import InputError
from discmahn.gateways import Gateway, Transition, all_transitions, camera_gateways
from discmahn.gng import GngParams, GrowingNeuralGas
from discmahn.gng.backends import Backend, make_backend
from discmahn.gng.estimator import check_params
from discmahn.layout import Layout, Rect, builtin_layout, grid_layout, load_layout
from discmahn.lineofsight import inflate_obstacles
from discmahn.waypoints import (
    CameraGraph, TransitionPoint, free_components, graph_components, join_pieces, point_free, prune,
    seed_orphan_components, to_networkx, visible_waypoints,
)

GRAPH_VERSION = 1


@dataclass(frozen=True)
class MappingOptions:
    """Everything that shapes the graphs besides the map and the layout."""

    epochs: int = 20
    params: GngParams = field(default_factory=GngParams)
    seed: int = 0
    border: int | None = None  # None: as wide as each overlap
    clearance: float = 0.0  # robot radius in pixels
    gng_scale: float | None = None  # None: views shrink to ~160 px across, as the paper's 25% of 640x480
    attach_k: int = 6  # waypoints each transition point joins (nearest it can see)
    min_component_px: int = 64  # free components at least this big get a waypoint

    def __post_init__(self) -> None:
        """Refuse bad options at once, before any view is rendered or segmented."""
        check_params(self.params)
        for name, value, low in (("epochs", self.epochs, 0), ("border", self.border, 1),
                                 ("clearance", self.clearance, 0), ("attach_k", self.attach_k, 1),
                                 ("min_component_px", self.min_component_px, 1)):
            if value is not None and value < low:
                raise InputError(f"{name} must be at least {low}, got {value}")
        if self.gng_scale is not None and not self.gng_scale > 0:
            raise InputError(f"gng_scale must be positive, got {self.gng_scale}")


def crop(free: np.ndarray, rect: Rect) -> np.ndarray:
    x0, y0, w, h = rect
    return free[y0 : y0 + h, x0 : x0 + w]


def views_from_map(free: np.ndarray, layout: Layout) -> dict[int, np.ndarray]:
    """Each camera's own subview of a global occupancy map."""
    layout.check_map(free.shape[1], free.shape[0])
    return {cam.id: crop(free, cam.rect).copy() for cam in layout.cameras}


def views_from_image(image: np.ndarray, layout: Layout) -> dict[int, np.ndarray]:
    """Each camera turns its own part of the image into occupancy (mean shift + histogram)."""
    from discmahn.occupancy import from_image

    layout.check_map(image.shape[1], image.shape[0])
    return {cam.id: from_image(crop(image, cam.rect)) for cam in layout.cameras}


def compose(views: dict[int, np.ndarray], layout: Layout) -> np.ndarray:
    """The global occupancy map: a pixel is free when every camera that sees it says so."""
    w, h = layout.map_size
    free = np.ones((h, w), dtype=bool)
    seen = np.zeros((h, w), dtype=bool)
    for cam in layout.cameras:
        x0, y0, cw, ch = cam.rect
        free[y0 : y0 + ch, x0 : x0 + cw] &= views[cam.id]
        seen[y0 : y0 + ch, x0 : x0 + cw] = True
    return free & seen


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
    order = np.lexsort((-depth, block))  # per block, the deepest free pixel first (then raster order)
    first = order[np.r_[True, block[order][1:] != block[order][:-1]]]
    picked = np.stack([xs[first], ys[first]], axis=1).astype(np.float64)
    return (picked + 0.5) / factor - 0.5, factor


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
    gng = GrowingNeuralGas(**asdict(opts.params), epochs=opts.epochs, seed=seed, backend=backend)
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
    raw_nodes, raw_edges = train_waypoints(safe, opts, camera_seed(opts.seed, cam_id), backend, on_epoch)
    nodes, edges = prune(raw_nodes, raw_edges, safe)
    nodes = seed_orphan_components(nodes, safe, opts.min_component_px)
    origin = np.array(cam.rect[:2], dtype=np.float64)
    local_points = [(t.point[0] - origin[0], t.point[1] - origin[1]) for t in transitions]
    # a transition point that no waypoint sees (a narrow gap) becomes a waypoint itself
    unseen = [p for p in local_points if point_free(safe, *p) and not visible_waypoints(nodes, safe, *p, k=1)]
    if unseen:
        nodes = np.vstack([nodes.reshape(-1, 2), np.array(unseen)])
    nodes, edges = join_pieces(nodes, edges, safe)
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


# ---- outputs -------------------------------------------------------------------------------

def graph_document(graphs: list[CameraGraph], transitions: dict, stats: list[dict], meta: dict) -> dict:
    """The graph.json document (see the README for its fields)."""
    cams = []
    for g, s in zip(graphs, stats):
        cams.append({
            "id": g.id,
            "subview": list(g.subview),
            "neighbours": g.neighbours,
            "waypoints": g.waypoints.tolist(),
            "edges": g.edges.tolist(),
            "transition_points": [
                {"neighbour": tp.neighbour, "point": list(tp.point), "key": tp.key, "attached": tp.attached}
                for tp in g.transition_points
            ],
            "graphml": f"camera_{g.id}.graphml",
            "stats": s,
        })
    trans = [
        {"key": t.key, "cameras": [t.a, t.b], "region": list(t.region), "point": list(t.point)}
        for ts in transitions.values() for t in ts
    ]
    clearance = meta.get("options", {}).get("clearance", 0.0)
    return {"version": GRAPH_VERSION, "clearance": clearance, **meta, "cameras": cams, "transitions": trans}


def planning_occupancy(graphs: list[CameraGraph], shape: tuple[int, int]) -> np.ndarray:
    """The global mask the planners use: free where every camera seeing the pixel keeps it free
    once its obstacles grew by the clearance (each CameraGraph holds that view)."""
    free = np.ones(shape, dtype=bool)
    seen = np.zeros(shape, dtype=bool)
    for g in graphs:
        x0, y0, w, h = g.subview
        free[y0 : y0 + h, x0 : x0 + w] &= g.free
        seen[y0 : y0 + h, x0 : x0 + w] = True
    return free & seen


def write_outputs(out: Path, free: np.ndarray, graphs: list[CameraGraph], transitions: dict,
                  stats: list[dict], meta: dict) -> Path:
    """graph.json, occupancy.png, one GraphML per camera and map.png into `out`."""
    import networkx as nx

    from discmahn.plots import plot_map

    out.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out / "occupancy.png"), free.astype(np.uint8) * 255)
    cv2.imwrite(str(out / "planning.png"), planning_occupancy(graphs, free.shape).astype(np.uint8) * 255)
    files = {"occupancy": "occupancy.png", "planning_occupancy": "planning.png"}
    doc = graph_document(graphs, transitions, stats, {**files, **meta})
    path = out / "graph.json"
    path.write_text(json.dumps(doc, indent=1) + "\n")
    for g in graphs:
        nx.write_graphml(to_networkx(g), out / f"camera_{g.id}.graphml")
    plot_map(free, graphs, transitions, out / "map.png")
    return path


def read_graphs(path: str | Path) -> tuple[np.ndarray, list[CameraGraph], dict]:
    """graph.json back into CameraGraphs, with the occupancy the planners use (the obstacles grown
    by the clearance: `planning_occupancy`, or `occupancy` in files written before it existed)."""
    path = Path(path)
    if path.is_dir():
        path = path / "graph.json"
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable graph.json ({exc})") from None
    image = path.parent / doc.get("planning_occupancy", doc.get("occupancy", "occupancy.png"))
    img = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{image}: cannot read the occupancy image")
    free = img > 127
    graphs = []
    try:
        for c in doc["cameras"]:
            rect = tuple(c["subview"])
            tps = [TransitionPoint(t["key"], t["neighbour"], tuple(t["point"]), list(t.get("attached", [])))
                   for t in c["transition_points"]]
            graphs.append(CameraGraph(
                c["id"], rect, list(c["neighbours"]), np.array(c["waypoints"], dtype=np.float64).reshape(-1, 2),
                np.array(c["edges"], dtype=np.int64).reshape(-1, 2), tps, crop(free, rect).copy(),
            ))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: malformed graph.json ({exc})") from None
    return free, graphs, doc


# ---- the `map` command ---------------------------------------------------------------------

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("map", help="occupancy, gateways, transition points and waypoint graphs for every camera")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--builtin", action="store_true", help="the built-in warehouse (seeded)")
    src.add_argument("--image", type=Path, help="an overhead camera image (PNG/JPEG) of the whole area")
    src.add_argument("--ros-map", type=Path, help="a ROS map_server YAML")
    src.add_argument("--movingai", type=Path, help="a Moving AI .map grid (with --cell-px)")
    p.add_argument("--cell-px", type=int, default=8, help="pixels per Moving AI cell")
    p.add_argument("--ground-truth", action="store_true",
                   help="with --builtin: use the generated occupancy instead of rendering camera images")
    lay = p.add_mutually_exclusive_group()
    lay.add_argument("--grid", type=cliargs.grid, help="RxC cameras (default 3x3)")
    lay.add_argument("--layout", type=Path, help="a layout TOML file")
    p.add_argument("--view", type=cliargs.size, help="WxH of each view (default: sized to cover the map)")
    p.add_argument("--overlap", type=int, default=20, help="pixels neighbouring views share")
    p.add_argument("--border", type=int, help="gateway border width in px (default: the overlap)")
    p.add_argument("--clearance", type=float, default=0.0, help="robot radius in px kept from obstacles")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--max-nodes", type=int, default=1000)
    p.add_argument("--gng-scale", type=float, help="train GNG on this downscale of each view "
                   "(default: longer side ~160 px, the paper's 25%% of 640x480)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", choices=["cpu", "model", "rtl"], default="cpu")
    p.add_argument("--out", type=Path, default=Path("out/map"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def load_views(args: argparse.Namespace) -> tuple[dict[int, np.ndarray], Layout, dict, np.ndarray | None]:
    """Each camera's occupancy view for the chosen source and layout, a description of the source
    for graph.json, and the camera image when one was rendered. Images are turned into occupancy
    by each camera on its own crop."""
    from discmahn import occupancy

    if args.builtin:
        from discmahn.envgen import warehouse

        rows, cols = args.grid or (3, 3)
        view = args.view or (640, 480)
        layout = load_layout(args.layout) if args.layout else builtin_layout(rows, cols, view, args.overlap)
        truth = warehouse(rows, cols, view, args.overlap, seed=args.seed)
        desc = {"kind": "builtin", "seed": args.seed, "rendered": not args.ground_truth}
        if args.ground_truth:
            return views_from_map(truth, layout), layout, desc, None
        from discmahn.render import render_camera_image

        image = render_camera_image(truth, seed=args.seed)
        views = views_from_image(image, layout)
        desc["iou_vs_ground_truth"] = round(occupancy.iou(compose(views, layout), truth), 4)
        return views, layout, desc, image
    if args.image:
        image = occupancy.read_image(args.image)
        layout = _layout_for(args, image.shape[1], image.shape[0])
        return views_from_image(image, layout), layout, {"kind": "image", "path": str(args.image)}, None
    if args.ros_map:
        free = occupancy.load_ros_map(args.ros_map).free
        desc = {"kind": "ros_map", "path": str(args.ros_map)}
    else:
        if args.cell_px < 1:
            raise InputError(f"--cell-px must be at least 1, got {args.cell_px}")
        free = occupancy.load_movingai(args.movingai, args.cell_px)
        desc = {"kind": "movingai", "path": str(args.movingai), "cell_px": args.cell_px}
    layout = _layout_for(args, free.shape[1], free.shape[0])
    return views_from_map(free, layout), layout, desc, None


def _layout_for(args: argparse.Namespace, width: int, height: int) -> Layout:
    if args.layout:
        return load_layout(args.layout)
    rows, cols = args.grid or (3, 3)
    return grid_layout((width, height), rows, cols, args.view, args.overlap)


def run(args: argparse.Namespace) -> int:
    opts = MappingOptions(
        epochs=args.epochs, params=GngParams(max_nodes=args.max_nodes), seed=args.seed,
        border=args.border, clearance=args.clearance, gng_scale=args.gng_scale,
    )
    views, layout, source, image = load_views(args)
    free = compose(views, layout)
    graphs, transitions, stats = build_camera_graphs(views, layout, opts, args.backend, progress=not args.quiet)
    meta = {
        "map_size": [int(free.shape[1]), int(free.shape[0])],
        "source": source,
        "options": {**asdict(opts), "params": asdict(opts.params)},
    }
    path = write_outputs(args.out, free, graphs, transitions, stats, meta)
    if image is not None:
        cv2.imwrite(str(args.out / "camera_image.png"), image)
        print(f"rendered camera image: {args.out / 'camera_image.png'} "
              f"(occupancy IoU vs ground truth {source['iou_vs_ground_truth']})")
    for g, s in zip(graphs, stats):
        print(f"camera {g.id}: {s['waypoints']} waypoints, {s['edges']} edges, "
              f"{len(g.transition_points)} transition points, "
              f"{s['graph_components']} graph / {s['free_components']} free components")
    print(f"wrote {path} and {args.out / 'map.png'}")
    return 0
