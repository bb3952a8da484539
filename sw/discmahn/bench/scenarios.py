"""`discmahn-soc bench scenarios`: Moving AI scenarios on their map, scaled to camera pixels.

The map is drawn at `--cell-px` pixels per cell, split into a grid of cameras and mapped with the
mapping pipeline (GNG waypoints); each scenario's start and goal are the centres of their cells.
Per planner: the share solved, and the path length over the scenario's optimal length times
cell-px (its 8-connected optimum), before and after line-of-sight shortcutting on the map.
"""
from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from discmahn import cliargs
from discmahn.errors import InputError, PlanningError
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


def evaluate(planners: Planners, free: np.ndarray, scenarios: list[Scenario], cell_px: int,
             advance=lambda: None) -> dict:
    """Every planner on every scenario: the JSON document of the bench."""
    rows: dict[str, list[tuple[float, float, int] | None]] = {name: [] for name in PLANNERS}
    for sc in scenarios:
        start, goal = cell_centre(sc.start, cell_px), cell_centre(sc.goal, cell_px)
        best = sc.optimal * cell_px
        for name in PLANNERS:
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
    return {"scenarios": len(scenarios), "planners": {name: _figures(rows[name]) for name in PLANNERS}}


def _figures(rows: list[tuple[float, float, int] | None]) -> dict:
    ok = [r for r in rows if r is not None]
    if not ok:
        return {"solved": 0.0, "mean_ratio": None, "max_ratio": None, "mean_ratio_shortcut": None,
                "max_ratio_shortcut": None, "requests": None}
    plain, short, req = (np.array(v, dtype=np.float64) for v in zip(*ok))
    return {"solved": len(ok) / len(rows), "mean_ratio": float(plain.mean()), "max_ratio": float(plain.max()),
            "mean_ratio_shortcut": float(short.mean()), "max_ratio_shortcut": float(short.max()),
            "requests": float(req.mean())}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("scenarios", help="Moving AI scenarios through the cameras: solved share and length ratios")
    p.add_argument("--movingai", type=Path, required=True, help="the .map file")
    p.add_argument("--scen", type=Path, required=True, help="its .scen file")
    p.add_argument("--cell-px", type=int, default=8, help="pixels per map cell")
    p.add_argument("--grid", type=cliargs.grid, default=(3, 3), help="RxC cameras")
    p.add_argument("--view", type=cliargs.size, help="WxH of each view (default: sized to cover the map)")
    p.add_argument("--overlap", type=int, default=20, help="pixels neighbouring views share")
    p.add_argument("--limit", type=int, help="at most N scenarios, spread over the file")
    p.add_argument("--epochs", type=int, default=20, help="GNG epochs per camera")
    p.add_argument("--max-nodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON document instead of tables")
    p.set_defaults(func=run)


def map_cameras(map_path: Path, cell_px: int, grid: tuple[int, int], view: tuple[int, int] | None,
                overlap: int, epochs: int, max_nodes: int, seed: int, progress: bool):
    """The scaled map and its CameraGraphs, from the mapping pipeline."""
    from discmahn.gng.params import GngParams
    from discmahn.layout import grid_layout
    from discmahn.config import MappingOptions
    from discmahn.mapping import build_camera_graphs
    from discmahn.occupancy import load_movingai

    free = load_movingai(map_path, cell_px)
    layout = grid_layout((free.shape[1], free.shape[0]), grid[0], grid[1], view, overlap)
    opts = MappingOptions(epochs=epochs, params=GngParams(max_nodes=max_nodes), seed=seed)
    graphs, _, _ = build_camera_graphs(free, layout, opts, "cpu", progress=progress)
    return free, graphs


def run(args: argparse.Namespace) -> int:
    if args.cell_px < 1:
        raise InputError(f"--cell-px must be at least 1, got {args.cell_px}")
    grid, view = args.grid, args.view
    free, graphs = map_cameras(args.movingai, args.cell_px, grid, view, args.overlap, args.epochs,
                               args.max_nodes, args.seed, progress=not args.json)
    cells = (free.shape[1] // args.cell_px, free.shape[0] // args.cell_px)
    scenarios = spread(load_scenarios(args.scen, cells), args.limit)
    planners = Planners.from_cameras(graphs)
    with Progress(console=Console(stderr=True), transient=args.json) as progress:
        task = progress.add_task("scenarios", total=len(scenarios))
        doc = evaluate(planners, free, scenarios, args.cell_px, lambda: progress.advance(task))
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"{args.movingai.name}: {doc['scenarios']} scenarios, {grid[0]}x{grid[1]} cameras, "
                        f"{args.cell_px} px per cell (length / scaled optimum)")
    for col in ("planner", "solved", "mean", "max", "mean shortcut", "max shortcut", "requests"):
        table.add_column(col, justify="right")
    for name, f in doc["planners"].items():
        table.add_row(name, *[("-" if f[k] is None else f"{f[k]:.3f}") for k in
                              ("solved", "mean_ratio", "max_ratio", "mean_ratio_shortcut", "max_ratio_shortcut")],
                      "-" if f["requests"] is None else f"{f['requests']:.1f}")
    Console().print(table)
    return 0
