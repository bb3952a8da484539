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
# the camera's defaults: relative light change across the image, corner darkening, shadow depth, noise
ILLUMINATION, VIGNETTE, SHADOW, NOISE_SIGMA = 0.15, 0.25, 0.15, 3.0


def render_camera_image(
    free: np.ndarray,
    seed: int,
    *,
    illumination: float = ILLUMINATION,
    vignette: float = VIGNETTE,
    shadow: float = SHADOW,
    noise_sigma: float = NOISE_SIGMA,
) -> np.ndarray:
    """uint8 BGR image (rows, cols, 3) of the free mask as an overhead camera sees it.

    `illumination` is the relative brightness change across the image, `vignette` the darkening
    in the corners, `shadow` how much darker the floor is right beside an obstacle.
    """
    _check_mask(free)
    rng = np.random.default_rng(seed)
    floor, colours, light = scene_layers(free, rng, illumination, vignette)
    return sensor_image(lit_scene(floor, colours, ~free, light, shadow), rng, noise_sigma)


def scene_layers(free: np.ndarray, rng: np.random.Generator, illumination: float = ILLUMINATION,
                 vignette: float = VIGNETTE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts of a scene that stay when objects move: the floor (rows, cols, 3), the colours of
    the occupied pixels (rows, cols, 3; zero elsewhere) and the light (rows, cols). Kept apart so a
    simulated world can move an object and render it again under the same floor and light."""
    _check_mask(free)
    floor = _floor(free.shape, rng)
    colours = object_colours(~free, rng)
    return floor, colours, _lighting(free.shape, illumination, vignette, rng)


def object_colours(occupied: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Colours (rows, cols, 3) of every occupied pixel, one palette colour per obstacle (zero elsewhere)."""
    out = np.zeros(occupied.shape + (3,), dtype=np.float32)
    out[occupied] = _objects(occupied, rng)
    return out


def lit_scene(floor: np.ndarray, colours: np.ndarray, occupied: np.ndarray, light: np.ndarray,
              shadow: float = SHADOW) -> np.ndarray:
    """The noiseless image (float32): floor shaded beside obstacles, objects over it, all lit."""
    image = floor * (1.0 - shadow * _shadow(occupied)[..., None])
    image[occupied] = colours[occupied]
    image *= light[..., None]
    return image


def sensor_image(lit: np.ndarray, rng: np.random.Generator, noise_sigma: float = NOISE_SIGMA) -> np.ndarray:
    """What the sensor records of a lit scene: Gaussian noise added, clipped to uint8."""
    image = lit + np.float32(noise_sigma) * rng.standard_normal(lit.shape, dtype=np.float32)
    return np.clip(image, 0, 255).astype(np.uint8)


def _check_mask(free: np.ndarray) -> None:
    if not isinstance(free, np.ndarray) or free.dtype != bool or free.ndim != 2 or free.size == 0:
        raise InputError("render needs a non-empty 2-D bool free mask")


def _smooth_noise(shape: tuple[int, int], cell: int, rng: np.random.Generator) -> np.ndarray:
    """Zero-mean unit noise varying over about `cell` pixels (bicubic upsampled white noise)."""
    h, w = shape
    coarse = rng.standard_normal((h // cell + 2, w // cell + 2)).astype(np.float32)
    size = ((w // cell + 2) * cell, (h // cell + 2) * cell)
    big = cv2.resize(coarse, size, interpolation=cv2.INTER_CUBIC)
    oy, ox = int(rng.integers(0, cell)), int(rng.integers(0, cell))
    return big[oy : oy + h, ox : ox + w]


def _floor(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Concrete: a base colour, mottling at three scales, stains and expansion joints."""
    h, w = shape
    tint = rng.uniform(-4, 4, 3).astype(np.float32)
    base = CONCRETE_BGR + np.float32(rng.uniform(-15, 15)) + tint
    grey = 5.0 * _smooth_noise(shape, 48, rng) + 3.0 * _smooth_noise(shape, 12, rng)
    grey += 2.0 * _smooth_noise(shape, 3, rng)
    stains = _smooth_noise(shape, 64, rng)
    grey -= 10.0 * np.clip(stains - 1.2, 0, None)
    pitch = int(rng.integers(96, 161))
    ys, xs = np.ogrid[:h, :w]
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


def _objects(occupied: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Colour (N, 3) of the occupied pixels in `np.nonzero` order: per-obstacle palette colour,
    a grid of boxes in slightly different shades, dark frame edges."""
    n, labels = cv2.connectedComponents(occupied.astype(np.uint8), connectivity=8)
    kind = rng.integers(0, len(PALETTE), n)
    colours = PALETTE[kind] * np.where(kind == WHITE, 1.0, rng.uniform(0.85, 1.15, n))[:, None]
    pitch = rng.integers(14, 33, n)
    offset = rng.integers(0, 32, (n, 2))
    salt = int(rng.integers(1, 2**31))
    ys, xs = np.nonzero(occupied)
    label = labels[ys, xs]
    gx, gy = xs + offset[label, 0], ys + offset[label, 1]
    shade = 0.88 + 0.24 * _hash_unit(gx // pitch[label], gy // pitch[label], label, salt)
    shade[(gx % pitch[label] == 0) | (gy % pitch[label] == 0)] *= 0.75
    depth = cv2.distanceTransform(occupied.astype(np.uint8), cv2.DIST_L2, 3)[ys, xs]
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


def _lighting(
    shape: tuple[int, int], illumination: float, vignette: float, rng: np.random.Generator
) -> np.ndarray:
    """Multiplicative light: a gradient in a random direction times a radial vignette."""
    h, w = shape
    ys, xs = np.mgrid[:h, :w].astype(np.float32)
    u, v = (xs - (w - 1) / 2) / max(w, h), (ys - (h - 1) / 2) / max(w, h)
    angle = rng.uniform(0, 2 * np.pi)
    gradient = 1.0 + illumination * (u * np.cos(angle) + v * np.sin(angle))
    r2 = (u * u + v * v) / (0.25 * (w * w + h * h) / max(w, h) ** 2)
    return gradient * (1.0 - vignette * r2)
