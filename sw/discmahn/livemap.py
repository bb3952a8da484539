"""The living map, in one process: every camera watches its frames and keeps its graph current.

Per camera and frame (`LiveMap.step`):
1. change detection against the camera's reference view, by tiles (`changes.ChangeDetector`);
   tiles whose change persisted `persist_s` are static, the rest are transient obstacles;
2. only the static tiles are segmented again (mean shift of a crop round their pixels that moved
   plus `seg_margin_px`, against the floor model of the camera's first full segmentation);
3. the planning mask is recomputed where the occupancy changed (obstacles grown by the
   clearance, neighbours' obstacles within the clearance beyond the view's edges included) and
   the graph repaired locally (`repair.repair_graph`); a neighbour whose mask changed beyond its
   edge is repaired as well;
4. a change reaching a border band recomputes that camera's gateways, and each pair concerned
   agrees its transition points again (both sides run `transitions_between` on the same two
   gateway lists); both cameras attach the new points.
Every camera's graph has a version that rises with each change of it. In this process the
neighbours' gateways are read directly; over the network they would be requested.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from discmahn.changes import ChangeDetector
from discmahn.config import LiveOptions, MappingOptions
from discmahn.errors import InputError
from discmahn.frames import Frame
from discmahn.gateways import Gateway, band, camera_gateways, facing_side, transitions_between
from discmahn.gng.backends import Backend, make_backend
from discmahn.layout import Layout, Rect
from discmahn.lineofsight import inflate_obstacles
from discmahn.clearance import grown_views
from discmahn.mapping import border_width, build_camera_graphs, camera_seed, exchange_gateways
from discmahn.occupancy import FloorModel, segment_part, segment_view
from discmahn.repair import FreeAreas, attach_transition_points, mask_box, repair_graph
from discmahn.sources import compose
from discmahn.waypoints import CameraGraph, TransitionPoint, join_pieces


@dataclass
class LiveCamera:
    """What one camera keeps between frames."""

    graph: CameraGraph
    view: np.ndarray  # its own occupancy (True = free)
    model: FloorModel
    detector: ChangeDetector
    gateways: dict[int, list[Gateway]]
    version: int = 0
    transient: list[Rect] = field(default_factory=list)  # global px


def segment_tiles(image: np.ndarray, view: np.ndarray, model: FloorModel, detector: ChangeDetector,
                  tiles: np.ndarray, moved: np.ndarray, margin: int) -> np.ndarray:
    """The view's occupancy with the given tiles segmented again from `image`.

    Mean shift costs some 2 us a pixel, so per 8-connected group of tiles only the box round the
    pixels that moved is segmented, with `margin` pixels of context; what is written back is that
    box grown by the context mean shift does not need (`margin` less its spatial radius), inside
    the tiles. The rest of those tiles did not move and keeps its occupancy."""
    out = view.copy()
    h, w = view.shape
    mask = detector.tile_mask(tiles)
    pad = max(0, margin - model.spatial_radius)
    n, labels = cv2.connectedComponents(tiles.astype(np.uint8), connectivity=8)
    for k in range(1, n):
        box = mask_box(moved & detector.tile_mask(labels == k))
        if box is None:
            continue
        x0, y0, x1, y1 = box
        ax, ay, bx, by = max(0, x0 - pad), max(0, y0 - pad), min(w, x1 + pad), min(h, y1 + pad)
        cx, cy, dx, dy = max(0, x0 - margin), max(0, y0 - margin), min(w, x1 + margin), min(h, y1 + margin)
        part = segment_part(image[cy:dy, cx:dx], model, (cx, cy))[ay - cy : by - cy, ax - cx : bx - cx]
        where = mask[ay:by, ax:bx]
        out[ay:by, ax:bx][where] = part[where]
    return out


class LiveMap:
    """All cameras of a layout, mapped from a first frame and kept current frame by frame."""

    def __init__(self, layout: Layout, first: Frame, opts: MappingOptions = MappingOptions(),
                 live: LiveOptions = LiveOptions(), backend: str | Backend = "cpu", progress: bool = False) -> None:
        if first.problem is not None:
            raise InputError(f"the first frame cannot be mapped: {first.problem}")
        self.layout, self.opts, self.live = layout, opts, live
        self.backend = make_backend(backend) if isinstance(backend, str) else backend
        segmented = {cam.id: segment_view(first.views[cam.id]) for cam in layout.cameras}
        views = {cid: s[0] for cid, s in segmented.items()}
        graphs, self.transitions, _ = build_camera_graphs(views, layout, opts, self.backend, progress)
        gateways = exchange_gateways(grown_views(views, layout, compose(views, layout), opts.clearance), layout, opts)
        self.cameras = {
            g.id: LiveCamera(g, views[g.id], segmented[g.id][1], ChangeDetector(first.views[g.id], live), gateways[g.id])
            for g in graphs
        }
        self.free = compose(views, layout)  # the hall as the cameras see it (for the clearance at edges)
        self._repairs = 0
        compile_kernels()

    @property
    def graphs(self) -> list[CameraGraph]:
        return [c.graph for c in self.cameras.values()]

    @property
    def versions(self) -> dict[int, int]:
        return {cid: c.version for cid, c in self.cameras.items()}

    def transient(self) -> list[Rect]:
        """Every camera's transient obstacles now (global px)."""
        return [r for c in self.cameras.values() for r in c.transient]

    def step(self, frame: Frame) -> list[dict]:
        """Take one frame: detect, segment, repair, agree borders. Returns the log of what changed."""
        if frame.problem is not None:
            return [{"frame": frame.index, "t": frame.t, "kind": "skipped", "problem": frame.problem}]
        log: list[dict] = []
        dirty: set[tuple[int, int]] = set()
        bumped: set[int] = set()
        for cam in self.layout.cameras:
            entry = self._camera_step(cam.id, frame, dirty, bumped)
            if entry is not None:
                log.append(entry)
        if dirty:
            start, cpu = time.perf_counter(), time.process_time()
            changed, attach = self._agree(dirty, bumped)
            serial = (time.perf_counter() - start) * 1000
            serial_cpu = (time.process_time() - cpu) * 1000
            # each camera attaches its own points on its own hardware, as it repairs its own graph:
            # the agreement costs the pairs' transitions_between plus the slowest camera's attaching
            ms = serial - sum(a for a, _ in attach.values()) + max((a for a, _ in attach.values()), default=0.0)
            cpu_ms = serial_cpu - sum(c for _, c in attach.values()) + max((c for _, c in attach.values()), default=0.0)
            for entry in log:
                if entry["kind"] == "static":
                    entry["transition_ms"] = round(ms, 3)
                    entry["transition_cpu_ms"] = round(cpu_ms, 3)
                    entry["transition_serial_ms"] = round(serial, 3)
                    entry["transitions_changed"] = changed
        for entry in log:
            if entry["kind"] == "static":
                entry["versions"] = {str(c): self.cameras[c].version for c in sorted(bumped)}
        return log

    def _camera_step(self, cid: int, frame: Frame, dirty: set, bumped: set) -> dict | None:
        cam = self.cameras[cid]
        image = frame.views.get(cid)
        base = {"frame": frame.index, "t": round(frame.t, 4), "camera": cid}
        if image is None or image.shape[:2] != cam.view.shape:
            return {**base, "kind": "skipped", "problem": f"camera {cid}: no frame of its view's size"}
        cpu = time.process_time()
        seen = observe_frame(cam, image, frame.t, self.live)
        if seen.blank:
            return {**base, "kind": "blank", "problem": f"camera {cid}: the frame is blank (covered or blinded), "
                                                        "the map is kept"}
        if seen.rect is None:
            return None
        start = time.perf_counter()
        stats = self._occupancy_changed(cid, seen.rect, dirty, bumped)
        repair_ms = (time.perf_counter() - start) * 1000
        return {**base, "kind": "static", "rect": list(seen.rect), "area_px": seen.area_px,
                "detect_ms": round(seen.detect_ms, 3), "segment_ms": round(seen.segment_ms, 3),
                "repair_ms": round(repair_ms, 3), "cpu_ms": round((time.process_time() - cpu) * 1000, 3),
                "transition_ms": 0.0, "transition_cpu_ms": 0.0, "transition_serial_ms": 0.0, "transitions_changed": [],
                **stats}

    def _occupancy_changed(self, cid: int, rect: Rect, dirty: set, bumped: set) -> dict:
        """Camera cid's own occupancy changed inside `rect` (global): refresh the composed hall,
        then repair every camera whose planning mask changed (itself, and a neighbour within the
        clearance of its edge)."""
        x, y, w, h = rect
        self._compose(rect)
        r = int(math.ceil(self.opts.clearance))
        grown = (x - r, y - r, w + 2 * r, h + 2 * r)
        touched = [cid] + [n for n in self.layout.camera(cid).neighbours if _meets(self.layout.camera(n).rect, grown)]
        totals = {"waypoints_removed": 0, "waypoints_added": 0, "full_join": False, "cameras": []}
        for c in touched:
            result = self._repair(c, grown, dirty)
            if result is None:
                continue
            bumped.add(c)
            totals["cameras"].append(c)
            totals["waypoints_removed"] += result.removed
            totals["waypoints_added"] += result.added
            totals["full_join"] |= result.full_join
        return totals

    def _compose(self, rect: Rect) -> None:
        """The composed hall inside rect again: free where every camera that sees a pixel says so."""
        x, y, w, h = rect
        patch = np.ones((h, w), dtype=bool)
        for cam in self.layout.cameras:
            cx, cy, cw, ch = cam.rect
            ax, ay, bx, by = max(x, cx), max(y, cy), min(x + w, cx + cw), min(y + h, cy + ch)
            if ax < bx and ay < by:
                patch[ay - y : by - y, ax - x : bx - x] &= self.cameras[cam.id].view[ay - cy : by - cy, ax - cx : bx - cx]
        self.free[y : y + h, x : x + w] = patch

    def _repair(self, cid: int, grown: Rect, dirty: set):
        """Repair camera cid's graph if its planning mask changed inside `grown` (global)."""
        cam = self.cameras[cid]
        safe = self._planning_mask(cid, grown)
        changed = safe != cam.graph.free
        if not changed.any():
            return None
        self._repairs += 1
        seed = camera_seed(self.opts.seed, cid) + self._repairs
        result = repair_graph(cam.graph, safe, changed, self.opts, self.live, self.backend, seed % 2**32)
        cam.graph = result.graph
        cam.version += 1
        self._borders(cid, changed, dirty)
        return result

    def _planning_mask(self, cid: int, grown: Rect) -> np.ndarray:
        """Camera cid's planning mask with the part near `grown` (global) computed again: its own
        view inside, the composed hall beyond its edges, obstacles grown by the clearance."""
        cam = self.cameras[cid]
        if self.opts.clearance <= 0:
            return cam.view.copy()
        r = int(math.ceil(self.opts.clearance))
        vx, vy, vw, vh = self.layout.camera(cid).rect
        gx, gy, gw, gh = grown
        ax, ay = max(vx, gx - r), max(vy, gy - r)  # the part of the view to redo
        bx, by = min(vx + vw, gx + gw + r), min(vy + vh, gy + gh + r)
        safe = cam.graph.free.copy()
        if ax >= bx or ay >= by:
            return safe
        ex, ey = max(0, ax - r), max(0, ay - r)
        fx, fy = min(self.free.shape[1], bx + r), min(self.free.shape[0], by + r)
        around = self.free[ey:fy, ex:fx].copy()
        ix, iy = max(ex, vx), max(ey, vy)
        jx, jy = min(fx, vx + vw), min(fy, vy + vh)
        around[iy - ey : jy - ey, ix - ex : jx - ex] = cam.view[iy - vy : jy - vy, ix - vx : jx - vx]
        grown_free = inflate_obstacles(around, self.opts.clearance)
        safe[ay - vy : by - vy, ax - vx : bx - vx] = grown_free[ay - ey : by - ey, ax - ex : bx - ex]
        return safe

    def _borders(self, cid: int, changed: np.ndarray, dirty: set) -> None:
        """Gateways again when the change reaches a border band; the pairs concerned go to `dirty`."""
        hit = border_hits(self.layout, cid, self.opts, changed)
        if hit:
            cam = self.cameras[cid]
            cam.gateways = camera_gateways(cam.graph.free, self.layout, cid, border_width(self.layout, cid, self.opts))
            dirty.update((min(cid, nb), max(cid, nb)) for nb in hit)

    def _agree(self, dirty: set, bumped: set) -> tuple[list[str], dict[int, tuple[float, float]]]:
        """Each dirty pair agrees its transitions again; every camera of a changed pair then
        attaches its new list once (a camera in several pairs, as where four cameras meet, too).
        Returns the pairs that changed and each attaching camera's wall and CPU ms."""
        changed = []
        times: dict[int, tuple[float, float]] = {}
        attach: set[int] = set()
        pairs: set[tuple[int, int]] = set()
        for a, b in sorted(dirty):
            new = transitions_between(a, self.cameras[a].gateways[b], b, self.cameras[b].gateways[a],
                                      self.layout.overlap(a, b))
            if new == self.transitions[(a, b)]:
                continue
            self.transitions[(a, b)] = new
            changed.append(f"{a}-{b}")
            attach.update((a, b))
            pairs.add((a, b))
        for cid in sorted(attach):
            start, cpu = time.perf_counter(), time.process_time()
            cam = self.cameras[cid]
            graph = attach_transition_points(cam.graph, self._points_of(cid), self.opts)
            # P's edge to a neighbour stands while the two share a transition point (both sides)
            graph.neighbours = linked_neighbours(graph.neighbours, self.layout.camera(cid).neighbours,
                                                 {tp.neighbour for tp in graph.transition_points},
                                                 {b if a == cid else a for a, b in pairs if cid in (a, b)})
            cam.graph = graph
            if cid not in bumped:
                cam.version += 1
                bumped.add(cid)
            times[cid] = ((time.perf_counter() - start) * 1000, (time.process_time() - cpu) * 1000)
        return changed, times

    def _points_of(self, cid: int) -> list[TransitionPoint]:
        """Camera cid's transition points, in the pipeline's order (pair by pair)."""
        return [TransitionPoint(t.key, t.b if t.a == cid else t.a, t.point)
                for pair, ts in self.transitions.items() if cid in pair for t in ts]

    def close(self) -> None:
        self.backend.close()



@dataclass
class Observation:
    """What one frame did to one camera's occupancy: nothing, blank, or a change inside `rect`."""

    blank: bool = False
    rect: Rect | None = None  # global px of the pixels whose occupancy changed
    area_px: int = 0
    detect_ms: float = 0.0
    segment_ms: float = 0.0


def observe_frame(cam: LiveCamera, image: np.ndarray, t: float, live: LiveOptions) -> Observation:
    """Steps 1 and 2 for one camera and frame (its own view, of its view's size): detect the
    changed tiles, keep the transient ones as obstacles (`cam.transient`), segment the static ones
    again and make them the camera's occupancy (`cam.view`) and reference. The caller repairs the
    graph inside the returned rectangle: in process (LiveMap) or in the camera's own process."""
    start = time.perf_counter()
    det = cam.detector.observe(image, t)
    detect_ms = (time.perf_counter() - start) * 1000
    if det.blank:
        return Observation(blank=True, detect_ms=detect_ms)
    x0, y0 = cam.graph.subview[:2]
    cam.transient = [(x + x0, y + y0, w, h) for x, y, w, h in det.transient]
    if not det.ready.any():
        return Observation(detect_ms=detect_ms)
    start = time.perf_counter()
    new_view = segment_tiles(image, cam.view, cam.model, cam.detector, det.ready, det.moved, live.seg_margin_px)
    segment_ms = (time.perf_counter() - start) * 1000
    cam.detector.accept(image, det.ready)
    diff = new_view != cam.view
    if not diff.any():
        return Observation(detect_ms=detect_ms, segment_ms=segment_ms)
    cam.view = new_view
    bx0, by0, bx1, by1 = mask_box(diff)
    return Observation(False, (bx0 + x0, by0 + y0, bx1 - bx0, by1 - by0), int(diff.sum()), detect_ms, segment_ms)


def border_hits(layout: Layout, cid: int, opts: MappingOptions, changed: np.ndarray) -> list[int]:
    """The neighbours whose border band (in camera cid's view) holds a pixel of `changed` (its
    local mask of pixels whose planning state changed): the pairs to agree again."""
    view = layout.camera(cid)
    width = border_width(layout, cid, opts)
    x0, y0 = view.rect[:2]
    hit = []
    for nb in view.neighbours:
        bx, by, bw, bh = band(view.rect, facing_side(view.rect, layout.camera(nb).rect), width)
        if changed[by - y0 : by - y0 + bh, bx - x0 : bx - x0 + bw].any():
            hit.append(nb)
    return hit


def own_planning_mask(view: np.ndarray, safe: np.ndarray, rect: Rect, origin: tuple[int, int],
                      clearance: float) -> np.ndarray:
    """A camera's planning mask `safe` with the part near `rect` (global) grown again from its own
    view alone (a networked camera sees no neighbour's occupancy): the same as growing the whole
    view, at the cost of the changed part and the clearance round it."""
    if clearance <= 0:
        return view.copy()
    r = math.ceil(clearance)
    h, w = view.shape
    x, y, rw, rh = rect[0] - origin[0], rect[1] - origin[1], rect[2], rect[3]
    ax, ay, bx, by = max(0, x - r), max(0, y - r), min(w, x + rw + r), min(h, y + rh + r)
    ex, ey, fx, fy = max(0, ax - r), max(0, ay - r), min(w, bx + r), min(h, by + r)
    out = safe.copy()
    if ax < bx and ay < by:
        grown = inflate_obstacles(view[ey:fy, ex:fx], clearance)
        out[ay:by, ax:bx] = grown[ay - ey : by - ey, ax - ex : bx - ex]
    return out


def linked_neighbours(current: list[int], layout_neighbours: tuple[int, ...], sharing: set[int],
                      agreed: set[int]) -> list[int]:
    """A camera's edges in P after the pairs with `agreed` neighbours agreed again: a neighbour it
    shares a transition point with (`sharing`) is linked, one of those pairs that shares none is
    not; the other pairs keep what they had. In the layout's order."""
    keep = set(current) - agreed | (sharing & agreed)
    return [n for n in layout_neighbours if n in keep]


def compile_kernels() -> None:
    """Run each compiled kernel of a frame's update once on a tiny input, at start-up: Numba
    compiles (or loads from its cache) on first call, and no frame should wait for that."""
    tiny = np.zeros((2, 2, 3), dtype=np.uint8)
    ChangeDetector(tiny, LiveOptions(tile_px=4))._moved(tiny, tiny)
    FreeAreas(np.ones((2, 2), dtype=bool), 1).one_piece_each(np.zeros((2, 2)), np.array([[0, 1]]))
    join_pieces(np.array([[0.0, 0.0], [3.0, 0.0]]), np.zeros((0, 2), dtype=np.int64), np.ones((1, 4), dtype=bool))


def _meets(a: Rect, b: Rect) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]
