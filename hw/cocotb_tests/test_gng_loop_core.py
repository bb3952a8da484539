"""pytest entry: the gng_loop_core bench (the sample loop in fabric). `make test` runs LANES = 4 with
N_MAX = 16 under Icarus and N_MAX = 64 under Verilator, and LANES = 8 (four-way leaves in the lane tree)
with N_MAX = 64 under Verilator; `GNG_SWEEP=full` both sizes on both simulators, with more samples."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if simulator.full_sweep() or (n_max == 16) == (sim == "icarus")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_loop_core(sim: str, n_max: int) -> None:
    samples = simulator.bench_count("GNG_TB_SAMPLES", 300, 10000)  # samples of the random epochs
    simulator.run_bench("gng_loop_core", sim, {"LANES": 4, "N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}, HERE,
                        env={"GNG_TB_SAMPLES": samples})


# every test but the fix-up unit's `fixup` (its hub layout and coverage are L = 4's); cocotb searches
# module.test, the harness's count the test's name, and this matches a last part other than "fixup" in both
NOT_FIXUP = r"(^|\.)(?!fixup$)[^.]+$"


@pytest.mark.sim
def test_gng_loop_core_four_way_leaves() -> None:
    """LANES = 8 (from 2 * SWEEP_LEAF_LANES lanes on the lane tree's leaves are four-way) under Verilator:
    the same words and cycles as the model."""
    lanes = 2 * SPEC["SWEEP_LEAF_LANES"]
    simulator.run_bench("gng_loop_core", "verilator", {"LANES": lanes, "N_MAX": 64, "DEG": SPEC["DEG_MAX"]}, HERE,
                        env={"GNG_TB_SAMPLES": simulator.bench_count("GNG_TB_SAMPLES", 300, 10000)},
                        test_filter=NOT_FIXUP)
