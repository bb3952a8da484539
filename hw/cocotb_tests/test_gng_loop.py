"""pytest entry: the gng_loop bench (the sample loop behind its AXI4-Lite register file). `make test` runs
LANES = 4, N_MAX = 16 under Verilator with 200 samples; `GNG_SWEEP=full` N_MAX = 16 and 64 on both
simulators with 4,000."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
FULL = os.environ.get("GNG_SWEEP") == "full"
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, 64)
         if FULL or (n_max == 16 and sim == "verilator")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_loop(sim: str, n_max: int) -> None:
    params = {"LANES": 4, "N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}
    samples = os.environ.get("GNG_TB_SAMPLES", "4000" if FULL else "200")
    env = {"GNG_LANES": "4", "GNG_N_MAX": str(n_max), "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_SAMPLES": samples}
    results = simulator.run("gng_loop", sim, params, "tb_gng_loop", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    simulator.check_results(results, HERE / "tb_gng_loop.py")


@pytest.mark.sim
@pytest.mark.parametrize("sim", [s for s in ("verilator", "icarus") if (s, 16) not in SWEEP])
def test_gng_loop_split_write(sim: str) -> None:
    """The AXI4-Lite slave's tests (split_write_is_not_lost, register_traffic_under_backpressure,
    gng_axil_regs) and the MAX_NODES, N_ACTIVE and INV_DECAY saturations (max_nodes_above_n_max,
    n_active_above_n_max, inv_decay_outside_its_range) on the simulator the sweep above leaves out, so
    they run under both; eight short tests on the small build."""
    params = {"LANES": 4, "N_MAX": 16, "DEG": SPEC["DEG_MAX"]}
    env = {"GNG_LANES": "4", "GNG_N_MAX": "16", "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_SAMPLES": "20",
           "COCOTB_TEST_FILTER": ("split_write_is_not_lost|register_traffic_under_backpressure|max_nodes_above_n_max"
                                  "|n_active_above_n_max|inv_decay_outside_its_range")}
    results = simulator.run("gng_loop", sim, params, "tb_gng_loop", HERE, extra_env=env, results_name="split.xml")
    simulator.check_results(results, HERE / "tb_gng_loop.py", env["COCOTB_TEST_FILTER"])
