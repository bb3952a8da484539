"""`discmahn-soc map`: occupancy, gateways, transition points and waypoint graphs for every camera.

The arguments become a `Source` (what is mapped), a layout (who sees what) and `MappingOptions`
(how), all checked before any view is rendered or segmented; the result goes into a fresh
folder that replaces `--out` only when everything is written.
"""
from __future__ import annotations

import argparse
from dataclasses import asdict
from pathlib import Path

import cv2

from discmahn import cliargs
from discmahn.config import MAX_VIEW_PX, CameraGrid, GngParams, MappingOptions
from discmahn.errors import InputError
from discmahn.graphfile import MapFrame, write_outputs
from discmahn.layout import Layout
from discmahn.mapping import build_camera_graphs
from discmahn.outputs import check_out_folder, fresh_folder
from discmahn.sources import camera_views, compose, read_source, source_layout


def register(sub: argparse._SubParsersAction) -> None:
    grid, opts = CameraGrid(), MappingOptions()
    p = sub.add_parser("map", help="occupancy, gateways, transition points and waypoint graphs for every camera")
    cliargs.source_flags(p)
    lay = p.add_mutually_exclusive_group()
    lay.add_argument("--grid", type=cliargs.grid, help=f"RxC cameras (default {grid.rows}x{grid.cols})")
    lay.add_argument("--layout", type=Path, help="a layout TOML file")
    p.add_argument("--view", type=cliargs.size,
                   help=f"WxH of each view (default: {grid.view[0]}x{grid.view[1]} for --builtin, "
                        "else sized to cover the map)")
    p.add_argument("--overlap", type=int, default=grid.overlap, help="pixels neighbouring views share")
    p.add_argument("--border", type=int, help="gateway border width in px (default: the overlap)")
    p.add_argument("--clearance", type=cliargs.finite, default=opts.clearance,
                   help="robot radius in px kept from obstacles")
    p.add_argument("--epochs", type=int, default=opts.epochs)
    p.add_argument("--growth-rounds", type=int, default=opts.growth_rounds,
                   help="end training early, after this many times the updates that grow every node (0: all epochs)")
    p.add_argument("--max-nodes", type=int, default=opts.params.max_nodes)
    p.add_argument("--gng-scale", type=cliargs.finite, help="train GNG on this downscale of each view "
                   "(default: longer side ~160 px, the paper's 25%% of 640x480)")
    cliargs.graph_shape_flags(p, opts)
    p.add_argument("--seed", type=int, default=opts.seed)
    p.add_argument("--backend", choices=["cpu", "model", "rtl"], default="cpu")
    p.add_argument("--out", type=Path, default=Path("out/map"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def options_of(args: argparse.Namespace) -> MappingOptions:
    return MappingOptions(
        epochs=args.epochs, growth_rounds=args.growth_rounds, params=GngParams(max_nodes=args.max_nodes), seed=args.seed,
        border=args.border, clearance=args.clearance, gng_scale=args.gng_scale, sight_k=args.sight_k,
        corner_waypoints=args.corner_waypoints, corner_spacing=args.corner_spacing,
        corner_tolerance=args.corner_tolerance,
    )


def check_layout(layout: Layout, opts: MappingOptions) -> None:
    """Limits that keep memory bounded: pixels per view, and a clearance no larger than a view."""
    for cam in layout.cameras:
        w, h = cam.rect[2:]
        if w * h > MAX_VIEW_PX:
            raise InputError(f"camera {cam.id}: a {w}x{h} view is larger than the limit of {MAX_VIEW_PX} px")
        if opts.clearance > max(w, h):
            raise InputError(f"clearance {opts.clearance:g} px is larger than camera {cam.id}'s {w}x{h} view")


def run(args: argparse.Namespace) -> int:
    opts = options_of(args)
    source = cliargs.source_of(args)
    check_out_folder(args.out)
    if source.kind == "builtin":  # the built-in layout is known before anything is drawn
        check_layout(source_layout(source, (0, 0), args.layout), opts)
    gmap = read_source(source)
    layout = source_layout(source, gmap.size, args.layout, args.grid, args.view, args.overlap)
    check_layout(layout, opts)
    views = camera_views(gmap, layout)
    free = compose(views, layout)
    described = source.describe()
    if gmap.image is not None and gmap.truth is not None:
        from discmahn.occupancy import iou

        described["iou_vs_ground_truth"] = round(iou(free, gmap.truth), 4)
    graphs, transitions, stats = build_camera_graphs(views, layout, opts, args.backend, progress=not args.quiet)
    meta = {
        "map_size": [int(free.shape[1]), int(free.shape[0])],
        "source": described,
        "options": {**asdict(opts), "params": asdict(opts.params)},
    }
    with fresh_folder(args.out) as tmp:
        write_outputs(tmp, free, graphs, transitions, stats, meta, MapFrame.of(gmap.ros, free.shape[0]))
        if gmap.image is not None and source.kind == "builtin":
            cv2.imwrite(str(tmp / "camera_image.png"), gmap.image)
    _report(args.out, graphs, stats, described)
    return 0


def _report(out: Path, graphs: list, stats: list[dict], source: dict) -> None:
    if "iou_vs_ground_truth" in source:
        print(f"rendered camera image: {out / 'camera_image.png'} "
              f"(occupancy IoU vs ground truth {source['iou_vs_ground_truth']})")
    for g, s in zip(graphs, stats):
        print(f"camera {g.id}: {s['waypoints']} waypoints, {s['edges']} edges, "
              f"{len(g.transition_points)} transition points, "
              f"{s['graph_components']} graph / {s['free_components']} free components")
    print(f"wrote {out / 'graph.json'} and {out / 'map.png'}")
