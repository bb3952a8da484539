"""pytest entry: the gng_soc bench (the loop with its DMA, DDR an AxiRam). `make test` runs LANES = 4,
N_MAX = 16 under Verilator with 160 samples (tests/test_accel.py runs the driver on it under both);
`GNG_SWEEP=full` N_MAX = 16 and 64 on both simulators with 4,000."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_models.spec import SPEC
from discmahn_sim import simulator

HERE = Path(__file__).resolve().parent
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if simulator.full_sweep() or (n_max == 16 and sim == "verilator")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_soc(sim: str, n_max: int) -> None:
    # DEG left at the spec's default: the build the rtl backend's RtlSoc uses too
    env = {"GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_SAMPLES": simulator.bench_count("GNG_TB_SAMPLES", 160, 4000)}
    simulator.run_bench("gng_soc", sim, {"LANES": 4, "N_MAX": n_max}, HERE, env=env)
