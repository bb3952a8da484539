"""Float <-> fixed-point conversions of docs/fixed-point.md, done on the ARM side by the driver."""
from __future__ import annotations

import math

import numpy as np

from discmahn_driver.errors import DriverInputError
from discmahn_models.spec import SPEC

COORD_SCALE = 1 << SPEC["COORD_FRAC_BITS"]
ERR_SCALE = 1 << SPEC["ERR_FRAC_BITS"]
RATE_ONE = SPEC["RATE_ONE"]
GAIN_ONE = SPEC["GAIN_ONE"]


def rate_to_fixed(name: str, rate: float) -> int:
    """A rate or factor in [0, 1] as a Q1.16 multiplier, rounded to nearest."""
    if not 0.0 <= rate <= 1.0:
        raise DriverInputError(f"{name} {rate} must be in [0, 1] for the accelerator")
    return int(round(rate * RATE_ONE))


def inv_decay_to_fixed(name: str, decay: float) -> int:
    """The loop's INV_DECAY: 1 / decay in the gain's format (Q2.30), rounded to nearest, at most the largest
    value below 2. decay must be in (0.5, 1]: the gain H then stays in [1, 4), so a sweep renormalises
    (halves H, shifts every error) at most once; 1 / decay is off by at most 2**-31, which over the
    20,000 decay steps of an epoch moves H by under 1e-5 of itself."""
    if not 0.5 < decay <= 1.0:
        raise DriverInputError(f"{name} {decay} must be in (0.5, 1] for the loop in fabric")
    return min(int(round(GAIN_ONE / decay)), SPEC["INV_DECAY_MAX"])


def gain_to_float(gain: int) -> float:
    """The loop's gain word (Q2.30) as a float: a node's error is its Q24.8 word / ERR_SCALE / this."""
    return gain / GAIN_ONE


def coords_to_fixed(points: np.ndarray) -> np.ndarray:
    """(K, 2) float pixels -> Q12.8 integers, rounded to nearest; out-of-range is an error."""
    fixed = np.rint(np.asarray(points, np.float64) * COORD_SCALE).astype(np.int64)
    if fixed.size and (fixed.min() < 0 or fixed.max() > SPEC["COORD_MAX"]):
        raise DriverInputError(f"node coordinates must lie in [0, {SPEC['COORD_MAX'] / COORD_SCALE}] pixels")
    return fixed


def errors_to_fixed(errors: np.ndarray) -> np.ndarray:
    """Errors -> Q24.8, rounded and saturated at ERR_MAX; negative errors are an error."""
    errors = np.asarray(errors, np.float64)
    if errors.size and (errors.min() < 0 or not np.isfinite(errors).all()):
        raise DriverInputError("node errors must be finite and non-negative")
    return np.minimum(np.rint(errors * ERR_SCALE), SPEC["ERR_MAX"]).astype(np.int64)


def samples_to_fixed(samples: np.ndarray) -> np.ndarray:
    """(M, 2) samples must be integer pixels in 0..SAMPLE_MAX (free-pixel coordinates)."""
    samples = np.asarray(samples, np.float64)
    if samples.ndim != 2 or samples.shape[1] != 2:
        raise DriverInputError(f"samples must have shape (M, 2), got {samples.shape}")
    ints = np.rint(samples)
    if samples.size and (np.abs(samples - ints).max() > 0 or ints.min() < 0 or ints.max() > SPEC["SAMPLE_MAX"]):
        raise DriverInputError(f"samples must be integer pixel coordinates in 0..{SPEC['SAMPLE_MAX']}")
    return ints.astype(np.int64)


def min_dist2_fixed(min_distance: float) -> int:
    """Skip threshold: dist2 < ceil((d * 256)^2) exactly when the Q.8 distance is below d."""
    if not 0.0 <= min_distance < 2 ** (SPEC["COORD_INT_BITS"] + 1):
        raise DriverInputError(f"min_distance_for_update {min_distance} is out of range")
    return math.ceil((min_distance * COORD_SCALE) ** 2)

