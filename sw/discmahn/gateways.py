"""Gateways in a camera's borders and the transition points two neighbours agree on.

Each camera looks only at its own subview: the free space in a band of `border` pixels along
the edge facing a neighbour splits into contiguous stretches, each reduced to its largest
axis-aligned free rectangle plus one rectangle per run of lines that cross the band through
free space (every aisle of a comb-shaped stretch). Neighbours swap these rectangles (a small message); where one
camera's gateway meets the other's inside their overlap is a transition region, and its centre
is the transition point. Both sides intersect the same two rectangle lists, so both get the
same points, named by the same keys, without a central server.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from discmahn.errors import InputError
from discmahn.layout import Layout, Rect, intersect

@dataclass(frozen=True)
class Gateway:
    """One rectangle of a contiguous free stretch of a border band (global px): the stretch's largest
    free rectangle, or a run of lines crossing the band inside it."""

    side: str
    rect: Rect
    pixels: int  # free pixels in the whole contiguous stretch


@dataclass(frozen=True)
class Transition:
    """One agreed transition region between cameras a < b, and its point (global px)."""

    key: str
    a: int
    b: int
    region: Rect
    point: tuple[float, float]


def band(subview: Rect, side: str, border: int) -> Rect:
    """The border band of a view on one side, in global pixels."""
    x0, y0, w, h = subview
    bw, bh = min(border, w), min(border, h)
    return {
        "left": (x0, y0, bw, h),
        "right": (x0 + w - bw, y0, bw, h),
        "top": (x0, y0, w, bh),
        "bottom": (x0, y0 + h - bh, w, bh),
    }[side]


def facing_side(view: Rect, other: Rect) -> str:
    """Which side of `view` faces `other`, judged by where their overlap lies."""
    o = intersect(view, other)
    if o is None:
        raise InputError(f"views {list(view)} and {list(other)} do not overlap")
    ocx, ocy = o[0] + o[2] / 2, o[1] + o[3] / 2
    vcx, vcy = view[0] + view[2] / 2, view[1] + view[3] / 2
    if o[3] >= o[2]:
        return "right" if ocx > vcx else "left"
    return "bottom" if ocy > vcy else "top"


def find_gateways(free_local: np.ndarray, subview: Rect, side: str, border: int) -> list[Gateway]:
    """The gateways on one side of a camera's own view (free_local is its subview mask)."""
    bx, by, bw, bh = band(subview, side, border)
    x0, y0 = subview[:2]
    strip = free_local[by - y0 : by - y0 + bh, bx - x0 : bx - x0 + bw].astype(np.uint8)
    n, labels = cv2.connectedComponents(strip, connectivity=4)
    gateways = []
    for k in range(1, n):
        mask = labels == k
        rects = {largest_rectangle(mask)} | set(through_runs(mask, across=0 if side in ("top", "bottom") else 1))
        gateways.extend(Gateway(side, (bx + rx, by + ry, rw, rh), int(mask.sum())) for rx, ry, rw, rh in rects)
    return sorted(gateways, key=lambda g: (g.rect[1], g.rect[0], g.rect[2], g.rect[3]))


def through_runs(mask: np.ndarray, across: int) -> list[Rect]:
    """Rectangles of the maximal runs of lines free across the whole band (`across` = 0: columns,
    the band is top or bottom; 1: rows), each a separate crossing of the band: in a comb-shaped
    stretch (aisles crossing a corridor along the band) every aisle is one."""
    through = mask.all(axis=across)
    edges = np.flatnonzero(np.diff(np.r_[0, through.astype(np.int8), 0]))
    depth = mask.shape[across]
    if across == 0:
        return [(int(a), 0, int(b - a), depth) for a, b in zip(edges[::2], edges[1::2])]
    return [(0, int(a), depth, int(b - a)) for a, b in zip(edges[::2], edges[1::2])]


def largest_rectangle(mask: np.ndarray) -> Rect:
    """Largest axis-aligned all-True rectangle of a bool mask, as (x, y, w, h); ties: first found."""
    return tuple(int(v) for v in _largest_rectangle(np.ascontiguousarray(mask, dtype=np.bool_)))


@njit(cache=True)
def _largest_rectangle(mask):
    """Row-by-row histogram with a stack: O(rows x cols)."""
    h, w = mask.shape
    heights = np.zeros(w + 1, dtype=np.int64)
    stack = np.zeros(w + 1, dtype=np.int64)
    best = np.zeros(4, dtype=np.int64)
    best_area = 0
    for y in range(h):
        for x in range(w):
            heights[x] = heights[x] + 1 if mask[y, x] else 0
        top = 0
        for x in range(w + 1):
            cur = heights[x] if x < w else 0
            while top > 0 and heights[stack[top - 1]] >= cur:
                hgt = heights[stack[top - 1]]
                top -= 1
                left = stack[top - 1] + 1 if top > 0 else 0
                area = hgt * (x - left)
                if area > best_area:
                    best_area = area
                    best[0], best[1], best[2], best[3] = left, y - hgt + 1, x - left, hgt
            stack[top] = x
            top += 1
    return best


MAX_SPAN_PX = 48  # a region longer than this (an aisle running along the overlap) gets more points


def split_region(r: Rect, max_span: int = MAX_SPAN_PX) -> list[Rect]:
    """Cut a long region into equal pieces no longer than max_span along its long side, so a
    corridor that runs inside the overlap offers crossings all along it, not just at its middle."""
    x, y, w, h = r
    n = -(-max(w, h) // max_span)
    if n <= 1:
        return [r]
    long = w if w >= h else h
    cuts = [round(k * long / n) for k in range(n + 1)]
    if w >= h:
        return [(x + c0, y, c1 - c0, h) for c0, c1 in zip(cuts, cuts[1:])]
    return [(x, y + c0, w, c1 - c0) for c0, c1 in zip(cuts, cuts[1:])]


def transitions_between(
    a: int, gw_a: list[Gateway], b: int, gw_b: list[Gateway], overlap: Rect, min_pixels: int = 4,
    max_span: int = MAX_SPAN_PX,
) -> list[Transition]:
    """Transition regions of cameras a and b: their gateway rectangles' intersections in the overlap,
    long ones split (split_region).

    Symmetric in (a, gw_a) and (b, gw_b), so each camera can run it on its own gateways and the
    ones its neighbour sent. Regions smaller than `min_pixels` are dropped as slivers, and regions
    inside another region (a crossing within a corridor's rectangle) add nothing.
    """
    if a > b:
        return transitions_between(b, gw_b, a, gw_a, overlap, min_pixels, max_span)
    found = set()
    for ga in gw_a:
        for gb in gw_b:
            r = intersect(ga.rect, gb.rect)
            r = intersect(r, overlap) if r is not None else None
            if r is not None and r[2] * r[3] >= min_pixels:
                found.add(r)
    regions = {piece for r in found if not any(o != r and _inside(r, o) for o in found) for piece in split_region(r, max_span)}
    ordered = sorted(regions, key=lambda r: (r[1] + (r[3] - 1) / 2, r[0] + (r[2] - 1) / 2, r))
    return [Transition(f"{a}-{b}-{k}", a, b, r, (r[0] + (r[2] - 1) / 2, r[1] + (r[3] - 1) / 2))
            for k, r in enumerate(ordered)]


def _inside(r: Rect, o: Rect) -> bool:
    """True when rectangle r lies within rectangle o."""
    return o[0] <= r[0] and o[1] <= r[1] and r[0] + r[2] <= o[0] + o[2] and r[1] + r[3] <= o[1] + o[3]


def camera_gateways(free_local: np.ndarray, layout: Layout, cam_id: int, border: int) -> dict[int, list[Gateway]]:
    """For each neighbour, the gateways on the side of this camera that faces it (own view only)."""
    cam = layout.camera(cam_id)
    out = {}
    for nb in cam.neighbours:
        side = facing_side(cam.rect, layout.camera(nb).rect)
        overlap = layout.overlap(cam_id, nb)
        depth = overlap[2] if side in ("left", "right") else overlap[3]
        if border < depth:
            raise InputError(
                f"border width {border} px is narrower than the {depth} px overlap of cameras {cam_id} and {nb}: "
                "their gateways could never meet"
            )
        out[nb] = find_gateways(free_local, cam.rect, side, border)
    return out


def all_transitions(layout: Layout, gateways: dict[int, dict[int, list[Gateway]]]) -> dict[tuple[int, int], list[Transition]]:
    """Every neighbouring pair's transitions, from each camera's gateways toward the other."""
    out = {}
    for cam in layout.cameras:
        for nb in cam.neighbours:
            if cam.id < nb:
                out[(cam.id, nb)] = transitions_between(
                    cam.id, gateways[cam.id][nb], nb, gateways[nb][cam.id], layout.overlap(cam.id, nb)
                )
    return out
