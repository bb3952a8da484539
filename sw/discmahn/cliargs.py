"""Argument types the commands share: RxC grids, WxH sizes, X,Y points and finite numbers."""
from __future__ import annotations

import argparse
import math
from typing import Callable

from discmahn.config import MappingOptions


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
    """--sight-k, --corner-waypoints and --corner-spacing, the waypoint graph's shape, with `opts`'
    (MappingOptions) defaults."""
    p.add_argument("--sight-k", type=int, default=opts.sight_k,
                   help="each waypoint also joins those of its k nearest it sees (0: GNG edges only)")
    p.add_argument("--corner-waypoints", action=argparse.BooleanOptionalAction, default=opts.corner_waypoints,
                   help="a waypoint at convex obstacle corners, where shortest routes turn")
    p.add_argument("--corner-spacing", type=int, default=opts.corner_spacing,
                   help="corner waypoints no closer than this (px; 1: every corner)")
