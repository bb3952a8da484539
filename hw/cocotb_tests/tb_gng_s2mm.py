"""cocotb bench for gng_s2mm, the AXI4-Stream -> DDR DMA engine: cocotbext-axi's AxiStreamSource with random
TVALID pauses, an AxiRamWrite as the DDR with random AWREADY, WREADY and BVALID delays (seeded). Per
frame the memory (the words written, and the bytes around the buffer untouched), the write bursts seen on
the AW pins, the bytes counted, the working cycles and the status are compared with
discmahn_models.dma; frames of one word, within a burst, across 4 KB pages, frames longer than their
buffer (overflow: the excess dropped), refused descriptors (no beat taken). One run without delays
reports the wall-clock cycles a beat."""
from __future__ import annotations

import logging
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge
from cocotbext.axi import AxiRamWrite, AxiStreamBus, AxiStreamFrame, AxiStreamSource, AxiWriteBus
from discmahn_models import dma
from discmahn_models.spec import SPEC
from discmahn_sim.axil import random_pauses

RAM_BYTES = 1 << 16
BEAT = dma.BEAT_BYTES
GUARD = 64  # bytes checked untouched on either side of a buffer


class Bench:
    """The engine with its stream source and RAM; `delays` pauses the source and every memory channel."""

    def __init__(self, dut, seed: int, delays: float):
        self.dut = dut
        self.rng = random.Random(seed)
        dut.rst.value = 1
        dut.start.value = 0
        dut.desc_addr.value = 0
        dut.desc_len.value = 0
        Clock(dut.clk, 10, unit="ns").start()
        for name in ("m_axi", "s_axis"):
            logging.getLogger(f"cocotb.{dut._name}.{name}").setLevel(logging.WARNING)
        self.ram = AxiRamWrite(AxiWriteBus.from_prefix(dut, "m_axi"), dut.clk, dut.rst, size=RAM_BYTES)
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_axis"), dut.clk, dut.rst,
                                      byte_size=SPEC["DMA_DATA_BITS"])
        if delays > 0:
            for channel in (self.ram.aw_channel, self.ram.w_channel, self.ram.b_channel, self.source):
                channel.set_pause_generator(random_pauses(random.Random(self.rng.getrandbits(32)), delays))
        self.aws: list[tuple[int, int]] = []
        cocotb.start_soon(self._watch_aw())

    async def _watch_aw(self) -> None:
        dut = self.dut
        while True:
            await RisingEdge(dut.clk)
            if dut.m_axi_awvalid.value == 1 and dut.m_axi_awready.value == 1:
                self.aws.append((int(dut.m_axi_awaddr.value), int(dut.m_axi_awlen.value) + 1))

    async def reset(self) -> None:
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 3)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0

    async def frame(self, words: list[int], addr: int, length: int) -> int:
        """Write one frame through one descriptor, compare with the model; return the wall-clock cycles."""
        dut = self.dut
        ctx = f"frame of {len(words)} into ({addr:#x}, {length})"
        want = dma.s2mm(words, addr, length)
        lo, hi = max(addr - GUARD, 0), min(addr + max(length, 0) + GUARD, RAM_BYTES)
        fill = bytes(self.rng.getrandbits(8) for _ in range(hi - lo))
        self.ram.write(lo, fill)
        self.aws.clear()
        c0 = int(dut.cycles.value)
        dut.desc_addr.value = addr
        dut.desc_len.value = length
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        refused = want.status >> SPEC["DMA_ERR_DESC_BIT"] & 1
        if not refused:
            await self.source.send(AxiStreamFrame(words))
        wall = 1
        while not int(dut.done.value):
            assert not (refused and int(dut.s_axis_tready.value)), f"{ctx}: refused, but TREADY"
            await FallingEdge(dut.clk)
            wall += 1
            assert wall < 50 * (len(words) + 10), f"{ctx}: no done"
        status = (int(dut.err_desc.value) << SPEC["DMA_ERR_DESC_BIT"]) \
            | (int(dut.err_resp.value) << SPEC["DMA_ERR_RESP_BIT"]) \
            | (int(dut.err_overflow.value) << SPEC["DMA_ERR_OVERFLOW_BIT"])
        assert status == want.status, f"{ctx}: status {status} != model {want.status}"
        assert int(dut.bytes.value) == want.bytes, f"{ctx}: bytes {int(dut.bytes.value)} != model {want.bytes}"
        await FallingEdge(dut.clk)  # the done cycle is counted at its end
        assert self.aws == want.bursts, f"{ctx}: bursts {self.aws[:4]} != model {want.bursts[:4]}"
        got = int(dut.cycles.value) - c0
        assert got == want.cycles, f"{ctx}: working cycles {got} != model {want.cycles}"
        expect = bytearray(fill)
        written = b"".join(w.to_bytes(BEAT, "little") for w in want.words)
        expect[addr - lo:addr - lo + len(written)] = written
        assert self.ram.read(lo, hi - lo) == bytes(expect), f"{ctx}: memory differs"
        assert self.source.empty() or refused, f"{ctx}: words left in the source"
        return wall


def _word(rng: random.Random) -> int:
    return rng.getrandbits(SPEC["DMA_DATA_BITS"])


@cocotb.test()
async def random_frames_under_delays(dut) -> None:
    b = Bench(dut, 21, delays=0.3)
    await b.reset()
    rng = random.Random(22)
    cases = [(1, 0, BEAT), (3, 4096 - BEAT, 3 * BEAT), (40, 4096 - 3 * BEAT, 64 * BEAT)]  # one; across a page
    for _ in range(30):
        n = rng.choice([1, 2, rng.randrange(1, dma.BURST + 1), rng.randrange(1, 400)])
        room = n + rng.choice([0, 0, rng.randrange(0, 50)])
        addr = rng.randrange(GUARD // BEAT, (RAM_BYTES - room * BEAT - GUARD) // BEAT) * BEAT
        cases.append((n, addr, room * BEAT))
    cases += [(50, 1024, 20 * BEAT), (17, 8192 - 5 * BEAT, 16 * BEAT), (5, 2048, 5 * BEAT)]  # overflows; exact fit
    for n, addr, length in cases:
        await b.frame([_word(rng) for _ in range(n)], addr, length)
    for addr, length in ((2, 8 * BEAT), (1024, 8 * BEAT + 1), (1024, 0)):  # refused
        await b.frame([_word(rng) for _ in range(4)], addr, length)
    await b.frame([_word(rng) for _ in range(33)], 512, 64 * BEAT)


@cocotb.test()
async def throughput_without_delays(dut) -> None:
    b = Bench(dut, 23, delays=0.0)
    await b.reset()
    rng = random.Random(24)
    beats = 2048
    wall = await b.frame([_word(rng) for _ in range(beats)], 0, beats * BEAT)
    dut._log.info(f"{beats} beats in {wall} cycles without wait states: {wall / beats:.3f} cycles a beat")
    assert wall < 1.5 * beats, f"{wall} cycles for {beats} beats"
