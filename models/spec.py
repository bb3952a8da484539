"""The accelerator's shared constants, read from hw/gng_spec.toml (the one source of truth).

The package ships the spec as package data (`discmahn_models/gng_spec.toml`, in the repository a symbolic
link to hw/gng_spec.toml), so an installed wheel reads the same file without the repository.
Derived widths are computed here once so that the model, the driver and the header generator agree.
"""
from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path
from types import MappingProxyType

SPEC_PATH = Path(__file__).with_name("gng_spec.toml")


def load_spec(path: Path = SPEC_PATH) -> MappingProxyType:
    """Flatten every table of the spec into one read-only name -> int mapping, plus derived widths."""
    with open(path, "rb") as handle:
        tables = tomllib.load(handle)
    flat: dict[str, int] = {}
    for table in tables.values():
        for name, value in table.items():
            if name in flat:
                raise ValueError(f"{path}: constant {name} defined twice")
            flat[name] = int(value)
    flat.update(derived(flat))
    return MappingProxyType(flat)


def derived(c: dict[str, int]) -> dict[str, int]:
    """Widths that follow from the base format (kept out of the TOML so they cannot disagree)."""
    coord_bits = c["COORD_INT_BITS"] + c["COORD_FRAC_BITS"]
    sqrt_bits = (c["DIST2_BITS"] + 1) // 2
    search_shift = c["COORD_FRAC_BITS"] - c["SEARCH_FRAC_BITS"]
    search_diff = c["COORD_INT_BITS"] + c["SEARCH_FRAC_BITS"] + 1  # signed: sample - floored node
    # the largest sum of two squares, (2**(search_diff-1) - 1)**2 * 2, shifted back to Q.16, must fit dist2
    if not 0 <= search_shift or 2 * search_diff - 1 + 2 * search_shift > c["DIST2_BITS"] \
            or c["SAMPLE_BITS"] != c["COORD_INT_BITS"]:
        raise ValueError("SEARCH_FRAC_BITS must be at most COORD_FRAC_BITS and the search's sum fit DIST2_BITS")
    return {
        "COORD_BITS": coord_bits,
        "DIFF_BITS": coord_bits + 1,
        "SEARCH_SHIFT": search_shift,      # node coordinate bits dropped before the search's difference
        "SEARCH_DIFF_BITS": search_diff,   # the search's difference to the sample, signed
        "SQRT_BITS": sqrt_bits,
        "SQRT_CYCLES": math.ceil(sqrt_bits / c["SQRT_BITS_PER_CYCLE"]),
        "RATE_ONE": 1 << c["RATE_FRAC_BITS"],
        "GAIN_ONE": 1 << c["GAIN_FRAC_BITS"],             # H = 1.0 (after CLEAR and reset)
        "INV_DECAY_MAX": (2 << c["GAIN_FRAC_BITS"]) - 1,  # the largest 1 / decay below 2 (decay above 0.5)
        "ERR_MAX": (1 << c["ERR_BITS"]) - 1,
        "COORD_MAX": (1 << coord_bits) - 1,
        "SAMPLE_MAX": (1 << c["SAMPLE_BITS"]) - 1,
        "WORD_MASK": (1 << c["WORD_BITS"]) - 1,
        "N_ACTIVE_MASK": (1 << c["N_ACTIVE_BITS"]) - 1,
        "INFO_LANES_MASK": (1 << c["INFO_NMAX_LSB"]) - 1,
        # the kernel's mark list: a sample's DEG + 1 marks (its winner's row and b's dropped neighbour)
        # and the late kills of the one before, which an early start carries over
        "LIST_MAX": 2 * (c["DEG_MAX"] + 1),
    }


def drop_stale_numba_cache(cache_dir: Path, spec_bytes: bytes) -> bool:
    """Delete the package's cached Numba machine code if it was compiled against another spec.

    Numba's `cache=True` keys compiled code on each module's own source stamp, not on the globals it
    freezes in, and every model constant is such a global read from this spec: after an edit of
    hw/gng_spec.toml alone the models would go on running the old constants. So the spec's digest is
    stamped beside the cache and a different digest drops the cached code (the next call recompiles).
    Returns whether it dropped anything. A read-only install keeps its cache elsewhere; nothing is done.
    """
    stamp = cache_dir / "gng_spec.sha256"
    digest = hashlib.sha256(spec_bytes).hexdigest()
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        stale = list(cache_dir.glob("*.nbi")) + list(cache_dir.glob("*.nbc"))
        for path in stale:
            path.unlink(missing_ok=True)
        cache_dir.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False
    return bool(stale)


SPEC = load_spec()
drop_stale_numba_cache(Path(__file__).with_name("__pycache__"), SPEC_PATH.read_bytes())
