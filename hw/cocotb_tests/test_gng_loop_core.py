"""pytest entry: the gng_loop_core bench (the sample loop in fabric). `make test` runs LANES = 4 with
N_MAX = 16 under Icarus and N_MAX = 64 under Verilator; `GNG_SWEEP=full` both sizes on both simulators,
with more samples."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
FULL = os.environ.get("GNG_SWEEP") == "full"
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if FULL or (n_max == 16) == (sim == "icarus")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_loop_core(sim: str, n_max: int) -> None:
    params = {"LANES": 4, "N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}
    # samples of the random epochs: 300 in `make test`, 10,000 in the full sweep; GNG_TB_SAMPLES wins
    samples = os.environ.get("GNG_TB_SAMPLES", "10000" if FULL else "300")
    env = {"GNG_LANES": "4", "GNG_N_MAX": str(n_max), "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_SAMPLES": samples}
    results = simulator.run("gng_loop_core", sim, params, "tb_gng_loop_core", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    simulator.check_results(results, HERE / "tb_gng_loop_core.py")
