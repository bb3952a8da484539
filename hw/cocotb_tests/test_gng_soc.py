"""pytest entry: the gng_soc bench (the loop with its DMA, DDR an AxiRam). `make test` runs LANES = 4,
N_MAX = 16 under Verilator with 160 samples (tests/test_accel.py runs the driver on it under both);
`GNG_SWEEP=full` N_MAX = 16 and 64 on both simulators with 4,000."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from discmahn_models.spec import SPEC
from discmahn_sim import simulator

HERE = Path(__file__).resolve().parent
FULL = os.environ.get("GNG_SWEEP") == "full"
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if FULL or (n_max == 16 and sim == "verilator")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_soc(sim: str, n_max: int) -> None:
    params = {"LANES": 4, "N_MAX": n_max}  # DEG the spec's: the build the rtl backend's RtlSoc uses too
    samples = os.environ.get("GNG_TB_SAMPLES", "4000" if FULL else "160")
    env = {"GNG_LANES": "4", "GNG_N_MAX": str(n_max), "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_SAMPLES": samples}
    results = simulator.run("gng_soc", sim, params, "tb_gng_soc", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    simulator.check_results(results, HERE / "tb_gng_soc.py")
