"""pytest entry: gng_isqrt under Verilator and Icarus, one and two result bits a cycle (the spec's
SQRT_BITS_PER_CYCLE is one of them), at the kernel's radicand width and narrower ones."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("per_cycle", [1, 2])
@pytest.mark.parametrize("sim", ["verilator", "icarus"])
def test_gng_isqrt(sim: str, per_cycle: int) -> None:
    simulator.run_bench("gng_isqrt", sim, {"IN_BITS": SPEC["DIST2_BITS"], "PER_CYCLE": per_cycle}, HERE)


@pytest.mark.parametrize("per_cycle", [1, 2])
@pytest.mark.parametrize("in_bits", [2, 3, 4, 7, 16])
def test_gng_isqrt_widths(in_bits: int, per_cycle: int) -> None:
    """Narrow radicands, odd and even: the padding to whole steps and the remainder's width."""
    simulator.run_bench("gng_isqrt", "icarus", {"IN_BITS": in_bits, "PER_CYCLE": per_cycle}, HERE,
                        results_name=f"results_{in_bits}_{per_cycle}.xml")
