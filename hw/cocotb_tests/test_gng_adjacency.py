"""pytest entry: the gng_adjacency bench. `make test` runs N_MAX = 16 under Icarus and N_MAX = 1024 under
Verilator (DEG_MAX from the spec); `GNG_SWEEP=full` runs both sizes on both simulators."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

HERE = Path(__file__).resolve().parent
FULL = os.environ.get("GNG_SWEEP") == "full"
SWEEP = [(sim, n_max) for sim in ("verilator", "icarus") for n_max in (16, SPEC["N_MAX"])
         if FULL or (n_max == 16) == (sim == "icarus")]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_max", SWEEP)
def test_gng_adjacency(sim: str, n_max: int) -> None:
    params = {"N_MAX": n_max, "DEG": SPEC["DEG_MAX"]}
    # random commands: 600 in `make test` (the CI budget), 4,000 in the full sweep, GNG_TB_COMMANDS wins
    commands = os.environ.get("GNG_TB_COMMANDS", "4000" if FULL else "600")
    env = {"GNG_N_MAX": str(n_max), "GNG_DEG": str(SPEC["DEG_MAX"]), "GNG_TB_COMMANDS": commands}
    results = simulator.run("gng_adjacency", sim, params, "tb_gng_adjacency", HERE, extra_env=env,
                            waves=simulator.waves_requested())
    simulator.check_results(results, HERE / "tb_gng_adjacency.py")
