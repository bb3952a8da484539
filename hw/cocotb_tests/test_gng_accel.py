"""pytest entry: the gng_accel bench for every lane count under Icarus and Verilator (one build each)."""
from __future__ import annotations

from pathlib import Path

import pytest

from cocotb_tools.check_results import get_results
from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("lanes", [1, 4, 16, 32])
@pytest.mark.parametrize("sim", ["verilator", "icarus"])
def test_gng_accel(sim: str, lanes: int) -> None:
    params = {"LANES": lanes, "N_MAX": SPEC["N_MAX"]}
    env = {"GNG_LANES": str(lanes), "GNG_N_MAX": str(SPEC["N_MAX"])}
    results = simulator.run("gng_accel", sim, params, "tb_gng_accel", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    total, failed = get_results(results)
    assert total == 11 and failed == 0, f"{failed} of {total} cocotb tests failed, see {results}"
