"""`verilator --lint-only -Wall` is clean for the DMA engines and gng_soc, and their parameters outside the
documented ranges stop the elaboration with an error that names the rule."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from discmahn_sim import simulator

RTL = Path(__file__).resolve().parents[1] / "rtl"


def _lint(top: str, params: dict[str, int]) -> subprocess.CompletedProcess:
    env = simulator.simulator_env()
    simulator.check_simulator("verilator")
    cmd = ["verilator", "--lint-only", "-Wall", f"-I{RTL}", *[f"-G{k}={v}" for k, v in params.items()],
           "--top-module", top, *[str(RTL / f) for f in simulator.SOURCES[top]]]
    return subprocess.run(cmd, capture_output=True, text=True, env=env)


@pytest.mark.parametrize("top, params", [
    ("gng_mm2s", {}), ("gng_mm2s", {"BURST": 2, "OUTSTANDING": 1}), ("gng_mm2s", {"BURST": 256, "DATA_W": 64}),
    ("gng_s2mm", {}), ("gng_s2mm", {"BURST": 2, "FIFO_BURSTS": 1}), ("gng_s2mm", {"BURST": 256, "FIFO_BURSTS": 4}),
    ("gng_soc", {"LANES": 4, "N_MAX": 16}),
])
def test_lint_clean(top: str, params: dict[str, int]) -> None:
    done = _lint(top, params)
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("top, params, rule", [
    ("gng_mm2s", {"BURST": 3}, "GNG_MM2S_BURST_must_be"), ("gng_mm2s", {"BURST": 512}, "GNG_MM2S_BURST_must_be"),
    ("gng_mm2s", {"BURST": 256, "DATA_W": 64, "LEN_W": 26}, None),  # 2 KB bursts: allowed
    ("gng_mm2s", {"DATA_W": 48}, "GNG_MM2S_DATA_W_must_be"), ("gng_mm2s", {"ADDR_W": 12}, "GNG_MM2S_ADDR_W_must_be"),
    ("gng_mm2s", {"LEN_W": 10}, "GNG_MM2S_LEN_W_must_be"), ("gng_mm2s", {"OUTSTANDING": 0}, "GNG_MM2S_OUTSTANDING_must_be"),
    ("gng_s2mm", {"BURST": 1}, "GNG_S2MM_BURST_must_be"), ("gng_s2mm", {"FIFO_BURSTS": 3}, "GNG_S2MM_FIFO_BURSTS_must_be"),
    ("gng_s2mm", {"DATA_W": 128}, "GNG_S2MM_DATA_W_must_be"), ("gng_s2mm", {"LEN_W": 33}, "GNG_S2MM_LEN_W_must_be"),
])
def test_bad_parameters_stop_elaboration(top: str, params: dict[str, int], rule: str | None) -> None:
    done = _lint(top, params)
    if rule is None:
        assert done.returncode == 0, done.stderr
    else:
        assert done.returncode != 0 and rule in done.stderr, done.stderr
