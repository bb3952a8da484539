"""pytest entry: gng_isqrt under Verilator and Icarus, for the spec's bits per cycle and for 1."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("per_cycle", sorted({1, SPEC["SQRT_BITS_PER_CYCLE"]}))
@pytest.mark.parametrize("sim", ["verilator", "icarus"])
def test_gng_isqrt(sim: str, per_cycle: int) -> None:
    simulator.run_bench("gng_isqrt", sim, {"IN_BITS": SPEC["DIST2_BITS"], "PER_CYCLE": per_cycle}, HERE)
