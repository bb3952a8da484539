"""`discmahn-soc bench scenarios`: Moving AI scenarios on their map, scaled to camera pixels, or
random pairs on a ROS map.

The map is drawn at `--cell-px` pixels per cell (a ROS map as it is), split into a grid of cameras
and mapped with the mapping pipeline (GNG waypoints, `--clearance`); each scenario's start and goal
are the centres of their cells. Per planner, over the queries whose start and goal share a free
area once obstacles grow by the clearance: the share solved, and the path length over the optimum
(the scenario's 8-connected optimum times cell-px; for random pairs the exact 8-connected optimum
on the grown pixel grid), before and after line-of-sight shortcutting on the grown map.
`--clearance corridor` runs the scenarios at half the narrowest corridor they pass through
(`clearance.corridor_clearance`), measured on the map, so every scenario with a path keeps one.
"""
from __future__ import annotations

import argparse
import heapq
import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numba import njit

from discmahn import cliargs
from discmahn.clearance import corridor_clearance
from discmahn.console import print_table, progress_bar
from discmahn.errors import InputError, PlanningError
from discmahn.gng.params import GngParams
from discmahn.layout import grid_layout
from discmahn.config import CameraGrid, MappingOptions
from discmahn.graphfile import planning_occupancy
from discmahn.mapping import build_camera_graphs
from discmahn.occupancy import load_movingai, load_ros_map
from discmahn.planning.path import polyline_length, shortcut
from discmahn.planning.planners import PLANNERS, Planners


@dataclass(frozen=True)
class Scenario:
    """One row of a .scen file, in cells (x = column, y = row)."""

    start: tuple[int, int]
    goal: tuple[int, int]
    optimal: float


def load_scenarios(path: str | Path, map_size: tuple[int, int] | None = None) -> list[Scenario]:
    """The rows of a Moving AI .scen file (version 1); `map_size` (w, h) checks the rows' sizes."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not lines or not lines[0].strip().lower().startswith("version"):
        raise InputError(f"{path}: not a Moving AI scenario file (no 'version' line)")
    out = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split("\t")
        try:
            w, h, sx, sy, gx, gy = (int(v) for v in f[2:8])
            optimal = float(f[8])
        except (IndexError, ValueError):
            raise InputError(f"{path}:{number}: malformed scenario row") from None
        if map_size is not None and (w, h) != tuple(map_size):
            raise InputError(f"{path}:{number}: scenario is for a {w}x{h} map, the map is {map_size[0]}x{map_size[1]}")
        out.append(Scenario((sx, sy), (gx, gy), optimal))
    if not out:
        raise InputError(f"{path}: no scenarios")
    return out


def spread(items: list, limit: int | None) -> list:
    """At most `limit` items evenly spread over the list (scenario files are sorted by length)."""
    if limit is None or limit >= len(items):
        return items
    if limit < 1:
        raise InputError(f"--limit must be at least 1, got {limit}")
    return [items[int(i)] for i in np.linspace(0, len(items) - 1, limit).round()]


def cell_centre(cell: tuple[int, int], cell_px: int) -> tuple[float, float]:
    return (cell[0] * cell_px + (cell_px - 1) / 2.0, cell[1] * cell_px + (cell_px - 1) / 2.0)


Query = tuple[tuple[float, float], tuple[float, float], float | None]  # start, goal, optimum (None: no path)


def area_labels(free: np.ndarray) -> np.ndarray:
    """4-connected free areas (0: occupied), the components the line-of-sight walk can move in."""
    return cv2.connectedComponents(free.astype(np.uint8), connectivity=4)[1]


def scenario_queries(scenarios: list[Scenario], cell_px: int, safe: np.ndarray) -> list[Query]:
    """Moving AI rows as queries: the optimum is the row's (8-connected, in cells) times cell_px, or
    None when start and goal do not share a free area once obstacles grew by the clearance. With a
    clearance the row's optimum is a lower bound of the true one, so ratios are upper bounds."""
    labels = area_labels(safe)
    out = []
    for sc in scenarios:
        start, goal = cell_centre(sc.start, cell_px), cell_centre(sc.goal, cell_px)
        ls, lg = (labels[int(p[1]), int(p[0])] for p in (start, goal))
        out.append((start, goal, sc.optimal * cell_px if ls and ls == lg else None))
    return out


def random_pairs(free: np.ndarray, n: int, seed: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """n seeded random start and goal pixels (x, y) in one 4-connected free area of `free` (fewer
    when 100 n draws do not find them): the one sampler of random queries that the benches and the
    tests share."""
    labels = area_labels(free)
    ys, xs = np.nonzero(labels)
    if len(xs) == 0:
        raise InputError("no free pixel to draw random pairs from")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(100 * n):
        if len(out) == n:
            break
        i, j = rng.integers(len(xs), size=2)
        if labels[ys[i], xs[i]] == labels[ys[j], xs[j]]:
            out.append(((float(xs[i]), float(ys[i])), (float(xs[j]), float(ys[j]))))
    return out


def random_queries(safe: np.ndarray, pairs: int, seed: int) -> list[Query]:
    """`pairs` random start and goal pixels in one free area of `safe` (`random_pairs`), each with
    its exact 8-connected optimum on the pixel grid (`octile_distance`)."""
    grid = np.ascontiguousarray(safe, dtype=np.bool_)
    return [(s, g, octile_distance(grid, int(s[0]), int(s[1]), int(g[0]), int(g[1])))
            for s, g in random_pairs(safe, pairs, seed)]


@njit(cache=True)
def octile_distance(free: np.ndarray, sx: int, sy: int, gx: int, gy: int) -> float:
    """Shortest 8-connected path length between two free pixels (diagonal steps sqrt 2, never
    between two occupied side pixels: Moving AI's rule), by Dijkstra; inf when there is none."""
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    dist[sy, sx] = 0.0
    heap = [(0.0, sy * w + sx)]
    diag = math.sqrt(2.0)
    while heap:
        d, p = heapq.heappop(heap)
        y, x = p // w, p % w
        if y == gy and x == gx:
            return d
        if d > dist[y, x]:
            continue
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                ny, nx = y + dy, x + dx
                if (dy == 0 and dx == 0) or not (0 <= ny < h and 0 <= nx < w) or not free[ny, nx]:
                    continue
                if dy != 0 and dx != 0 and not (free[y, nx] and free[ny, x]):
                    continue
                nd = d + (diag if dy != 0 and dx != 0 else 1.0)
                if nd < dist[ny, nx]:
                    dist[ny, nx] = nd
                    heapq.heappush(heap, (nd, ny * w + nx))
    return np.inf


def evaluate(planners: Planners, free: np.ndarray, queries: list[Query], advance=lambda: None,
             names: tuple[str, ...] = PLANNERS) -> dict:
    """Every planner on every query that has an optimum: the JSON document of the bench.

    `free` is the occupancy the planners use (obstacles grown by the clearance)."""
    feasible = [q for q in queries if q[2] is not None]
    rows: dict[str, list[tuple[float, float, int] | None]] = {name: [] for name in names}
    for start, goal, best in feasible:
        for name in names:
            try:
                path = planners.plan(name, start, goal)
            except PlanningError:
                rows[name].append(None)
                continue
            driven = path.waypoints(free)
            if best > 0:
                rows[name].append((polyline_length(driven) / best, polyline_length(shortcut(driven, free)) / best,
                                   path.requests))
            else:  # start == goal: a zero-length scenario counts as solved exactly
                rows[name].append((1.0, 1.0, path.requests))
        advance()
    return {"scenarios": len(queries), "feasible": len(feasible),
            "planners": {name: _figures(rows[name]) for name in names}}


def _figures(rows: list[tuple[float, float, int] | None]) -> dict:
    ok = [r for r in rows if r is not None]
    if not ok:
        return {"solved": 0.0, "mean_ratio": None, "p95_ratio": None, "max_ratio": None, "mean_ratio_shortcut": None,
                "p95_ratio_shortcut": None, "max_ratio_shortcut": None, "requests": None}
    plain, short, req = (np.array(v, dtype=np.float64) for v in zip(*ok))
    return {"solved": len(ok) / len(rows), "mean_ratio": float(plain.mean()),
            "p95_ratio": float(np.percentile(plain, 95)), "max_ratio": float(plain.max()),
            "mean_ratio_shortcut": float(short.mean()), "p95_ratio_shortcut": float(np.percentile(short, 95)),
            "max_ratio_shortcut": float(short.max()), "requests": float(req.mean())}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("scenarios", help="Moving AI scenarios (or random pairs on a ROS map) through the "
                                                "cameras: solved share and length ratios")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--movingai", type=Path, help="the .map file (with --scen)")
    src.add_argument("--ros-map", type=Path, help="a ROS map_server YAML: random pairs (--pairs) instead of a .scen")
    p.add_argument("--scen", type=Path, help="the .map file's .scen file")
    p.add_argument("--cell-px", type=int, default=8, help="pixels per map cell")
    p.add_argument("--pairs", type=int, default=100, help="random pairs on a ROS map")
    grid, opts = CameraGrid(), MappingOptions()
    p.add_argument("--clearance", type=clearance_arg, default=opts.clearance,
                   help=f"robot radius in px kept from obstacles, or {CORRIDOR!r}: half the narrowest corridor "
                        "the scenarios use (with --scen)")
    p.add_argument("--grid", type=cliargs.grid, default=(grid.rows, grid.cols), help="RxC cameras")
    p.add_argument("--view", type=cliargs.size, help="WxH of each view (default: sized to cover the map)")
    p.add_argument("--overlap", type=int, default=grid.overlap, help="pixels neighbouring views share")
    p.add_argument("--limit", type=int, help="at most N scenarios, spread over the file")
    p.add_argument("--epochs", type=int, default=opts.epochs, help="GNG epochs per camera")
    p.add_argument("--max-nodes", type=int, default=opts.params.max_nodes)
    p.add_argument("--seed", type=int, default=0, help="GNG seed, and the random pairs' seed")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of tables")
    p.set_defaults(func=run)


CORRIDOR = "corridor"  # --clearance measured from the scenarios (clearance.corridor_clearance)


def clearance_arg(text: str) -> float | str:
    """A finite clearance in pixels, or `CORRIDOR`."""
    return CORRIDOR if text.strip().lower() == CORRIDOR else cliargs.finite(text)


def scenario_pixels(scenarios: list[Scenario], cell_px: int) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The pixel each scenario's start and goal fall on, as `scenario_queries` reads them."""
    return [tuple((int(p[0]), int(p[1])) for p in (cell_centre(sc.start, cell_px), cell_centre(sc.goal, cell_px)))
            for sc in scenarios]


def map_cameras(free: np.ndarray, grid: tuple[int, int], view: tuple[int, int] | None, overlap: int,
                opts: MappingOptions, progress: bool) -> tuple[np.ndarray, list]:
    """The map's CameraGraphs from the mapping pipeline, and the occupancy its planners use."""
    layout = grid_layout((free.shape[1], free.shape[0]), grid[0], grid[1], view, overlap)
    graphs, _, _ = build_camera_graphs(free, layout, opts, "cpu", progress=progress)
    return planning_occupancy(graphs, free.shape), graphs


def load_map(args: argparse.Namespace) -> np.ndarray:
    """The free mask of --movingai (at --cell-px) or --ros-map (cropped to its mapped area)."""
    if args.cell_px < 1:
        raise InputError(f"--cell-px must be at least 1, got {args.cell_px}")
    if args.movingai is not None:
        if args.scen is None:
            raise InputError("--movingai needs its --scen file")
        return load_movingai(args.movingai, args.cell_px)
    return mapped_area(load_ros_map(args.ros_map).free)


def mapped_area(free: np.ndarray) -> np.ndarray:
    """A ROS map cropped to the box around its free pixels: cameras only where there is floor."""
    ys, xs = np.nonzero(free)
    if len(xs) == 0:
        raise InputError("the map has no free pixel")
    return free[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]


def run(args: argparse.Namespace) -> int:
    free = load_map(args)
    scenarios = None
    if args.movingai is not None:
        cells = (free.shape[1] // args.cell_px, free.shape[0] // args.cell_px)
        scenarios = spread(load_scenarios(args.scen, cells), args.limit)
    clearance = args.clearance
    if clearance == CORRIDOR:
        if scenarios is None:
            raise InputError(f"--clearance {CORRIDOR} measures the corridors of a --scen file's scenarios; "
                             "give a number for random pairs")
        clearance = corridor_clearance(free, scenario_pixels(scenarios, args.cell_px))
    opts = MappingOptions(epochs=args.epochs, params=GngParams(max_nodes=args.max_nodes), seed=args.seed,
                          clearance=clearance)
    safe, graphs = map_cameras(free, args.grid, args.view, args.overlap, opts, progress=not args.json)
    if scenarios is not None:
        queries = scenario_queries(scenarios, args.cell_px, safe)
        name = f"{args.movingai.name}, {args.cell_px} px per cell"
    else:
        queries = random_queries(safe, args.pairs, args.seed)
        name = f"{args.ros_map.name}, random pairs"
    planners = Planners.from_cameras(graphs)
    with progress_bar(not args.json) as bar:
        task = bar.add_task("scenarios", total=len(queries)) if bar else None
        doc = evaluate(planners, safe, queries, (lambda: bar.advance(task)) if bar else (lambda: None))
    doc = {"clearance": clearance, **doc}
    if args.json:
        print(json.dumps(doc))
        return 0
    cols = ("solved", "mean_ratio", "p95_ratio", "max_ratio", "mean_ratio_shortcut", "max_ratio_shortcut")
    print_table(f"{name}: {doc['feasible']} of {doc['scenarios']} queries with a path at clearance "
                f"{clearance:g}{' (half the narrowest corridor)' if args.clearance == CORRIDOR else ''}, "
                f"{args.grid[0]}x{args.grid[1]} cameras (length / optimum)",
                ["planner", "solved", "mean", "p95", "max", "mean shortcut", "max shortcut", "requests"],
                [[planner, *[("-" if f[k] is None else f"{f[k]:.3f}") for k in cols],
                  "-" if f["requests"] is None else f"{f['requests']:.1f}"] for planner, f in doc["planners"].items()])
    return 0
