"""pytest entry: the DMA engines' benches (tb_gng_mm2s: DDR -> stream, tb_gng_s2mm: stream -> DDR), each
under both simulators with the spec's widths and burst length (cocotbext-axi RAM with random delays on
every channel, stream pauses)."""
from __future__ import annotations

from pathlib import Path

import pytest
from cocotb_tools.check_results import get_results
from discmahn_sim import simulator

HERE = Path(__file__).resolve().parent


@pytest.mark.sim
@pytest.mark.parametrize("sim", ["icarus", "verilator"])
@pytest.mark.parametrize("top", ["gng_mm2s", "gng_s2mm"])
def test_gng_dma(top: str, sim: str) -> None:
    results = simulator.run(top, sim, {}, f"tb_{top}", HERE, waves=simulator.waves_requested())
    total, failed = get_results(results)
    assert total == 2 and failed == 0, f"{failed} of {total} cocotb tests failed, see {results}"
