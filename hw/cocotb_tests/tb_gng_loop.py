"""cocotb bench for gng_loop, the sample loop as a peripheral: the epochs and corner cases of
tb_gng_loop_core (cocotbext-axi stream source and sink with random pauses; every output word, the
per-sample search results and cycles compared with discmahn_models.loop), but the parameters, the host
commands (CLEAR, node WRITEs), the edge clear, irq acknowledge and CYCLES go through the AXI4-Lite
register file with cocotbext-axi's AxiLiteMaster, every channel stalled at random (discmahn_sim.axil);
the irq line is checked against CTRL's pending bit; parameters and INFO read back; MAX_NODES above
N_MAX holds N_MAX (discmahn_models.soc.count_held) and the cap then stops insertion at N_MAX, N_ACTIVE
likewise and the write-back then stops at N_MAX slots; INV_DECAY outside [1, 2) holds its nearest end
(discmahn_models.soc.inv_decay_held) and the errors' gain then stays in [1, 4);
searches replayed after an early start, per sample, as in tb_gng_loop_core; the slave's split writes and
register traffic under backpressure with every ordering of AW and W counted on the pins."""
from __future__ import annotations

import random

import cocotb
from cocotb.triggers import ClockCycles, RisingEdge
from discmahn_sim.axil import AxilPort
from tb_gng_loop_core import (LANES, N_MAX, Harness, _samples, _start, corners_on, fixup_on,
                              insertion_epochs_on, late_samples_on, random_epochs_on, replays_on)

from discmahn_models.soc import count_held, inv_decay_held
from discmahn_models.spec import SPEC

REG = {k[len("LOOP_REG_"):]: v for k, v in SPEC.items() if k.startswith("LOOP_REG_")}
START = 1 << SPEC["LOOP_CTRL_START_BIT"]
CLEAR_EDGES = 1 << SPEC["LOOP_CTRL_CLEAR_EDGES_BIT"]
IRQ = 1 << SPEC["LOOP_CTRL_IRQ_BIT"]
IRQ_EN = 1 << SPEC["LOOP_CTRL_IRQ_EN_BIT"]
BUSY = 1 << SPEC["LOOP_CTRL_BUSY_BIT"]
PARAM_REGS = {"n_active": "N_ACTIVE", "rate_win": "RATE_WIN", "rate_neigh": "RATE_NEIGH", "inv_decay": "INV_DECAY",
              "max_age": "MAX_AGE", "lam": "LAMBDA", "max_nodes": "MAX_NODES", "split": "SPLIT"}


class AxilHarness(Harness):
    """Harness whose control goes through the AXI4-Lite registers (a quarter of the cycles stalled)."""

    def _control_init(self) -> None:
        self.port = AxilPort(self.dut, seed=37, pause_share=0.25)  # starts the clock, holds reset
        self.cycles_signal = self.dut.trace_cycles
        self.ins_signals = (self.dut.u_loop.u_core.trace_ins, self.dut.u_loop.u_core.trace_ins_slot)
        u_seq = self.dut.u_loop.u_core.u_seq
        self.mark_signals = (u_seq.mark_push, u_seq.mark_kill, u_seq.mark_word)
        self.replay_signal = self.dut.u_loop.u_core.u_kernel.replay
        self.cancel_signal = self.dut.u_loop.u_core.u_kernel.pre_cancel
        core = self.dut.u_loop.u_core
        self.early_signals = (core.early_go, core.early_wait, core.k_auto)
        self.wb_signals = (core.held, core.kbusy, core.u_seq.u_adj.busy)

    async def reset(self) -> None:
        """Reset clears the registers and the irq enable: written again, as a driver would."""
        await super().reset()
        await self.port.write(REG["CTRL"], IRQ_EN)

    async def set_params(self, cfg: dict[str, int]) -> None:
        for name, value in cfg.items():
            if name == "min_dist2":
                await self.port.write(REG["MIN_DIST2_LO"], value & 0xFFFFFFFF)
                await self.port.write(REG["MIN_DIST2_HI"], value >> 32)
            else:
                await self.port.write(REG[PARAM_REGS[name]], value)
        for name in ("n_active", "max_age", "lam", "max_nodes", "split", "inv_decay"):
            if name in cfg:
                assert await self.port.read(REG[PARAM_REGS[name]]) == cfg[name], name

    async def issue(self, cmd: int, args: tuple[int, int, int, int]) -> None:
        await self.port.write(REG["CMD"], cmd)
        for k, a in enumerate(args):
            await self.port.write(REG[f"ARG{k}"], a)
        await self.port.write(REG["CTRL"], START | IRQ_EN)

    async def pulse_clear_edges(self) -> None:
        await self.port.write(REG["CTRL"], CLEAR_EDGES | IRQ_EN)

    async def busy(self) -> bool:
        return bool(await self.port.read(REG["CTRL"]) & BUSY)

    async def cycles(self) -> int:
        return await self.port.read(REG["CYCLES"])

    async def irq(self) -> bool:
        ctrl = await self.port.read(REG["CTRL"])
        assert ctrl & IRQ_EN, f"CTRL {ctrl:#x}"
        assert int(self.dut.irq.value) == int(bool(ctrl & IRQ)), f"irq line against CTRL {ctrl:#x}"
        return bool(ctrl & IRQ)

    async def ack_irq(self) -> None:
        await self.port.write(REG["CTRL"], IRQ | IRQ_EN)


@cocotb.test()
async def random_epochs(dut) -> None:
    h = await _start(dut, 3, harness=AxilHarness)
    assert await h.port.read(REG["INFO"]) == (N_MAX << SPEC["INFO_NMAX_LSB"]) | LANES
    await random_epochs_on(h)


@cocotb.test()
async def two_nodes_ties_and_reset(dut) -> None:
    await corners_on(await _start(dut, 5, harness=AxilHarness))


@cocotb.test()
async def replays(dut) -> None:
    await replays_on(await _start(dut, 11, harness=AxilHarness))


@cocotb.test()
async def late_samples(dut) -> None:
    await late_samples_on(await _start(dut, 23, harness=AxilHarness))


@cocotb.test()
async def fixup(dut) -> None:
    await fixup_on(await _start(dut, 19, harness=AxilHarness))


@cocotb.test()
async def insertion(dut) -> None:
    h = await _start(dut, 9, harness=AxilHarness)
    await insertion_epochs_on(h)
    assert await h.port.read(REG["NODES"]) == h.model.n_cur  # the slots in use after the insertions


@cocotb.test()
@cocotb.parametrize(first=["aw", "w"], gap=[1, 3])
async def split_write_is_not_lost(dut, first: str, gap: int) -> None:
    """The slave's regression (gng_axil_regs; its first version lost this write): AW accepted `gap` cycles
    before W (and W before AW) still writes, with one BRESP."""
    h = await _start(dut, 10, harness=AxilHarness)
    value = 0x5A5A0000 | gap << 4 | (first == "aw")
    await h.port.split_write(REG["LAMBDA"], value, first, gap)
    assert await h.port.read(REG["LAMBDA"]) == value & SPEC["N_ACTIVE_MASK"]


@cocotb.test()
async def max_nodes_above_n_max(dut) -> None:
    """MAX_NODES written above N_MAX holds N_MAX and reads it back (the model's register); an epoch that
    inserts at every update then fills every slot and stops at N_MAX, as the model does (the register
    used to hold the word, and the insertion after N_MAX slots wrote slot N_MAX mod N_MAX, slot 0)."""
    h = await _start(dut, 11, harness=AxilHarness)
    for value in (N_MAX - 1, N_MAX, N_MAX + 1, SPEC["N_ACTIVE_MASK"], SPEC["WORD_MASK"]):
        await h.port.write(REG["MAX_NODES"], value)
        assert await h.port.read(REG["MAX_NODES"]) == count_held(value, N_MAX), value
    rng = random.Random(12)
    await h.configure(4, 50, lam=1, max_nodes=N_MAX, split=1 << 15)
    await h.port.write(REG["MAX_NODES"], SPEC["N_ACTIVE_MASK"])  # what the driver would refuse
    h.cfg["max_nodes"] = count_held(SPEC["N_ACTIVE_MASK"], N_MAX)
    await h.load(_samples(rng, 4, 64))
    await h.epoch(_samples(rng, 2 * N_MAX + 20, 64))
    assert h.model.outcomes["cap"] and h.model.n_cur == N_MAX, (h.model.outcomes, h.model.n_cur)
    assert await h.port.read(REG["NODES"]) == N_MAX


@cocotb.test()
async def inv_decay_outside_its_range(dut) -> None:
    """INV_DECAY written below 1.0 or at 2.0 and above holds 1.0 or the largest value below 2 and reads it
    back (the model's register); an epoch under the largest then renormalises (halves the gain, shifts
    every error) on almost every decay sweep, RTL == model (the register used to take any word, and a
    gain of 4 or more would need two shifts in one sweep)."""
    h = await _start(dut, 15, harness=AxilHarness)
    one = SPEC["GAIN_ONE"]
    for value in (0, one - 1, one, one + 12345, 2 * one - 1, 2 * one, SPEC["WORD_MASK"]):
        await h.port.write(REG["INV_DECAY"], value)
        assert await h.port.read(REG["INV_DECAY"]) == inv_decay_held(value), hex(value)
    rng = random.Random(16)
    await h.configure(6, 8)
    await h.port.write(REG["INV_DECAY"], SPEC["WORD_MASK"])  # what the driver would refuse
    h.cfg["inv_decay"] = inv_decay_held(SPEC["WORD_MASK"])
    await h.load(_samples(rng, 6, 64))
    shifts = h.model.kernel.shifts
    await h.epoch(_samples(rng, 60, 64))
    assert h.model.kernel.shifts - shifts > 20, h.model.kernel.shifts - shifts


@cocotb.test()
async def n_active_above_n_max(dut) -> None:
    """N_ACTIVE written above N_MAX holds N_MAX and reads it back (the model's register); a graph of N_MAX
    nodes loaded under N_ACTIVE 0xFFFF then trains and writes back exactly N_MAX slots, as the model does
    (the register used to hold the word: the loop took 0xFFFF slots and the write-back wrapped)."""
    h = await _start(dut, 13, harness=AxilHarness)
    for value in (N_MAX - 1, N_MAX, N_MAX + 1, SPEC["N_ACTIVE_MASK"], SPEC["WORD_MASK"]):
        await h.port.write(REG["N_ACTIVE"], value)
        assert await h.port.read(REG["N_ACTIVE"]) == count_held(value, N_MAX), value
    rng = random.Random(14)
    await h.configure(N_MAX, 20)
    await h.port.write(REG["N_ACTIVE"], SPEC["N_ACTIVE_MASK"])  # what the driver would refuse
    h.cfg["n_active"] = count_held(SPEC["N_ACTIVE_MASK"], N_MAX)
    await h.load(_samples(rng, N_MAX, 64))
    await h.epoch(_samples(rng, 3 * N_MAX, 64))
    assert await h.port.read(REG["NODES"]) == N_MAX


class HandshakeLog:
    """Counts, per write, whether AW was accepted before, after or in the same cycle as W."""

    def __init__(self, dut):
        self.dut = dut
        self.order = {"aw first": 0, "w first": 0, "together": 0}

    async def run(self) -> None:
        dut, aw_at, w_at, cycle = self.dut, [], [], 0
        while True:
            await RisingEdge(dut.clk)
            cycle += 1
            if int(dut.s_axil_awvalid.value) and int(dut.s_axil_awready.value):
                aw_at.append(cycle)
            if int(dut.s_axil_wvalid.value) and int(dut.s_axil_wready.value):
                w_at.append(cycle)
            while aw_at and w_at:
                a, w = aw_at.pop(0), w_at.pop(0)
                self.order["aw first" if a < w else "w first" if w < a else "together"] += 1


@cocotb.test(timeout_time=2, timeout_unit="ms")  # a slave that loses a write hangs the master
async def register_traffic_under_backpressure(dut) -> None:
    """Writes and read-backs of plain registers with every channel stalled at random (AWVALID, WVALID,
    BREADY, ARVALID, RREADY): every value arrives, in order, and every ordering of AW and W occurs."""
    rng = random.Random(15)
    h = await _start(dut, 15, harness=AxilHarness)
    log = HandshakeLog(dut)
    cocotb.start_soon(log.run())
    plain = {"LAMBDA": SPEC["N_ACTIVE_MASK"], "SPLIT": (1 << SPEC["RATE_BITS"]) - 1,
             "MAX_AGE": (1 << SPEC["AGE_BITS"]) - 1}
    for _ in range(300):
        name = rng.choice(sorted(plain))
        value = rng.getrandbits(32)
        await h.port.write(REG[name], value)
        if rng.random() < 0.5:
            got = await h.port.read(REG[name])
            assert got == value & plain[name], f"{name}: {got:#x} != {value:#x}"
    await ClockCycles(dut.clk, 2)
    assert min(log.order.values()) > 10, f"AW/W orderings seen: {log.order}"
