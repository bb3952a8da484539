"""Float <-> fixed-point conversions of docs/fixed-point.md, done on the ARM side by the driver."""
from __future__ import annotations

import math
from dataclasses import dataclass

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


@dataclass(frozen=True)
class SampleGrid:
    """Where float samples sit on the fabric's sample grid (integer pixels 0..SAMPLE_MAX): grid
    coordinates u = (p - offset) * scale, the offset whole pixels and the scale a power of two, so the
    way back (p = u / scale + offset) is exact in float.

    Why: the loop takes integer pixels, but the mapping trains on downscaled views (the paper's 160 px
    side), whose samples are fractional ((k + 0.5) / factor - 0.5 for view pixel k). GNG is equivariant
    under translation and scaling as long as every distance-valued parameter scales too (NeuPy's only
    one is min_distance_for_update; an error is a sum of distances, so it scales as well), so the fabric
    trains on u and the graph is mapped back. Integer samples already in range keep the identity grid
    (the paper's case, bit for bit as before); any other set gets the finest grid that holds it: the
    offset the floor of its smallest coordinate per axis, the scale the largest power of two that keeps
    its span within SAMPLE_MAX (below 1 for a span over SAMPLE_MAX: a coarser grid), each sample then
    rounded to the nearest grid point (at most half a grid step, 1 / (2 scale) px, off)."""

    offset: tuple[float, float] = (0.0, 0.0)
    scale: float = 1.0

    @classmethod
    def for_samples(cls, samples: np.ndarray) -> "SampleGrid":
        p = _sample_array(samples)
        if not len(p) or (np.array_equal(p, np.rint(p)) and p.min() >= 0 and p.max() <= SPEC["SAMPLE_MAX"]):
            return cls()
        low = np.floor(p.min(axis=0))
        with np.errstate(over="ignore"):  # finite samples whose difference overflows a float: refused below
            span = max(float((p - low).max()), 1.0)
        if not math.isfinite(span):
            raise DriverInputError(f"the samples span more than {np.finfo(np.float64).max:.3g} px")
        return cls((float(low[0]), float(low[1])), 2.0 ** math.floor(math.log2(SPEC["SAMPLE_MAX"] / span)))

    def points(self, samples: np.ndarray) -> np.ndarray | None:
        """The samples as the loop's integer grid pixels (int64), or None when one falls outside
        0..SAMPLE_MAX or (on the identity grid) is not a whole pixel: the grid does not hold them. Always
        holds on the grid `for_samples` chose for them."""
        p = _sample_array(samples)
        with np.errstate(invalid="ignore"):  # a float beyond int64 casts to a value refused below
            if self.is_identity():  # the paper's case, every epoch on the ARM: no arithmetic, one check
                u = p.astype(np.int64)
                if not np.array_equal(u, p):
                    return None
            else:
                u = np.rint(self.to_grid(p)).astype(np.int64)
        return u if not len(u) or (u.min() >= 0 and u.max() <= SPEC["SAMPLE_MAX"]) else None

    def is_identity(self) -> bool:
        return self == SampleGrid()

    def to_grid(self, points: np.ndarray) -> np.ndarray:
        """Float pixels -> float grid coordinates (node positions; samples are rounded by `samples`)."""
        return (np.asarray(points, np.float64) - np.asarray(self.offset)) * self.scale

    def from_grid(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, np.float64) / self.scale + np.asarray(self.offset)


def _sample_array(samples: np.ndarray) -> np.ndarray:
    p = np.asarray(samples, np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or not np.isfinite(p).all():
        raise DriverInputError(f"samples must be finite and of shape (M, 2), got {p.shape}")
    return p


def min_dist2_fixed(min_distance: float) -> int:
    """Skip threshold: dist2 < ceil((d * 256)^2) exactly when the Q.8 distance is below d."""
    if not 0.0 <= min_distance < 2 ** (SPEC["COORD_INT_BITS"] + 1):
        raise DriverInputError(f"min_distance_for_update {min_distance} is out of range")
    return math.ceil((min_distance * COORD_SCALE) ** 2)

