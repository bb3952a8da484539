"""pytest entry: the gng_adjacency bench. `make test` runs N_MAX = 16 under Icarus and N_MAX = 1024 under
Verilator (DEG_MAX from the spec); `GNG_SWEEP=full` runs both sizes on both simulators, and DEG 2, 3 and
16 at N_MAX = 64 under Verilator."""
from __future__ import annotations

from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
SWEEP = [(sim, n_max, SPEC["DEG_MAX"]) for sim in ("verilator", "icarus") for n_max in (16, SPEC["N_MAX"])
         if simulator.full_sweep() or (n_max == 16) == (sim == "icarus")]
# the full sweep adds the degree limit's range (2..16) under Verilator
SWEEP += [("verilator", 64, deg) for deg in (2, 3, 16) if simulator.full_sweep()]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max, deg", SWEEP)
def test_gng_adjacency(sim: str, n_max: int, deg: int) -> None:
    commands = simulator.bench_count("GNG_TB_COMMANDS", 600, 4000)  # random commands
    simulator.run_bench("gng_adjacency", sim, {"N_MAX": n_max, "DEG": deg}, HERE,
                        env={"GNG_TB_COMMANDS": commands})
