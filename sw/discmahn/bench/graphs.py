"""`discmahn-soc bench graphs`: how faithful the waypoint graphs are to free space, per map.

Every shared Moving AI map (at `--cell-px`) and every shared ROS map (cropped to its mapped area)
is mapped by a grid of cameras; per map: the graphs' nodes and edges, the graph pieces in each free
area of each view (1 is the promise), random start/goal pairs in one free area solved by D-A* and
the cached variant, the mean and 95th-percentile length over the exact 8-connected optimum before
and after line-of-sight shortcutting (D-A*), and the build time. The build time is shown beside
the GNG training alone, measured on the same views in the same run, as the baseline.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from discmahn import cliargs
from discmahn.bench.scenarios import evaluate, map_cameras, mapped_area, random_queries
from discmahn.console import print_table
from discmahn.errors import InputError
from discmahn.gng import GngParams, GrowingNeuralGas
from discmahn.gng.backends import make_backend
from discmahn.layout import grid_layout
from discmahn.clearance import grown_views
from discmahn.config import CameraGrid, MappingOptions
from discmahn.mapping import camera_seed, gng_samples, training_epochs
from discmahn.sources import compose, views_from_map
from discmahn.occupancy import load_movingai, load_ros_map
from discmahn.paths import shared_data
from discmahn.planning.planners import Planners
from discmahn.waypoints import pieces_per_area

PLANNERS = ("dastar", "cached")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("graphs", help="per map: nodes, edges, pieces per free area, success, route ratios, "
                                             "build time")
    p.add_argument("--movingai", type=Path, nargs="*", help="Moving AI .map files (default: every shared one)")
    p.add_argument("--ros-map", type=Path, nargs="*", help="ROS map YAMLs (default: every shared one)")
    p.add_argument("--cell-px", type=int, default=4, help="pixels per Moving AI cell")
    grid, opts = CameraGrid(), MappingOptions()
    p.add_argument("--grid", type=cliargs.grid, default=(grid.rows, grid.cols), help="RxC cameras")
    p.add_argument("--clearance", type=cliargs.finite, default=opts.clearance, help="robot radius in px kept from obstacles")
    p.add_argument("--pairs", type=int, default=50, help="random start/goal pairs per map")
    p.add_argument("--epochs", type=int, default=opts.epochs)
    cliargs.graph_shape_flags(p, opts)
    size = p.add_mutually_exclusive_group()
    size.add_argument("--max-nodes", type=int, default=opts.params.max_nodes, help="GNG nodes per camera at most")
    size.add_argument("--nodes", type=int, help="waypoints for the whole map at most: the mix of GNG nodes and "
                                              "corner outline that fits and routes best on pairs of a seed of its "
                                              "own (to compare with another generator at its node count)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=run)


def maps(args: argparse.Namespace) -> list[tuple[str, np.ndarray]]:
    """(name, free mask) of every map to measure."""
    if args.cell_px < 1:
        raise InputError(f"--cell-px must be at least 1, got {args.cell_px}")
    data = shared_data()
    mai = args.movingai if args.movingai is not None else sorted((data / "movingai").glob("*.map"))
    ros = args.ros_map if args.ros_map is not None else sorted((data / "rosmaps").glob("*/*.yaml"))
    out = [(f"{p.stem} @{args.cell_px}px", load_movingai(p, args.cell_px)) for p in mai]
    out += [(p.parent.name if p.name == "map.yaml" else p.stem, mapped_area(load_ros_map(p).free)) for p in ros]
    if not out:
        raise InputError("no maps to measure")
    return out


def gng_seconds(free: np.ndarray, grid: tuple[int, int], opts: MappingOptions) -> float:
    """The baseline: the GNG training alone on every planning view, as the mapping trains it."""
    layout = grid_layout((free.shape[1], free.shape[0]), grid[0], grid[1])
    views = views_from_map(free, layout)
    views = grown_views(views, layout, compose(views, layout), opts.clearance)
    backend = make_backend("cpu")
    began = time.perf_counter()
    for cam in layout.cameras:
        samples, _ = gng_samples(views[cam.id], opts.gng_scale)
        if len(samples) >= opts.params.n_start_nodes:
            GrowingNeuralGas(opts.params, epochs=training_epochs(opts, len(samples)), seed=camera_seed(opts.seed, cam.id),
                             backend=backend).fit(samples)
    return time.perf_counter() - began


NODES_TOLERANCE = 1.5  # with --nodes and no --corner-tolerance, the corner outlines' tolerance (px)


@dataclass(frozen=True)
class Budget:
    """How a map's waypoints are made: GNG nodes per camera (at most), the corners' spacing or
    outline tolerance, the waypoints per camera at most (None: no cap), and what choosing them cost
    outside the timed build (seconds)."""

    gng_nodes: int
    corner_spacing: int
    corner_tolerance: float
    max_waypoints: int | None = None
    choose_s: float = 0.0


def node_budget(args: argparse.Namespace, free: np.ndarray) -> Budget:
    """--max-nodes, --corner-spacing and --corner-tolerance as given, or for --nodes (waypoints for
    the whole map at most) a budget each camera keeps within its own build (`MappingOptions.max_waypoints`,
    --nodes over the cameras): its GNG gets what its corners leave, and when the join overflows it
    the GNG is thinned and the stages after it rerun, so nothing is chosen by untimed builds and the
    build time is all it takes to get a graph at that count. The corners' outline tolerance is
    --corner-tolerance or NODES_TOLERANCE.

    Why 1.5 px: the previous rule built every mix of tolerance (0.7-3 px) and GNG count and kept the
    one that routed best on pairs of its own seed, which cost 1-7 s a map against SWAGGER's 0.06-0.5 s
    build; with the budget kept in the build, 1.5 px was within 0.0035 of the best of 1, 1.5 and 2 px
    (mean route after shortcut, 200 pairs of query seeds 1 and 2, AWS warehouse and depot at
    clearance 3 and 6, turtlebot3 world at 3) and the best in 5 of those 10.
    """
    if getattr(args, "nodes", None) is None:
        return Budget(args.max_nodes, args.corner_spacing, args.corner_tolerance)
    if args.nodes < 1:
        raise InputError(f"--nodes must be at least 1, got {args.nodes}")
    began = time.perf_counter()
    per_camera = max(1, args.nodes // (args.grid[0] * args.grid[1]))
    tolerance = args.corner_tolerance if args.corner_tolerance > 0 or not args.corner_waypoints else NODES_TOLERANCE
    return Budget(max(GngParams().n_start_nodes, per_camera), args.corner_spacing, tolerance, per_camera,
                  time.perf_counter() - began)


def mapping_options(args: argparse.Namespace, budget: Budget) -> MappingOptions:
    return MappingOptions(epochs=args.epochs, params=GngParams(max_nodes=budget.gng_nodes), seed=args.seed,
                          clearance=args.clearance, sight_k=args.sight_k, corner_waypoints=args.corner_waypoints,
                          corner_spacing=budget.corner_spacing, corner_tolerance=budget.corner_tolerance,
                          max_waypoints=budget.max_waypoints)


def measure(name: str, free: np.ndarray, args: argparse.Namespace) -> dict:
    """One map's row of the table (pieces/area: the most graph pieces any free area of any view holds)."""
    budget = node_budget(args, free)
    opts = mapping_options(args, budget)
    began = time.perf_counter()
    safe, graphs = map_cameras(free, args.grid, None, 20, opts, progress=False)  # (compiled code warmed in run)
    build = time.perf_counter() - began
    pieces = [p for g in graphs for p in pieces_per_area(g, opts.min_component_px)]
    doc = evaluate(Planners.from_cameras(graphs), safe, random_queries(safe, args.pairs, args.seed), names=PLANNERS)
    dastar = doc["planners"]["dastar"]
    return {
        "map": name, "size": [int(free.shape[1]), int(free.shape[0])], "gng_nodes_per_camera": budget.gng_nodes,
        "corner_spacing": budget.corner_spacing, "corner_tolerance": budget.corner_tolerance,
        "max_waypoints_per_camera": budget.max_waypoints, "choose_s": budget.choose_s,
        "build_choose_s": build + budget.choose_s,
        "nodes": sum(len(g.waypoints) for g in graphs), "edges": sum(len(g.edges) for g in graphs),
        "free_areas": len(pieces), "max_pieces_per_area": max(pieces, default=0),
        "mean_pieces_per_area": float(np.mean(pieces)) if pieces else 0.0,
        "pairs": doc["feasible"], **{f"solved_{n}": doc["planners"][n]["solved"] for n in PLANNERS},
        "mean_ratio": dastar["mean_ratio"], "p95_ratio": dastar["p95_ratio"],
        "mean_ratio_shortcut": dastar["mean_ratio_shortcut"], "p95_ratio_shortcut": dastar["p95_ratio_shortcut"],
        "build_s": build, "gng_s": gng_seconds(free, args.grid, opts),
    }


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


WARM_CAP = 8  # the warm-up's waypoints per camera with --nodes: its join overflows it, so the trim runs


def warm_up(args: argparse.Namespace) -> None:
    """One untimed build of a small room with a pillar and walls, with the corners the maps get and,
    with --nodes, a cap its join overflows (WARM_CAP: the trim, pocket centres and thinning all
    run), so the first map's build time does not carry the loading of numba's compiled functions
    (as a comparison with another tool warms its JIT too; without the cap the trim's loading, about
    10 ms, fell in the turtlebot3 world's 20 ms build)."""
    room = np.ones((48, 48), dtype=bool)
    room[20:28, 20:28] = False
    room[4:16, 8] = room[32:44, 40] = room[8, 30:44] = False  # walls with nooks behind them
    budget = node_budget(args, room)
    opts = MappingOptions(epochs=1, clearance=min(args.clearance, 2.0), sight_k=args.sight_k,
                          corner_waypoints=args.corner_waypoints, corner_spacing=budget.corner_spacing,
                          corner_tolerance=budget.corner_tolerance,
                          max_waypoints=None if budget.max_waypoints is None else WARM_CAP)
    map_cameras(room, (2, 2), None, 8, opts, progress=False)


def run(args: argparse.Namespace) -> int:
    named = maps(args)
    warm_up(args)
    rows = [measure(name, free, args) for name, free in named]
    if args.json:
        print(json.dumps({"clearance": args.clearance, "grid": list(args.grid), "nodes": args.nodes,
                          "max_nodes": args.max_nodes if args.nodes is None else None, "maps": rows}))
        return 0
    size = f"at most {args.max_nodes} GNG nodes" if args.nodes is None else f"{args.nodes} waypoints per map"
    print_table(f"waypoint graphs, {args.grid[0]}x{args.grid[1]} cameras, {size}, "
                f"clearance {args.clearance:g} px, "
                f"{args.pairs} random pairs per map (D-A* length / 8-connected optimum)",
                ["map", "nodes", "edges", "areas", "pieces/area", "D-A*", "cached", "mean", "p95", "mean sc", "p95 sc",
                 "build s", "build/GNG"],
                [[r["map"], r["nodes"], r["edges"], r["free_areas"], r["max_pieces_per_area"],
                  *(_fmt(r[k]) for k in ("solved_dastar", "solved_cached", "mean_ratio", "p95_ratio",
                                         "mean_ratio_shortcut", "p95_ratio_shortcut")),
                  f"{r['build_s']:.2f}", f"{r['build_s'] / max(r['gng_s'], 1e-9):.2f}"] for r in rows], width=160)
    return 0
