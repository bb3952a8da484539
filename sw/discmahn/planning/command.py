"""`discmahn-soc plan`: one path on a mapped area (graph.json from `discmahn-soc map`), drawn only when asked.

Loading (graph.json, the planning occupancy, building every camera's agent, loading the compiled
cell walk) and the query itself are timed apart: the query is what a robot waits for; loading
happens once per deployment."""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path as FilePath

import numpy as np

from discmahn import cliargs
from discmahn.lineofsight import segment_clear
from discmahn.outputs import check_out_file, fresh_file
from discmahn.planning.path import Path, polyline_length, shortcut
from discmahn.planning.planners import PLANNERS, Planners
from discmahn.planning.query import check_query
from discmahn.waypoints import CameraGraph


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("plan", help="plan one path across the cameras (and draw it with --out)")
    p.add_argument("--graph", type=FilePath, required=True, help="graph.json (or its folder) from `discmahn-soc map`")
    p.add_argument("--start", type=cliargs.point, required=True, help="X,Y in global pixels")
    p.add_argument("--goal", type=cliargs.point, required=True, help="X,Y in global pixels")
    p.add_argument("--planner", choices=PLANNERS, default="dastar")
    p.add_argument("--no-shortcut", action="store_true", help="draw the path without line-of-sight shortcutting")
    p.add_argument("--out", type=FilePath, help="draw the map, the graphs and the path into this PNG")
    p.add_argument("--json", action="store_true", help="print the result as one JSON document")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from discmahn.graphfile import read_graphs, read_raw_occupancy

    start, goal = args.start, args.goal
    if args.out:
        check_out_file(args.out)  # before the work, not after it
    began = time.perf_counter()
    free, graphs, doc = read_graphs(args.graph)
    check_query(free, start, goal, read_raw_occupancy(args.graph, doc), float(doc.get("clearance", 0.0)))
    planners = Planners.from_cameras(graphs)
    segment_clear(free, 0.0, 0.0, 0.0, 0.0)  # loads the compiled cell walk: a process's start, not the query's
    loaded = time.perf_counter()
    path = planners.plan(args.planner, start, goal)
    driven = path.waypoints(free)
    short = None if args.no_shortcut else shortcut(driven, free)
    planned = time.perf_counter()
    if args.out:
        with fresh_file(args.out) as tmp:
            draw(free, graphs, path, driven, short, tmp, f"{args.planner}: {polyline_length(driven):.1f} px")
    result = {
        "planner": args.planner, "cost": path.cost, "length": polyline_length(driven),
        "length_shortcut": None if short is None else polyline_length(short),
        "requests": path.requests, "bytes": path.bytes, "cameras": path.cameras,
        "waypoints": (driven if short is None else short).tolist(),
        "png": None if args.out is None else str(args.out),
        "load_s": loaded - began, "plan_s": planned - loaded,
    }
    if args.json:
        print(json.dumps(result))
    else:
        extra = "" if short is None else f", {result['length_shortcut']:.1f} px shortcut"
        drawn = "" if args.out is None else f"; wrote {args.out}"
        print(f"{args.planner}: {result['length']:.1f} px{extra} through cameras {path.cameras}, "
              f"{path.requests} requests ({path.bytes} bytes); planned in {result['plan_s'] * 1e3:.1f} ms "
              f"(loading {result['load_s']:.2f} s){drawn}")
    return 0


def draw(free: np.ndarray, graphs: list[CameraGraph], path: Path, driven: np.ndarray,
         short: np.ndarray | None, out: FilePath, title: str) -> None:
    """The map, the cameras' views and waypoint graphs, the path and its shortcut."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    h, w = free.shape
    fig, ax = plt.subplots(figsize=(min(16, max(6, w / 80)), min(16, max(6, w / 80)) * h / w), dpi=100)
    ax.imshow(free, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    for g in graphs:
        x0, y0, vw, vh = g.subview
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), vw, vh, fill=False, lw=0.6, ec="tab:blue", alpha=0.6))
        if len(g.edges):
            seg = g.waypoints[g.edges]
            ax.plot(seg[:, :, 0].T, seg[:, :, 1].T, color="tab:blue", lw=0.3, alpha=0.35)
        for tp in g.transition_points:
            ax.plot(*tp.point, marker="D", ms=3, color="tab:orange")
    ax.plot(driven[:, 0], driven[:, 1], color="tab:red", lw=1.5, label="path")
    if short is not None:
        ax.plot(short[:, 0], short[:, 1], color="tab:green", lw=1.5, ls="--", label="shortcut")
    ax.plot(*path.points[0], marker="o", color="lime", ms=7, mec="k")
    ax.plot(*path.points[-1], marker="*", color="gold", ms=11, mec="k")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, format="png")
    plt.close(fig)
