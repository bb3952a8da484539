"""pytest entry: the gng_loop_seq bench. `make test` runs N_MAX = 16 under Icarus; `GNG_SWEEP=full` runs
N_MAX = 16 and 1024 on both simulators (DEG_MAX from the spec)."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
# `make test` runs Icarus at N_MAX = 16 only (the sequencer also runs under Verilator inside the
# gng_loop_core bench); the full sweep both sizes on both simulators
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, SPEC["N_MAX"])
         if simulator.full_sweep() or (n_max == 16 and sim == "icarus")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_loop_seq(sim: str, n_max: int) -> None:
    commands = simulator.bench_count("GNG_TB_COMMANDS", 600, 4000)  # random commands
    simulator.run_bench("gng_loop_seq", sim, {"N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}, HERE,
                        env={"GNG_TB_COMMANDS": commands})
