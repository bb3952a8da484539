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
    params = {"IN_BITS": SPEC["DIST2_BITS"], "PER_CYCLE": per_cycle}
    env = {"GNG_IN_BITS": str(SPEC["DIST2_BITS"]), "GNG_PER_CYCLE": str(per_cycle)}
    results = simulator.run("gng_isqrt", sim, params, "tb_gng_isqrt", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    simulator.check_results(results, HERE / "tb_gng_isqrt.py")
