"""pytest entry: the gng_update_axil bench (the update engine behind its AXI4-Lite register file).
`make test` runs N_MAX = 16 under Icarus; `GNG_SWEEP=full` runs both sizes on both simulators, with more
pairs."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from cocotb_tools.check_results import get_results
from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
FULL = os.environ.get("GNG_SWEEP") == "full"
# `make test` (the CI budget): Icarus at N_MAX = 16 only (the engine's own bench runs Verilator at 1024)
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, SPEC["N_MAX"])
         if FULL or (sim, n_max) == ("icarus", 16)]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_update_axil(sim: str, n_max: int) -> None:
    params = {"N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}
    # random pairs: 120 in `make test` (the engine's own bench carries the long random runs), 4,000 in
    # the full sweep (300 for Verilator otherwise); GNG_TB_PAIRS wins
    pairs = os.environ.get("GNG_TB_PAIRS", "4000" if FULL else "300" if sim == "verilator" else "120")
    env = {"GNG_N_MAX": str(n_max), "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_PAIRS": pairs}
    results = simulator.run("gng_update_axil", sim, params, "tb_gng_update_axil", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    total, failed = get_results(results)
    assert total == 7 and failed == 0, f"{failed} of {total} cocotb tests failed, see {results}"


@pytest.mark.sim
@pytest.mark.parametrize("sim", [s for s in ("verilator", "icarus") if (s, 16) not in SWEEP])
def test_gng_update_axil_split_write(sim: str) -> None:
    """The AXI4-Lite slave's regression (split_write_is_not_lost, gng_axil_regs) on the simulator the sweep
    above leaves out, so it runs under both; four short tests on the small build."""
    params = {"N_MAX": 16, "DEG": SPEC["DEG_MAX"]}
    env = {"GNG_N_MAX": "16", "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_PAIRS": "20",
           "COCOTB_TEST_FILTER": "split_write_is_not_lost"}
    results = simulator.run("gng_update_axil", sim, params, "tb_gng_update_axil", HERE, extra_env=env, results_name="split.xml")
    total, failed = get_results(results)
    assert total == 4 and failed == 0, f"{failed} of {total} cocotb tests failed, see {results}"
