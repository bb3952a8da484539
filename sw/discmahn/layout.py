"""Camera layouts: which rectangle of the global map each camera sees, and who its neighbours are.

A regular grid (`grid_layout`) or a TOML file (`load_layout`), so a deployment need not be a grid
of equal views. Cameras are numbered by rows from the top left, as in the paper.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from discmahn.config import CameraGrid, read_toml, typed
from discmahn.errors import InputError

Rect = tuple[int, int, int, int]  # x0, y0, width, height in global pixels
_GRID = CameraGrid()  # the paper's layout, the default of every grid here
SITE_NAME = re.compile(r"[A-Za-z0-9_.-]{1,64}")  # no Zenoh key-space characters


@dataclass(frozen=True)
class CameraView:
    id: int
    rect: Rect
    neighbours: tuple[int, ...]
    endpoint: str | None = None  # where this camera listens, for the networked deployment


@dataclass(frozen=True)
class Layout:
    map_size: tuple[int, int]  # width, height of the global map
    cameras: tuple[CameraView, ...]
    site: str = "default"

    def camera(self, cam_id: int) -> CameraView:
        for cam in self.cameras:
            if cam.id == cam_id:
                return cam
        raise InputError(f"no camera {cam_id} in the layout")

    def overlap(self, a: int, b: int) -> Rect | None:
        return intersect(self.camera(a).rect, self.camera(b).rect)

    def check_map(self, width: int, height: int) -> None:
        """Raise unless the map is exactly the size this layout was made for."""
        if (width, height) != self.map_size:
            raise InputError(
                f"map is {width}x{height} pixels but the layout covers {self.map_size[0]}x{self.map_size[1]}"
            )


def intersect(a: Rect, b: Rect) -> Rect | None:
    """The rectangle two rectangles share, or None when they only touch or are apart."""
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    if x1 <= x0 or y1 <= y0:
        return None
    return (x0, y0, x1 - x0, y1 - y0)


def _starts(total: int, n: int, view: int, overlap: int) -> list[int]:
    """Start offsets of n views along one axis, evenly spread so they cover `total` exactly."""
    if n == 1:
        return [0]
    return [round(i * (total - view) / (n - 1)) for i in range(n)]


def grid_layout(
    map_size: tuple[int, int], rows: int, cols: int, view: tuple[int, int] | None = None,
    overlap: int = _GRID.overlap,
) -> Layout:
    """A rows x cols grid of cameras over a map of `map_size` (width, height).

    With `view` given, the map must be exactly cols*W - (cols-1)*overlap wide (and likewise high);
    without it, views are sized to cover the map with at least `overlap` pixels shared.
    """
    width, height = map_size
    if rows < 1 or cols < 1:
        raise InputError(f"a camera grid needs at least 1x1 cameras, got {rows}x{cols}")
    if overlap < 0:
        raise InputError(f"overlap must be >= 0, got {overlap}")
    if view is None:
        view = (math.ceil((width + (cols - 1) * overlap) / cols), math.ceil((height + (rows - 1) * overlap) / rows))
    vw, vh = view
    if overlap >= min(vw, vh):
        raise InputError(f"overlap of {overlap} px is not smaller than the {vw}x{vh} view")
    need = (cols * vw - (cols - 1) * overlap, rows * vh - (rows - 1) * overlap)
    if (need[0] < width or need[1] < height or vw > width or vh > height):
        raise InputError(
            f"a {rows}x{cols} grid of {vw}x{vh} views with {overlap} px overlap covers {need[0]}x{need[1]} "
            f"pixels, but the map is {width}x{height}"
        )
    xs, ys = _starts(width, cols, vw, overlap), _starts(height, rows, vh, overlap)
    cams = []
    for r in range(rows):
        for c in range(cols):
            nbrs = [(r + dr) * cols + (c + dc) for dr, dc in ((-1, 0), (0, -1), (0, 1), (1, 0))
                    if 0 <= r + dr < rows and 0 <= c + dc < cols]
            cams.append(CameraView(r * cols + c, (xs[c], ys[r], vw, vh), tuple(sorted(nbrs))))
    return Layout((width, height), tuple(cams))


def builtin_layout(rows: int = _GRID.rows, cols: int = _GRID.cols, view: tuple[int, int] = _GRID.view,
                   overlap: int = _GRID.overlap) -> Layout:
    """The paper's layout: a grid of 640x480 views sharing 20-pixel overlaps."""
    size = (cols * view[0] - (cols - 1) * overlap, rows * view[1] - (rows - 1) * overlap)
    return grid_layout(size, rows, cols, view, overlap)


def inferred_neighbours(rects: dict[int, Rect]) -> dict[int, tuple[int, ...]]:
    """Cameras are neighbours when their views share a strip (not just a corner square)."""
    out: dict[int, list[int]] = {i: [] for i in rects}
    ids = sorted(rects)
    for k, a in enumerate(ids):
        for b in ids[k + 1:]:
            o = intersect(rects[a], rects[b])
            if o is not None and max(o[2], o[3]) >= 2 * min(o[2], o[3]):
                out[a].append(b)
                out[b].append(a)
    return {i: tuple(sorted(v)) for i, v in out.items()}


def load_layout(path: str | Path) -> Layout:
    """A layout from TOML: `[map] width, height`, `site`, and `[[camera]]` tables with `id`,
    `rect = [x0, y0, w, h]`, optional `neighbours` and `endpoint` (e.g. "tcp/127.0.0.1:7447").

    Every field is type-checked (a string or a boolean where an integer belongs is an error, not
    read as a number), ids are unique and a camera is not its own neighbour."""
    path = Path(path)
    doc = read_toml(path, "layout")
    if not isinstance(doc.get("map"), dict) or not isinstance(doc.get("camera"), list):
        raise InputError(f"{path}: layout needs [map] width/height and [[camera]] id/rect")
    size = (_int(path, doc["map"], "width", "[map]"), _int(path, doc["map"], "height", "[map]"))
    site = _site(path, doc.get("site", "default"))
    tables = _camera_tables(path, doc["camera"])
    rects = {cid: _ints(path, c, "rect", f"camera {cid}") for cid, c in tables.items()}
    _check_rects(path, size, rects)
    inferred = inferred_neighbours(rects)
    cams = []
    for cid, c in tables.items():
        nbrs = tuple(sorted(_ints(path, c, "neighbours", f"camera {cid}"))) if "neighbours" in c else inferred[cid]
        _check_neighbours(path, cid, nbrs, rects)
        endpoint = c.get("endpoint")
        typed(c, "endpoint", str, None, f"{path}: camera {cid}")
        cams.append(CameraView(cid, rects[cid], nbrs, endpoint))
    _check_symmetric(path, cams)
    return Layout(size, tuple(sorted(cams, key=lambda c: c.id)), site)


def _int(path: Path, table: dict, key: str, where: str) -> int:
    return typed(table, key, int, where=f"{path}: {where}")


def _ints(path: Path, table: dict, key: str, where: str) -> tuple[int, ...]:
    value = table.get(key)
    if not isinstance(value, list) or any(isinstance(v, bool) or not isinstance(v, int) for v in value):
        raise InputError(f"{path}: {where} {key} must be a list of integers, not {value!r}")
    return tuple(value)


def _site(path: Path, value: object) -> str:
    """The site name becomes a segment of every Zenoh key, so key-space characters (*, $, /, ...)
    would turn it into a wildcard over other sites' keys."""
    if not isinstance(value, str) or not SITE_NAME.fullmatch(value):
        raise InputError(f"{path}: site must be 1 to 64 of A-Z a-z 0-9 _ . - (it is part of every "
                         f"network key), not {value!r}")
    return value


def _camera_tables(path: Path, items: list) -> dict[int, dict]:
    """The [[camera]] tables by id; a repeated id is an error (the first would silently vanish)."""
    tables: dict[int, dict] = {}
    for c in items:
        if not isinstance(c, dict):
            raise InputError(f"{path}: every [[camera]] must be a table")
        cid = _int(path, c, "id", "[[camera]]")
        if cid < 0:
            raise InputError(f"{path}: camera id {cid} is negative")
        if cid in tables:
            raise InputError(f"{path}: camera id {cid} appears twice")
        tables[cid] = c
    return tables


def _check_neighbours(path: Path, cid: int, nbrs: tuple[int, ...], rects: dict) -> None:
    if cid in nbrs:
        raise InputError(f"{path}: camera {cid} lists itself as a neighbour")
    if len(set(nbrs)) != len(nbrs):
        raise InputError(f"{path}: camera {cid} lists a neighbour twice")
    unknown = [n for n in nbrs if n not in rects or intersect(rects[cid], rects[n]) is None]
    if unknown:
        raise InputError(f"{path}: camera {cid} lists neighbours {unknown} whose views do not overlap its own")


def _check_rects(path: Path, size: tuple[int, int], rects: dict) -> None:
    if len(rects) == 0:
        raise InputError(f"{path}: layout has no cameras")
    if size[0] <= 0 or size[1] <= 0:
        raise InputError(f"{path}: [map] width and height must be positive")
    for cid, r in rects.items():
        if len(r) != 4 or r[2] <= 0 or r[3] <= 0:
            raise InputError(f"{path}: camera {cid} rect must be [x0, y0, width, height] with positive size")
        if r[0] < 0 or r[1] < 0 or r[0] + r[2] > size[0] or r[1] + r[3] > size[1]:
            raise InputError(f"{path}: camera {cid} view {list(r)} leaves the {size[0]}x{size[1]} map")


def _check_symmetric(path: Path, cams: list[CameraView]) -> None:
    nbrs = {c.id: set(c.neighbours) for c in cams}
    for a, bs in nbrs.items():
        for b in bs:
            if a not in nbrs[b]:
                raise InputError(f"{path}: camera {a} lists {b} as a neighbour but not the other way round")


def dump_layout(layout: Layout) -> str:
    """The TOML text `load_layout` reads back."""
    lines = [f'site = "{layout.site}"', "", "[map]", f"width = {layout.map_size[0]}",
             f"height = {layout.map_size[1]}"]
    for c in layout.cameras:
        lines += ["", "[[camera]]", f"id = {c.id}", f"rect = {list(c.rect)}", f"neighbours = {list(c.neighbours)}"]
        if c.endpoint:
            lines.append(f'endpoint = "{c.endpoint}"')
    return "\n".join(lines) + "\n"
