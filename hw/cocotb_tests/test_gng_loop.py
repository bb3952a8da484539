"""pytest entry: the gng_loop bench (the sample loop behind its AXI4-Lite register file). `make test` runs
LANES = 4, N_MAX = 16 under Verilator with 200 samples; `GNG_SWEEP=full` N_MAX = 16 and 64 on both
simulators with 4,000."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if simulator.full_sweep() or (n_max == 16 and sim == "verilator")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_loop(sim: str, n_max: int) -> None:
    simulator.run_bench("gng_loop", sim, {"LANES": 4, "N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}, HERE,
                        env={"GNG_TB_SAMPLES": simulator.bench_count("GNG_TB_SAMPLES", 200, 4000)})


@pytest.mark.sim
@pytest.mark.parametrize("sim", [s for s in ("verilator", "icarus") if (s, 16) not in SWEEP])
def test_gng_loop_split_write(sim: str) -> None:
    """The AXI4-Lite slave's tests (split_write_is_not_lost, register_traffic_under_backpressure,
    gng_axil_regs) and the MAX_NODES, N_ACTIVE and INV_DECAY saturations (max_nodes_above_n_max,
    n_active_above_n_max, inv_decay_outside_its_range) on the simulator the sweep above leaves out, so
    they run under both; eight short tests on the small build."""
    simulator.run_bench("gng_loop", sim, {"LANES": 4, "N_MAX": 16, "DEG": SPEC["DEG_MAX"]}, HERE,
                        env={"GNG_TB_SAMPLES": "20"}, results_name="split.xml",
                        test_filter=("split_write_is_not_lost|register_traffic_under_backpressure|max_nodes_above_n_max"
                                     "|n_active_above_n_max|inv_decay_outside_its_range"))
