"""pytest entry: the DMA engines' benches (tb_gng_mm2s: DDR -> stream, tb_gng_s2mm: stream -> DDR) with the
spec's widths and burst length (cocotbext-axi RAM with random delays on every channel, stream pauses).
`make test` runs both under Icarus; `GNG_SWEEP=full` adds Verilator (gng_soc's bench and the driver's
RTL test run them under Verilator inside the SoC in `make test`)."""
from __future__ import annotations


from pathlib import Path

import pytest
from discmahn_sim import simulator

HERE = Path(__file__).resolve().parent


@pytest.mark.sim
@pytest.mark.parametrize("sim", ["icarus", "verilator"] if simulator.full_sweep() else ["icarus"])
@pytest.mark.parametrize("top", ["gng_mm2s", "gng_s2mm"])
def test_gng_dma(top: str, sim: str) -> None:
    simulator.run_bench(top, sim, {}, HERE)
