"""cocotbext-axi bus models on the accelerator's s_axil_* ports (gng_loop, gng_soc), with seeded random backpressure.

One `AxilPort` serves the benches and the `rtl` MMIO server alike. Pauses are drawn per clock cycle from
a seeded generator: on AW and W independently (so AW leads W, W leads AW, or both arrive together, as
AXI allows), on AR, and on BREADY and RREADY. A pause generator wakes Python on every clock, so a bench
switches them off (`stalls(False)`) while it only waits for the accelerator.
"""
from __future__ import annotations

import itertools
import logging
import random
from collections.abc import Iterator

from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, with_timeout
from cocotbext.axi import AxiLiteBus, AxiLiteMaster

from discmahn_models.spec import SPEC

CLOCK_NS = 10


def random_pauses(rng: random.Random, share: float) -> Iterator[bool]:
    """An endless per-cycle pause pattern: True (stall) with probability `share`."""
    return (rng.random() < share for _ in itertools.count())


class AxilPort:
    """Clock, reset and an AxiLiteMaster on the DUT; `pause_share` > 0 stalls every channel at random."""

    def __init__(self, dut, seed: int = 0, pause_share: float = 0.0):
        self.dut = dut
        dut.rst.value = 1  # in reset from time 0, so no channel ever samples an undriven ready or valid
        Clock(dut.clk, CLOCK_NS, unit="ns").start()
        # the master logs every transaction at INFO: far too much for thousands of accesses
        logging.getLogger(f"cocotb.{dut._name}.s_axil").setLevel(logging.WARNING)
        self.master = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axil"), dut.clk, dut.rst)
        self.rng = random.Random(seed)
        self.pause_share = pause_share
        self.stalls(pause_share > 0)

    def _channel(self, name: str):
        side = self.master.write_if if name in ("aw", "w", "b") else self.master.read_if
        return getattr(side, f"{name}_channel")

    def stalls(self, on: bool) -> None:
        """Start (fresh seeded patterns) or stop the random stalls on every channel."""
        for name in ("aw", "w", "b", "ar", "r"):
            channel = self._channel(name)
            if on and self.pause_share > 0:
                seed = self.rng.getrandbits(32)
                channel.set_pause_generator(random_pauses(random.Random(seed), self.pause_share))
            else:
                channel.clear_pause_generator()
                channel.pause = False

    async def reset(self, cycles: int = 3) -> None:
        """Synchronous reset for `cycles` clocks; returns just after a falling edge."""
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, cycles)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0

    async def write(self, offset: int, value: int) -> None:
        """One AXI4-Lite write of a whole register; returns once BRESP has been accepted."""
        await self.master.write_dword(offset, value & SPEC["WORD_MASK"])

    async def read(self, offset: int) -> int:
        return await self.master.read_dword(offset)

    async def split_write(self, offset: int, value: int, first: str, gap: int) -> None:
        """One write whose AW (`first` "aw") or W beat is accepted `gap` cycles before the other, as AXI
        allows; returns once its one OKAY response is back and no second one has come. The first slave
        (the per-sample design's, since removed) lost such a write: it raised AWREADY without WVALID and never answered it."""
        self.stalls(False)  # the gap is the test's, not a random pause's
        write_if = self.master.write_if
        beats = {"aw": (write_if.aw_channel, {"awaddr": offset, "awprot": 0}),
                 "w": (write_if.w_channel, {"wdata": value & SPEC["WORD_MASK"], "wstrb": 0xF})}
        second = "w" if first == "aw" else "aw"
        await _send_channel(beats[first][0], **beats[first][1])
        await ClockCycles(self.dut.clk, gap)
        await _send_channel(beats[second][0], **beats[second][1])
        resp = await with_timeout(write_if.b_channel.recv(), CLOCK_NS * 2 * (gap + 5), "ns")
        assert int(resp.bresp) == 0, f"BRESP {int(resp.bresp)}"
        await ClockCycles(self.dut.clk, 2)
        assert write_if.b_channel.empty(), "more than one write response"
        self.stalls(self.pause_share > 0)


async def _send_channel(channel, **fields) -> None:
    """Queue one beat on an AW or W source of the cocotbext-axi master and wait until it is accepted."""
    beat = channel._transaction_obj()
    for name, value in fields.items():
        setattr(beat, name, value)
    await channel.send(beat)
    await channel.wait()
