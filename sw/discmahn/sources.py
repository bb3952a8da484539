"""Where the cameras' views come from: one dispatch for every kind of source.

A `Source` names what is mapped (the built-in warehouse, an overhead image, a ROS map_server map
or a Moving AI grid); `camera_views` turns it into each camera's own occupancy view for a layout,
and `camera_view` into one camera's (the networked camera, which computes only what it needs).
The `map` command, the layout file's `[source]` table and the networked camera all come here,
so a source means the same thing everywhere. Images are turned into occupancy by each camera on
its own crop (mean shift + histogram), never globally.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from discmahn import occupancy
from discmahn.config import MAX_MAP_PX, CameraGrid, check_seed, typed
from discmahn.errors import InputError
from discmahn.layout import Layout, Rect, builtin_layout, grid_layout, load_layout

KINDS = ("builtin", "image", "ros_map", "movingai")


@dataclass(frozen=True)
class Source:
    """What is mapped. `path` is for the file kinds; `seed`, `rendered` and `grid` for the built-in
    warehouse (`rendered`: cameras segment a rendered camera image, as `map --builtin` does; else
    they get the generated occupancy, the quick start of a networked layout); `cell_px` scales a
    Moving AI grid to pixels."""

    kind: str
    path: Path | None = None
    seed: int = 0
    rendered: bool = False
    cell_px: int = 8
    grid: CameraGrid = field(default_factory=CameraGrid)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"unknown source kind {self.kind!r} (one of {', '.join(KINDS)})")
        if self.kind != "builtin" and self.path is None:
            raise InputError(f"a {self.kind} source needs a path")
        check_seed(self.seed)
        if not isinstance(self.cell_px, int) or isinstance(self.cell_px, bool) or self.cell_px < 1:
            raise InputError(f"cell_px must be a positive integer, got {self.cell_px!r}")

    def describe(self) -> dict:
        """The source as graph.json records it."""
        if self.kind == "builtin":
            return {"kind": "builtin", "seed": self.seed, "rendered": self.rendered}
        out = {"kind": self.kind, "path": str(self.path)}
        return {**out, "cell_px": self.cell_px} if self.kind == "movingai" else out


@dataclass
class GlobalMap:
    """A source read whole: a camera image to segment per view, or a ready occupancy mask.

    `truth` is the generated occupancy of the built-in warehouse (tests and the IoU figure only:
    cameras never see it when `image` is set). `ros` keeps a ROS map's metadata (resolution,
    origin) for outputs in the map frame.
    """

    image: np.ndarray | None = None
    free: np.ndarray | None = None
    truth: np.ndarray | None = None
    ros: occupancy.RosMap | None = None

    @property
    def size(self) -> tuple[int, int]:
        a = self.image if self.image is not None else self.free
        return int(a.shape[1]), int(a.shape[0])

    def view(self, rect: Rect) -> np.ndarray:
        """One camera's occupancy view: its own crop, segmented by itself when it is an image."""
        if self.image is not None:
            return occupancy.from_image(crop(self.image, rect))
        return crop(self.free, rect).copy()


def source_from_table(table: dict, base: Path, where: object) -> Source:
    """A layout file's `[source]` table (`kind`, `path` relative to the layout file, and for the
    built-in warehouse `seed`, `rendered`, `rows`, `cols`, `view`, `overlap`; `cell_px`)."""
    default, grid = Source("builtin"), CameraGrid()
    where = f"{where}: [source]"
    known = {"kind", "path", "seed", "rendered", "cell_px", "rows", "cols", "view", "overlap"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise InputError(f"{where} has unknown fields {unknown}")
    kind = typed(table, "kind", str, "builtin", where)
    path = table.get("path")
    if path is not None:
        path = Path(typed(table, "path", str, "", where))
        path = path if path.is_absolute() else base / path
    view = tuple(typed(table, "view", list, list(grid.view), where))
    if len(view) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) for v in view):
        raise InputError(f"{where} view must be [width, height] in pixels")
    cam_grid = CameraGrid(typed(table, "rows", int, grid.rows, where), typed(table, "cols", int, grid.cols, where),
                          view, typed(table, "overlap", int, grid.overlap, where))
    return Source(kind, path, typed(table, "seed", int, default.seed, where),
                  typed(table, "rendered", bool, default.rendered, where),
                  typed(table, "cell_px", int, default.cell_px, where), cam_grid)


def read_source(source: Source) -> GlobalMap:
    """The whole source, checked against the size limit before the large arrays are made."""
    if source.kind == "builtin":
        truth = _warehouse(source)
        if not source.rendered:
            return GlobalMap(free=truth, truth=truth)
        from discmahn.render import render_camera_image

        return GlobalMap(image=render_camera_image(truth, seed=source.seed), truth=truth)
    if source.kind == "image":
        return GlobalMap(image=_checked(occupancy.read_image(source.path), source.path))
    if source.kind == "ros_map":
        ros = occupancy.load_ros_map(source.path)
        return GlobalMap(free=_checked(ros.free, source.path), ros=ros)
    cells = occupancy.load_movingai_cells(source.path)
    check_map_size(cells.shape[1] * source.cell_px, cells.shape[0] * source.cell_px, source.path)
    return GlobalMap(free=occupancy.scale_cells(cells, source.cell_px))


def _warehouse(source: Source) -> np.ndarray:
    from discmahn.envgen import warehouse

    g = source.grid
    return warehouse(g.rows, g.cols, g.view, g.overlap, seed=source.seed)


def check_map_size(width: int, height: int, what: object) -> None:
    """InputError for a map larger than MAX_MAP_PX pixels, before it is allocated."""
    if width * height > MAX_MAP_PX:
        side = math.isqrt(MAX_MAP_PX)
        raise InputError(f"{what}: a {width}x{height} px map is larger than the limit of {MAX_MAP_PX} px "
                         f"({side}x{side})")


def _checked(array: np.ndarray, path: object) -> np.ndarray:
    check_map_size(array.shape[1], array.shape[0], path)
    return array


def source_layout(source: Source, size: tuple[int, int], layout_path: Path | None = None,
                  grid: tuple[int, int] | None = None, view: tuple[int, int] | None = None,
                  overlap: int | None = None) -> Layout:
    """The cameras over a source of `size` (width, height): a layout file, else a grid (the built-in
    warehouse's own grid, or rows x cols views sized to cover the map)."""
    if layout_path is not None:
        return load_layout(layout_path)
    defaults = CameraGrid()
    overlap = defaults.overlap if overlap is None else overlap
    if source.kind == "builtin":
        g = source.grid
        return builtin_layout(g.rows, g.cols, g.view, g.overlap)
    rows, cols = grid or (defaults.rows, defaults.cols)
    return grid_layout(size, rows, cols, view, overlap)


def crop(array: np.ndarray, rect: Rect) -> np.ndarray:
    """The part of a global array (mask or image) one camera sees."""
    x0, y0, w, h = rect
    return array[y0 : y0 + h, x0 : x0 + w]


def camera_views(gmap: GlobalMap, layout: Layout) -> dict[int, np.ndarray]:
    """Every camera's own occupancy view of the source."""
    layout.check_map(*gmap.size)
    return {cam.id: gmap.view(cam.rect) for cam in layout.cameras}


def camera_view(source: Source, layout: Layout, cam_id: int) -> np.ndarray:
    """One camera's own occupancy view (the networked camera computes only its own: a rendered
    built-in camera renders just its window, which equals that crop of the whole image)."""
    rect = layout.camera(cam_id).rect
    if source.kind == "builtin" and source.rendered:
        from discmahn.render import render_camera_image

        truth = _warehouse(source)
        layout.check_map(truth.shape[1], truth.shape[0])
        return occupancy.from_image(render_camera_image(truth, seed=source.seed, rect=rect))
    gmap = read_source(source)
    layout.check_map(*gmap.size)
    return gmap.view(rect)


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


def views_from_map(free: np.ndarray, layout: Layout) -> dict[int, np.ndarray]:
    """Each camera's own subview of a global occupancy map."""
    return camera_views(GlobalMap(free=free), layout)


def views_from_image(image: np.ndarray, layout: Layout) -> dict[int, np.ndarray]:
    """Each camera turns its own part of the image into occupancy (mean shift + histogram)."""
    return camera_views(GlobalMap(image=image), layout)
