"""`verilator --lint-only -Wall` is clean for every lane count the benches sweep."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

RTL = Path(__file__).resolve().parents[1] / "rtl"
SOURCES = ["gng_isqrt.v", "gng_kernel.v", "gng_accel.v"]


@pytest.mark.parametrize("lanes", [1, 4, 16, 32])
def test_lint_clean(lanes: int) -> None:
    env = simulator.simulator_env()
    simulator.check_simulator("verilator")
    cmd = ["verilator", "--lint-only", "-Wall", f"-I{RTL}", f"-GLANES={lanes}", f"-GN_MAX={SPEC['N_MAX']}",
           "--top-module", "gng_accel", *[str(RTL / f) for f in SOURCES]]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr
