"""cocotb bench for gng_mm2s, the DDR -> AXI4-Stream DMA engine: cocotbext-axi's AxiRamRead as the DDR
with random ARREADY and RVALID delays, an AxiStreamSink with random TREADY backpressure (seeded). Per
descriptor the stream words, TLAST at the end only, the read bursts seen on the AR pins (address and
length), the working cycles and the status are compared with discmahn_models.dma; descriptors of one
beat, within a burst, across 4 KB pages, long ones, and refused ones. One run without any delay reports
the wall-clock cycles a beat (the docs quote it)."""
from __future__ import annotations

import logging
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge
from cocotbext.axi import AxiRamRead, AxiReadBus, AxiStreamBus, AxiStreamSink
from discmahn_models import dma
from discmahn_models.spec import SPEC
from discmahn_sim.axil import random_pauses

RAM_BYTES = 1 << 16
BEAT = dma.BEAT_BYTES


class Bench:
    """The engine with its RAM and stream sink; `delays` stalls every memory channel and the sink."""

    def __init__(self, dut, seed: int, delays: float):
        self.dut = dut
        self.rng = random.Random(seed)
        dut.rst.value = 1
        dut.start.value = 0
        dut.desc_addr.value = 0
        dut.desc_len.value = 0
        Clock(dut.clk, 10, unit="ns").start()
        for name in ("m_axi", "m_axis"):
            logging.getLogger(f"cocotb.{dut._name}.{name}").setLevel(logging.WARNING)
        self.ram = AxiRamRead(AxiReadBus.from_prefix(dut, "m_axi"), dut.clk, dut.rst, size=RAM_BYTES)
        self.sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.clk, dut.rst,
                                  byte_size=SPEC["DMA_DATA_BITS"])
        self.image = bytes(self.rng.getrandbits(8) for _ in range(RAM_BYTES))
        self.ram.write(0, self.image)
        if delays > 0:
            for channel in (self.ram.ar_channel, self.ram.r_channel, self.sink):
                channel.set_pause_generator(random_pauses(random.Random(self.rng.getrandbits(32)), delays))
        self.ars: list[tuple[int, int]] = []
        cocotb.start_soon(self._watch_ar())

    async def _watch_ar(self) -> None:
        dut = self.dut
        while True:
            await RisingEdge(dut.clk)
            if dut.m_axi_arvalid.value == 1 and dut.m_axi_arready.value == 1:
                self.ars.append((int(dut.m_axi_araddr.value), int(dut.m_axi_arlen.value) + 1))

    async def reset(self) -> None:
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 3)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0

    async def descriptor(self, addr: int, length: int) -> int:
        """Run one descriptor, compare everything with the model; return its wall-clock cycles."""
        dut = self.dut
        ctx = f"descriptor ({addr:#x}, {length})"
        want = dma.mm2s(self.image, addr, length)
        self.ars.clear()
        c0 = int(dut.cycles.value)
        dut.desc_addr.value = addr
        dut.desc_len.value = length
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        wall = 1
        while not int(dut.done.value):
            await FallingEdge(dut.clk)
            wall += 1
            assert wall < 50 * (length // BEAT + 10), f"{ctx}: no done"
        assert not int(dut.busy.value), f"{ctx}: busy after done"
        status = (int(dut.err_desc.value) << SPEC["DMA_ERR_DESC_BIT"]) | (int(dut.err_resp.value) << SPEC["DMA_ERR_RESP_BIT"])
        assert status == want.status, f"{ctx}: status {status} != model {want.status}"
        if want.words:
            frame = await self.sink.recv()
            assert list(frame.tdata) == want.words, f"{ctx}: stream words differ"
        assert self.sink.empty(), f"{ctx}: words after TLAST"
        await FallingEdge(dut.clk)
        assert self.ars == want.bursts, f"{ctx}: bursts {self.ars[:4]} != model {want.bursts[:4]}"
        got = int(dut.cycles.value) - c0
        assert got == want.cycles, f"{ctx}: working cycles {got} != model {want.cycles}"
        return wall


def _descriptors(rng: random.Random, count: int) -> list[tuple[int, int]]:
    """Random beat-aligned descriptors inside the RAM: short, within a burst, long, across pages."""
    out = [(0, BEAT), (4096 - BEAT, 2 * BEAT), (4096 - 3 * BEAT, 40 * BEAT)]  # one beat; across a page
    for _ in range(count):
        beats = rng.choice([1, 2, rng.randrange(1, dma.BURST + 1), rng.randrange(1, 400)])
        addr = rng.randrange(0, (RAM_BYTES - beats * BEAT) // BEAT) * BEAT
        out.append((addr, beats * BEAT))
    return out


@cocotb.test()
async def random_descriptors_under_delays(dut) -> None:
    b = Bench(dut, 11, delays=0.3)
    await b.reset()
    for addr, length in _descriptors(random.Random(12), 30):
        await b.descriptor(addr, length)
    # refused: unaligned address, length not whole beats, zero length; then a good one again
    for addr, length in ((2, 8 * BEAT), (0, 8 * BEAT + 1), (64, 0)):
        await b.descriptor(addr, length)
    await b.descriptor(256, 8 * BEAT)


@cocotb.test()
async def throughput_without_delays(dut) -> None:
    b = Bench(dut, 13, delays=0.0)
    await b.reset()
    beats = 2048
    wall = await b.descriptor(0, beats * BEAT)
    dut._log.info(f"{beats} beats in {wall} cycles without wait states: {wall / beats:.3f} cycles a beat")
    assert wall < 1.25 * beats, f"{wall} cycles for {beats} beats"
