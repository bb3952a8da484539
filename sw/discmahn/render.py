"""Synthetic overhead camera images of an occupancy map, to test the image path against truth.

A ground-truth free mask becomes what a ceiling camera would see: a concrete floor (multi-scale
noise, darker expansion joints and stains, all still floor-coloured), shelves and boxes drawn as
coloured blocks (one palette colour per connected obstacle, dark frame edges, a per-box grid of
slightly different shades), soft cast shadows on the floor, a linear illumination gradient,
vignetting and Gaussian sensor noise. Every random choice comes from `seed`.
"""
from __future__ import annotations

import cv2
import numpy as np

from discmahn.errors import InputError

# BGR colours of racking and goods: orange and blue beams, cardboard, green and red pallets,
# yellow guards, dark grey steel, white shrink-wrap
PALETTE = np.array(
    [
        [20, 110, 230],
        [170, 90, 30],
        [70, 120, 175],
        [60, 140, 60],
        [50, 50, 180],
        [20, 200, 230],
        [55, 55, 60],
        [120, 60, 120],
        [250, 250, 252],
    ],
    dtype=np.float32,
)
WHITE = len(PALETTE) - 1  # shrink-wrap is white whatever the exposure: no brightness jitter
CONCRETE_BGR = np.array([150.0, 156.0, 160.0], dtype=np.float32)


MARGIN_PX = 32  # context a window needs around it: shadow blur and offset, frame edges, cubic noise


def render_camera_image(
    free: np.ndarray,
    seed: int,
    *,
    rect: tuple[int, int, int, int] | None = None,
    illumination: float = 0.15,
    vignette: float = 0.25,
    shadow: float = 0.15,
    noise_sigma: float = 3.0,
) -> np.ndarray:
    """uint8 BGR image (rows, cols, 3) of the free mask as an overhead camera sees it.

    `rect` (x0, y0, width, height) renders only that window of the global mask, and the result is
    exactly that crop of the whole image: every random field is drawn for the whole map from
    `seed` (cheap: coarse grids, one value per obstacle, per-row noise streams) and evaluated
    only in the window, with MARGIN_PX of context for the filters. So a networked camera renders
    only its own view. `illumination` is the relative brightness change across the image,
    `vignette` the darkening in the corners, `shadow` how much darker the floor is beside an
    obstacle.
    """
    _check_mask(free)
    h, w = free.shape
    x0, y0, vw, vh = (0, 0, w, h) if rect is None else rect
    if not (0 <= x0 and 0 <= y0 and vw > 0 and vh > 0 and x0 + vw <= w and y0 + vh <= h):
        raise InputError(f"render window {[x0, y0, vw, vh]} leaves the {w}x{h} map")
    win = _Window(x0, y0, vw, vh, w, h)
    rng = np.random.default_rng(seed)
    occupied = ~free
    image = _floor(win, rng)
    image *= 1.0 - shadow * win.inner(_shadow(win.outer(occupied)))[..., None]
    inner_occupied = win.crop(occupied)
    image[inner_occupied] = _objects(occupied, win, rng)
    image *= _lighting(win, illumination, vignette, rng)[..., None]
    image += np.float32(noise_sigma) * _sensor_noise(win, int(rng.integers(1, 2**31)))
    return np.clip(image, 0, 255).astype(np.uint8)


class _Window:
    """The rendered window of a (width x height) map, and the same window grown by MARGIN_PX."""

    def __init__(self, x0: int, y0: int, w: int, h: int, map_w: int, map_h: int) -> None:
        self.x0, self.y0, self.w, self.h, self.map_w, self.map_h = x0, y0, w, h, map_w, map_h
        self.ox0, self.oy0 = max(0, x0 - MARGIN_PX), max(0, y0 - MARGIN_PX)
        self.ox1, self.oy1 = min(map_w, x0 + w + MARGIN_PX), min(map_h, y0 + h + MARGIN_PX)

    def crop(self, a: np.ndarray) -> np.ndarray:
        return a[self.y0 : self.y0 + self.h, self.x0 : self.x0 + self.w]

    def outer(self, a: np.ndarray) -> np.ndarray:
        return a[self.oy0 : self.oy1, self.ox0 : self.ox1]

    def inner(self, outer: np.ndarray) -> np.ndarray:
        """The window's part of an array the size of `outer`."""
        dy, dx = self.y0 - self.oy0, self.x0 - self.ox0
        return outer[dy : dy + self.h, dx : dx + self.w]


def _check_mask(free: np.ndarray) -> None:
    if not isinstance(free, np.ndarray) or free.dtype != bool or free.ndim != 2 or free.size == 0:
        raise InputError("render needs a non-empty 2-D bool free mask")


def _smooth_noise(win: _Window, cell: int, rng: np.random.Generator) -> np.ndarray:
    """Zero-mean unit noise varying over about `cell` pixels (bicubic upsampled white noise).

    The coarse grid covers the whole map; only the cells around the window are upsampled. With
    an integer factor, a pixel's bicubic weights and its 4x4 coarse neighbours do not depend on
    where the upsampled part starts, so the window equals the crop of the whole map's noise."""
    coarse = rng.standard_normal((win.map_h // cell + 2, win.map_w // cell + 2)).astype(np.float32)
    oy, ox = int(rng.integers(0, cell)), int(rng.integers(0, cell))
    gy0, gx0 = win.y0 + oy, win.x0 + ox  # window start in the upsampled grid
    cy0, cx0 = max(0, gy0 // cell - 3), max(0, gx0 // cell - 3)
    cy1 = min(coarse.shape[0], (gy0 + win.h) // cell + 4)
    cx1 = min(coarse.shape[1], (gx0 + win.w) // cell + 4)
    part = coarse[cy0:cy1, cx0:cx1]
    big = cv2.resize(part, (part.shape[1] * cell, part.shape[0] * cell), interpolation=cv2.INTER_CUBIC)
    return big[gy0 - cy0 * cell : gy0 - cy0 * cell + win.h, gx0 - cx0 * cell : gx0 - cx0 * cell + win.w]


def _floor(win: _Window, rng: np.random.Generator) -> np.ndarray:
    """Concrete: a base colour, mottling at three scales, stains and expansion joints."""
    tint = rng.uniform(-4, 4, 3).astype(np.float32)
    base = CONCRETE_BGR + np.float32(rng.uniform(-15, 15)) + tint
    grey = 5.0 * _smooth_noise(win, 48, rng) + 3.0 * _smooth_noise(win, 12, rng)
    grey += 2.0 * _smooth_noise(win, 3, rng)
    stains = _smooth_noise(win, 64, rng)
    grey -= 10.0 * np.clip(stains - 1.2, 0, None)
    pitch = int(rng.integers(96, 161))
    ys, xs = np.ogrid[win.y0 : win.y0 + win.h, win.x0 : win.x0 + win.w]
    ox, oy = int(rng.integers(0, pitch)), int(rng.integers(0, pitch))
    joints = ((xs + ox) % pitch == 0) | ((ys + oy) % pitch == 0)
    grey -= 14.0 * joints
    return base[None, None, :] + grey[..., None]


def _shadow(occupied: np.ndarray) -> np.ndarray:
    """Soft shadow in [0, 1] cast down-right of every obstacle by lights up-left of it."""
    h, w = occupied.shape
    shifted = np.zeros((h, w), dtype=np.float32)
    shifted[4:, 4:] = occupied[:-4, :-4]
    return cv2.GaussianBlur(shifted, (0, 0), 3.0)


def _objects(occupied: np.ndarray, win: _Window, rng: np.random.Generator) -> np.ndarray:
    """Colour (N, 3) of the window's occupied pixels in `np.nonzero` order: per-obstacle palette
    colour, a grid of boxes in slightly different shades, dark frame edges. Obstacles are labelled
    over the whole map, so an obstacle has one colour in every camera that sees it."""
    n, labels = cv2.connectedComponents(occupied.astype(np.uint8), connectivity=8)
    kind = rng.integers(0, len(PALETTE), n)
    colours = PALETTE[kind] * np.where(kind == WHITE, 1.0, rng.uniform(0.85, 1.15, n))[:, None]
    pitch = rng.integers(14, 33, n)
    offset = rng.integers(0, 32, (n, 2))
    salt = int(rng.integers(1, 2**31))
    inner = win.crop(occupied)
    ys, xs = np.nonzero(inner)
    label = win.crop(labels)[ys, xs]
    xs, ys = xs + win.x0, ys + win.y0
    gx, gy = xs + offset[label, 0], ys + offset[label, 1]
    shade = 0.88 + 0.24 * _hash_unit(gx // pitch[label], gy // pitch[label], label, salt)
    shade[(gx % pitch[label] == 0) | (gy % pitch[label] == 0)] *= 0.75
    depth = win.inner(cv2.distanceTransform(win.outer(occupied).astype(np.uint8), cv2.DIST_L2, 3))[inner]
    edge = depth <= 2.0
    # a dark frame, but a white one stays brighter than the floor
    shade[edge] *= np.where(kind[label[edge]] == WHITE, 0.85, 0.6)
    return (colours[label] * shade[:, None]).astype(np.float32)


def _hash_unit(a: np.ndarray, b: np.ndarray, c: np.ndarray, salt: int) -> np.ndarray:
    """Deterministic pseudo-random value in [0, 1) per (a, b, c) cell: one shade per box."""
    x = (a.astype(np.uint64) * np.uint64(73856093)) ^ (b.astype(np.uint64) * np.uint64(19349663))
    x ^= c.astype(np.uint64) * np.uint64(83492791) + np.uint64(salt)
    x = (x ^ (x >> np.uint64(13))) * np.uint64(0x5BD1E995)
    return ((x >> np.uint64(8)) % np.uint64(1000)).astype(np.float32) / 1000.0


def _lighting(win: _Window, illumination: float, vignette: float, rng: np.random.Generator) -> np.ndarray:
    """Multiplicative light: a gradient in a random direction times a radial vignette."""
    h, w = win.map_h, win.map_w
    ys, xs = np.mgrid[win.y0 : win.y0 + win.h, win.x0 : win.x0 + win.w].astype(np.float32)
    u, v = (xs - (w - 1) / 2) / max(w, h), (ys - (h - 1) / 2) / max(w, h)
    angle = rng.uniform(0, 2 * np.pi)
    gradient = 1.0 + illumination * (u * np.cos(angle) + v * np.sin(angle))
    r2 = (u * u + v * v) / (0.25 * (w * w + h * h) / max(w, h) ** 2)
    return gradient * (1.0 - vignette * r2)


def _sensor_noise(win: _Window, salt: int) -> np.ndarray:
    """Unit Gaussian noise per pixel and channel, one seeded stream per image row (whole width),
    so any window's noise is the crop of the whole image's."""
    rows = [np.random.default_rng([salt, y]).standard_normal((win.map_w, 3), dtype=np.float32)
            for y in range(win.y0, win.y0 + win.h)]
    return np.stack(rows)[:, win.x0 : win.x0 + win.w]
