"""Arguments the commands share: RxC grids, WxH sizes, X,Y points, finite numbers, and the source
flags (`--builtin | --image | --ros-map | --movingai`) that `map` and `network layout` both take."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable

from discmahn.config import CameraGrid, MappingOptions, default_of
from discmahn.sources import Source


def finite(text: str) -> float:
    """A float that is a real number: NaN and infinity are refused where they would poison the maths."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _pair(kind: type, sep: str, example: str) -> Callable[[str], tuple]:
    def parse(text: str) -> tuple:
        try:
            a, b = (kind(v) for v in text.lower().split(sep))
        except (ValueError, argparse.ArgumentTypeError):
            raise argparse.ArgumentTypeError(f"expected {example}, got {text!r}") from None
        return a, b

    return parse


grid = _pair(int, "x", "RxC such as 3x3")
size = _pair(int, "x", "WxH such as 640x480")
point = _pair(finite, ",", "X,Y such as 100,200")


def graph_shape_flags(p: argparse.ArgumentParser, opts: MappingOptions) -> None:
    """--sight-k, --corner-waypoints, --corner-spacing and --corner-tolerance, the waypoint graph's
    shape, with `opts`' (MappingOptions) defaults."""
    p.add_argument("--sight-k", type=int, default=opts.sight_k,
                   help="each waypoint also joins those of its k nearest it sees (0: GNG edges only)")
    p.add_argument("--corner-waypoints", action=argparse.BooleanOptionalAction, default=opts.corner_waypoints,
                   help="a waypoint at convex obstacle corners, where shortest routes turn")
    p.add_argument("--corner-spacing", type=int, default=opts.corner_spacing,
                   help="corner waypoints no closer than this (px; 1: every corner)")
    p.add_argument("--corner-tolerance", type=finite, default=opts.corner_tolerance,
                   help="corners of obstacle outlines simplified to this (px; 0: pixel corners, --corner-spacing)")


def source_flags(p: argparse.ArgumentParser) -> None:
    """What is mapped: one of the four source kinds (required), --cell-px and --ground-truth."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--builtin", action="store_true", help="the built-in warehouse (seeded)")
    src.add_argument("--image", type=Path, help="an overhead camera image (PNG/JPEG) of the whole area")
    src.add_argument("--ros-map", type=Path, help="a ROS map_server YAML")
    src.add_argument("--movingai", type=Path, help="a Moving AI .map grid (with --cell-px)")
    p.add_argument("--cell-px", type=int, default=default_of(Source, "cell_px"), help="pixels per Moving AI cell")
    p.add_argument("--ground-truth", action="store_true",
                   help="with --builtin: use the generated occupancy instead of rendering camera images")


def source_of(args: argparse.Namespace) -> Source:
    """The typed source `source_flags` (with the command's --grid, --view, --overlap, --seed) name."""
    if args.builtin:
        default = CameraGrid()
        rows, cols = args.grid or (default.rows, default.cols)
        grid = CameraGrid(rows, cols, args.view or default.view, args.overlap)
        return Source("builtin", seed=args.seed, rendered=not args.ground_truth, grid=grid)
    if args.image:
        return Source("image", args.image)
    if args.ros_map:
        return Source("ros_map", args.ros_map)
    return Source("movingai", args.movingai, cell_px=args.cell_px)
