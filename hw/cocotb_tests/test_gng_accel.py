"""pytest entry: the gng_accel bench for every lane count under Icarus and Verilator (one build each)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from cocotb_tools.check_results import get_results
from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent


LANES = [1, 4, 16, 32]
# `make sim` (GNG_SWEEP=full) runs every lane count on both simulators; `make test` gives each
# simulator half of them, so every lane count and both simulators are still covered within the CI budget
FULL = os.environ.get("GNG_SWEEP") == "full"
SWEEP = [(sim, lanes, SPEC["N_MAX"]) for sim in ("verilator", "icarus") for lanes in LANES
         if FULL or (lanes in (1, 4)) == (sim == "icarus")]  # Icarus is the slower one: the small L
# a smaller node memory (N_MAX = 256: 4 rows at L = 64, the widest tree) on both simulators, in the full sweep
SWEEP += [(sim, 64, 256) for sim in ("verilator", "icarus") if FULL]


@pytest.mark.parametrize("sim, lanes, n_max", SWEEP)
def test_gng_accel(sim: str, lanes: int, n_max: int) -> None:
    params = {"LANES": lanes, "N_MAX": n_max}
    env = {"GNG_LANES": str(lanes), "GNG_N_MAX": str(n_max)}
    results = simulator.run("gng_accel", sim, params, "tb_gng_accel", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    total, failed = get_results(results)
    assert total == 11 and failed == 0, f"{failed} of {total} cocotb tests failed, see {results}"
