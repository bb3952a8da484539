"""Per-camera change detection: which tiles of a frame differ from the view the map was made of.

A camera keeps a reference frame (the view its current map describes). Each new frame is compared
with it tile by tile, after a 5x5 box filter on both (sensor noise of sigma 3 becomes 0.6, far below
`change_level`) and after one global gain (the ratio of the two frames' mean brightness, so a
camera's exposure drifting is no change; a new object 5 % of the view moves it by about 3 %, some
5 grey levels, far below `change_level`). The illumination gradient and the vignetting are part of
both frames and cancel. A tile counts as changed when `change_min_px` of its pixels moved by more
than `change_level` grey levels in some channel.

Static versus transient: a changed tile starts a clock; when the tile looks different again (a
person walked on) the clock restarts. A tile whose change stayed put for `persist_s` is static:
it is handed on to be segmented again and joins the map. The others are transient obstacles,
reported as rectangles and never reshaping the graph.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit

from discmahn.config import LiveOptions
from discmahn.layout import Rect

GAIN_TOLERANCE = 0.01  # exposure changes smaller than this are left to change_level
SMOOTH_PX = 5  # the side of the box filter both frames get before they are compared


@dataclass
class Detection:
    """What one frame showed: tiles whose change persisted (to segment now), the rectangles of
    transient changes (view pixels), whether the frame was blank (covered or blinded), and the
    pixels that moved (so only their neighbourhood inside the ready tiles is segmented again)."""

    ready: np.ndarray  # (tiles_y, tiles_x) bool
    transient: list[Rect]
    blank: bool = False
    changed_tiles: int = 0
    moved: np.ndarray | None = None  # (view h, view w) bool; None when nothing changed


class ChangeDetector:
    """One camera's reference view and the clocks of its changed tiles."""

    def __init__(self, reference: np.ndarray, opts: LiveOptions = LiveOptions()) -> None:
        self.opts = opts
        self.shape = reference.shape
        t = opts.tile_px
        self.tiles = (-(-reference.shape[0] // t), -(-reference.shape[1] // t))
        self.reference = _smooth(reference)
        self.since = np.full(self.tiles, np.nan)  # when each tile's current change began
        self.snapshot = self.reference.copy()  # what each pending tile looked like then

    def observe(self, frame: np.ndarray, t: float) -> Detection:
        """Compare a frame with the reference and advance the tiles' clocks."""
        if frame.shape != self.shape:
            raise ValueError(f"frame of shape {frame.shape}, the camera's view is {self.shape}")
        if is_blank(frame, self.opts.blank_std):
            return Detection(np.zeros(self.tiles, bool), [], blank=True)
        current = _smooth(frame)
        moved, counts = self._moved(current, self.reference)
        changed = counts >= self.opts.change_min_px
        self.since[~changed] = np.nan
        if not changed.any():
            return Detection(changed, [])
        restart = changed & (np.isnan(self.since) | self._tiles_differ(current, self.snapshot))
        self.since[restart] = t
        self._copy_tiles(self.snapshot, current, restart)
        ready = changed & (t - self.since >= self.opts.persist_s - 1e-9)
        pending = changed & ~ready
        transient = _rects(moved & self.tile_mask(pending)) if pending.any() else []
        return Detection(ready, transient, changed_tiles=int(changed.sum()), moved=moved)

    def accept(self, frame: np.ndarray, tiles: np.ndarray) -> None:
        """The map now describes these tiles as they are in `frame`: they become the reference."""
        self._copy_tiles(self.reference, _smooth(frame), tiles)
        self.since[tiles] = np.nan

    def _moved(self, current: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels that moved by more than change_level in a channel, after one global gain, and
        how many did per tile (one compiled pass: the frame is read once, every frame and camera)."""
        gain = _brightness(current) / max(1.0, _brightness(reference))
        if abs(gain - 1.0) <= GAIN_TOLERANCE:
            gain = 1.0
        return _moved_pixels(current, reference, gain, float(self.opts.change_level), self.opts.tile_px,
                             *self.tiles)

    def _tiles_differ(self, current: np.ndarray, snapshot: np.ndarray) -> np.ndarray:
        return self._moved(current, snapshot)[1] >= self.opts.change_min_px

    def tile_mask(self, tiles: np.ndarray) -> np.ndarray:
        """The view pixels (rows, cols) the given tiles cover."""
        t = self.opts.tile_px
        big = np.repeat(np.repeat(tiles, t, axis=0), t, axis=1)
        return big[: self.shape[0], : self.shape[1]]

    def _copy_tiles(self, dst: np.ndarray, src: np.ndarray, tiles: np.ndarray) -> None:
        """Tile by tile, as slices (a view-sized boolean index costs some 3 ms a frame)."""
        t = self.opts.tile_px
        for ty, tx in zip(*np.nonzero(tiles)):
            dst[ty * t : (ty + 1) * t, tx * t : (tx + 1) * t] = src[ty * t : (ty + 1) * t, tx * t : (tx + 1) * t]


def is_blank(frame: np.ndarray, blank_std: float) -> bool:
    """A frame with almost no variation (all black, all white, a lens cap): nothing to map from."""
    _, std = cv2.meanStdDev(np.ascontiguousarray(frame[::4, ::4]).reshape(-1, 1))
    return float(std[0, 0]) < blank_std


def _brightness(frame: np.ndarray) -> float:
    """Mean grey level of every 8th pixel (an exposure estimate; a new object moves it a little)."""
    return float(np.mean(cv2.mean(np.ascontiguousarray(frame[::8, ::8]))[:3]))


@njit(cache=True)
def _moved_pixels(current: np.ndarray, reference: np.ndarray, gain: float, level: float, tile: int,
                  tiles_y: int, tiles_x: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, whether some channel of `current` is more than `level` from `reference` times
    `gain` (rounded and saturated as cv2.convertScaleAbs does; 1.0: no scaling), and per tile the
    count of such pixels."""
    scaled = np.empty(256, dtype=np.int64)  # the reference's grey levels after the gain
    for v in range(256):
        scaled[v] = v if gain == 1.0 else min(255, int(np.rint(v * gain)))
    above = int(np.floor(level))  # an integer difference exceeds level when it exceeds its floor
    h, w, channels = current.shape
    moved = np.zeros((h, w), dtype=np.bool_)
    counts = np.zeros((tiles_y, tiles_x), dtype=np.int64)
    for y in range(h):
        ty = y // tile
        for x in range(w):
            for c in range(channels):
                if abs(np.int64(current[y, x, c]) - scaled[reference[y, x, c]]) > above:
                    moved[y, x] = True
                    counts[ty, x // tile] += 1
                    break
    return moved, counts


def _smooth(frame: np.ndarray) -> np.ndarray:
    """The frame (uint8 BGR) after a 5x5 box filter: the noise averaged down."""
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    return cv2.blur(frame, (SMOOTH_PX, SMOOTH_PX))


def _rects(mask: np.ndarray) -> list[Rect]:
    """Bounding rectangles (x, y, w, h) of the 8-connected parts of a mask."""
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    return [tuple(int(v) for v in stats[k, :4]) for k in range(1, n)]
