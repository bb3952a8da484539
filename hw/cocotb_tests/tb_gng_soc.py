"""cocotb bench for gng_soc, the loop with its DMA: cocotbext-axi's AxiRam as the DDR (random delays on
AR, R, AW, W and B), an AxiLiteMaster as the ARM (every channel stalled a quarter of the cycles,
discmahn_sim.axil). An epoch is what a driver does: the loop's parameters and (when asked) the graph
through the forwarded loop registers, the samples written to a DDR buffer, the two descriptors, CTRL
start, wait for irq, the tables read from DDR. Compared with discmahn_models.loop: the table words in
DDR, the per-sample search results (trace), the loop's working cycles (its CYCLES register, read through
the forwarding), the bytes written; and STATUS, the irq line against CTRL, the bytes around the table
buffer untouched; NODES against the model's slots in use. Epochs back to back without reloading, with
insertion on from 3 nodes to the cap, a table buffer too small (overflow), refused
descriptors (nothing read or written), a reset in mid-epoch."""
from __future__ import annotations

import logging
import os
import random

import cocotb
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge
from cocotbext.axi import AxiBus, AxiRam

from discmahn_models.loop import LoopModel, sample_word
from discmahn_models.spec import SPEC
from discmahn_sim.axil import AxilPort, random_pauses

LANES = int(os.environ["GNG_LANES"])
N_MAX = int(os.environ["GNG_N_MAX"])
DEG = int(os.environ["GNG_DEG"])
N_SAMPLES = int(os.environ.get("GNG_TB_SAMPLES", "300"))
LOOP = {k[len("LOOP_REG_"):]: v for k, v in SPEC.items() if k.startswith("LOOP_REG_")}
SOC = {k[len("SOC_REG_"):]: v for k, v in SPEC.items() if k.startswith("SOC_REG_")}
FRAC = SPEC["COORD_FRAC_BITS"]
OP = SPEC["CMD_OP_LSB"]
BEAT = SPEC["DMA_DATA_BITS"] // 8
RAM_BYTES = 1 << 18
SAMPLES_AT, TABLES_AT = 0x1000, 0x20000  # DDR buffers (the table buffer's first burst is a full one)
GUARD = 64
START, ACK, IRQ_EN = (1 << SPEC[f"SOC_CTRL_{b}_BIT"] for b in ("START", "DONE", "IRQ_EN"))
PARAMS = {"n_active": "N_ACTIVE", "rate_win": "RATE_WIN", "rate_neigh": "RATE_NEIGH", "inv_decay": "INV_DECAY",
          "max_age": "MAX_AGE", "lam": "LAMBDA", "max_nodes": "MAX_NODES", "split": "SPLIT"}


class Soc:
    """The SoC with its DDR and its ARM master, and the loop model it must match."""

    def __init__(self, dut, seed: int):
        self.dut = dut
        self.rng = random.Random(seed)
        self.port = AxilPort(dut, seed=seed, pause_share=0.25)  # clock, reset held, AXI4-Lite master
        logging.getLogger(f"cocotb.{dut._name}.m_axi").setLevel(logging.WARNING)
        self.ram = AxiRam(AxiBus.from_prefix(dut, "m_axi"), dut.clk, dut.rst, size=RAM_BYTES)
        for ch in (self.ram.read_if.ar_channel, self.ram.read_if.r_channel, self.ram.write_if.aw_channel,
                   self.ram.write_if.w_channel, self.ram.write_if.b_channel):
            ch.set_pause_generator(random_pauses(random.Random(self.rng.getrandbits(32)), 0.3))
        self.model = LoopModel(LANES, N_MAX, DEG)
        self.trace: list[int] = []
        self.cfg: dict[str, int] = {}
        self.epochs = 0
        # table words held by the S2MM engine while a slot's or a row's READ runs in the write-back
        self.wb_stalls = {"slot_read": 0, "row_read": 0}
        cocotb.start_soon(self._watch())

    async def _watch(self) -> None:
        dut = self.dut
        core = dut.u_loop.u_core
        while True:
            await RisingEdge(dut.clk)
            if dut.trace_valid.value == 1:
                self.trace.append(int(dut.trace_result.value))
            if core.held.value == 1:
                self.wb_stalls["slot_read"] += int(core.kbusy.value)
                self.wb_stalls["row_read"] += int(core.u_seq.u_adj.busy.value)

    async def reset(self) -> None:
        await self.port.reset()
        self.model.reset()
        self.trace = []

    async def configure(self, n_active: int, max_age: int, **ins: int) -> None:
        """Random rates; insertion (lam, max_nodes, split) only when given, else off (LAMBDA's reset 0)."""
        cfg = {"n_active": n_active, "rate_win": self.rng.randrange(0, 1 << 16),
               "rate_neigh": self.rng.randrange(0, 1 << 13),
               "inv_decay": self.rng.randrange(SPEC["GAIN_ONE"], SPEC["INV_DECAY_MAX"] + 1),
               "min_dist2": self.rng.choice([0, 9 << 16]), "max_age": max_age, **ins}
        for name, value in cfg.items():
            if name == "min_dist2":
                await self.port.write(LOOP["MIN_DIST2_LO"], value & 0xFFFFFFFF)
                await self.port.write(LOOP["MIN_DIST2_HI"], value >> 32)
            else:
                await self.port.write(LOOP[PARAMS[name]], value)
        for name in ("n_active", "lam", "max_nodes", "split", "inv_decay"):  # read back through the forwarding
            if name in cfg:
                assert await self.port.read(LOOP[PARAMS[name]]) == cfg[name], name
        self.cfg = cfg

    async def _idle(self) -> None:
        while await self.port.read(LOOP["CTRL"]) & (1 << SPEC["LOOP_CTRL_BUSY_BIT"]):
            pass

    async def host(self, op: int, args: tuple[int, int, int, int] = (0, 0, 0, 0)) -> None:
        await self.port.write(LOOP["CMD"], op << OP)
        for k, a in enumerate(args):
            await self.port.write(LOOP[f"ARG{k}"], a)
        await self.port.write(LOOP["CTRL"], 1 << SPEC["LOOP_CTRL_START_BIT"])
        await self._idle()
        self.model.host(op << OP, args, self.cfg)

    async def load(self, nodes: list[tuple[int, int]]) -> None:
        await self.host(SPEC["OP_CLEAR"])
        await self.port.write(LOOP["CTRL"], 1 << SPEC["LOOP_CTRL_CLEAR_EDGES_BIT"])
        await self._idle()
        self.model.clear_edges()
        for slot, (x, y) in enumerate(nodes):
            await self.host(SPEC["OP_WRITE"], (slot | (1 << SPEC["ARG0_VALID_BIT"]), x << FRAC, y << FRAC, 0))

    async def run(self, samples: list[tuple[int, int]], table_bytes: int | None = None,
                  samples_at: int = SAMPLES_AT) -> None:
        """One epoch through the DMA, everything compared with the model."""
        self.epochs += 1
        ctx = f"epoch {self.epochs} ({len(samples)} samples)"
        words = [sample_word(x, y) for x, y in samples]
        self.ram.write(samples_at, b"".join(w.to_bytes(BEAT, "little") for w in words))
        want = None
        first = len(self.model.trace)
        for k, w in enumerate(words):
            want = self.model.sample(w, k == len(words) - 1, self.cfg)
        assert want is not None
        room = table_bytes if table_bytes is not None else len(want) * BEAT + 256
        guard = bytes(self.rng.getrandbits(8) for _ in range(room + 2 * GUARD))
        self.ram.write(TABLES_AT - GUARD, guard)
        start = len(self.trace)
        await self._epoch(samples_at, len(words) * BEAT, TABLES_AT, room)
        status = await self.port.read(SOC["STATUS"])
        kept = min(len(want), room // BEAT)
        overflow = int(kept < len(want)) << (SPEC["SOC_STATUS_S2MM_LSB"] + SPEC["DMA_ERR_OVERFLOW_BIT"])
        assert status == overflow, f"{ctx}: STATUS {status:#x}, want {overflow:#x}"
        assert await self.port.read(SOC["S2MM_BYTES"]) == kept * BEAT, f"{ctx}: bytes"
        got = self.ram.read(TABLES_AT - GUARD, room + 2 * GUARD)
        expect = bytearray(guard)
        expect[GUARD:GUARD + kept * BEAT] = b"".join(w.to_bytes(BEAT, "little") for w in want[:kept])
        for k in range(kept):
            g = int.from_bytes(got[GUARD + k * BEAT:GUARD + (k + 1) * BEAT], "little")
            assert g == want[k], f"{ctx}: table word {k} {g:#010x} != model {want[k]:#010x}"
        assert got == bytes(expect), f"{ctx}: bytes outside the table buffer changed"
        assert self.trace[start:] == self.model.trace[first:], f"{ctx}: search results differ"
        assert await self.port.read(LOOP["CYCLES"]) == self.model.cycles, f"{ctx}: loop cycles"
        assert await self.port.read(LOOP["NODES"]) == self.model.n_cur, f"{ctx}: NODES"
        cycles = await self.port.read(SOC["EPOCH_CYCLES"])
        self.dut._log.info(f"{ctx}: {cycles} cycles from start to irq, {len(want)} table words, "
                           f"{cycles / len(words):.1f} a sample (loop's working cycles "
                           f"{sum(self.model.costs[first:]) / len(words):.1f})")

    async def _epoch(self, mm2s_at: int, mm2s_len: int, s2mm_at: int, s2mm_len: int) -> None:
        """The driver's sequence: descriptors, start, wait for the irq, check and acknowledge it."""
        dut = self.dut
        for reg, value in (("MM2S_ADDR", mm2s_at), ("MM2S_LEN", mm2s_len), ("S2MM_ADDR", s2mm_at),
                           ("S2MM_LEN", s2mm_len)):
            await self.port.write(SOC[reg], value)
            assert await self.port.read(SOC[reg]) == value, reg
        await self.port.write(SOC["CTRL"], START | IRQ_EN)
        self.port.stalls(False)  # nothing on the register port until the irq: no per-cycle Python
        waited = 0
        while dut.irq.value != 1:
            await FallingEdge(dut.clk)
            waited += 1
            assert waited < 2000 * (mm2s_len // BEAT + 10), "no irq"
        self.port.stalls(True)
        ctrl = await self.port.read(SOC["CTRL"])
        assert ctrl == ACK | IRQ_EN, f"CTRL {ctrl:#x} at the irq (done pending, enabled, not busy)"
        await self.port.write(SOC["CTRL"], ACK | IRQ_EN)
        await FallingEdge(dut.clk)
        assert dut.irq.value == 0, "irq not acknowledged"
        assert await self.port.read(SOC["CTRL"]) == IRQ_EN


def _points(rng: random.Random, count: int, span: int) -> list[tuple[int, int]]:
    return [(rng.randrange(span), rng.randrange(span)) for _ in range(count)]


@cocotb.test()
async def epochs_through_ddr(dut) -> None:
    soc = Soc(dut, 31)
    await soc.reset()
    rng = random.Random(32)
    n = min(12, N_MAX)
    await soc.configure(n, 4)
    await soc.load(_points(rng, n, 64))
    per = max(N_SAMPLES // 4, 1)
    for max_age in (4, 0, 20):  # back to back, the graph kept
        soc.cfg["max_age"] = max_age
        await soc.port.write(LOOP["MAX_AGE"], max_age)
        await soc.run(_points(rng, per, 64))
    # a slow DDR (W stalled 90 % of the cycles) and 16 nodes (48 node words, more than the S2MM FIFO
    # holds): the FIFO fills in the write-back and holds the loop's words while its slot and row READs
    # run (wb_stalls); the count stays the model's
    n = min(16, N_MAX)
    await soc.configure(n, 4)
    await soc.load(_points(rng, n, 64))
    w_channel = soc.ram.write_if.w_channel
    w_channel.set_pause_generator(random_pauses(random.Random(33), 0.9))
    await soc.run(_points(rng, per, 64))
    w_channel.set_pause_generator(random_pauses(random.Random(34), 0.3))
    # the table buffer too small: the write-back stops at its end, STATUS says so, the rest is untouched
    await soc.run(_points(rng, per, 64), table_bytes=8 * BEAT)
    assert all(soc.wb_stalls.values()), soc.wb_stalls  # S2MM backpressure with READs in flight, both loops


@cocotb.test()
async def insertion_through_ddr(dut) -> None:
    """Insertion on, from 3 nodes, epochs back to back: the table grows (NODES and the frame's length with
    it) to the cap and stays there; every table word, trace entry and cycle count as the model's."""
    soc = Soc(dut, 51)
    await soc.reset()
    rng = random.Random(52)
    cap = min(10, N_MAX)
    await soc.configure(3, 20, lam=15, max_nodes=cap, split=rng.randrange(1 << 15, 1 << 16))
    await soc.load(_points(rng, 3, 64))
    per = max(N_SAMPLES // 2, 1)
    sizes = []
    for _ in range(3):
        await soc.run(_points(rng, per, 64))
        sizes.append(soc.model.n_cur)
    assert 3 < sizes[0] and soc.model.outcomes["new"] > 0, sizes
    assert N_SAMPLES < 300 or soc.model.outcomes["cap"] > 0, soc.model.outcomes


@cocotb.test()
async def refused_descriptors_and_reset(dut) -> None:
    soc = Soc(dut, 41)
    await soc.reset()
    rng = random.Random(42)
    desc = 1 << SPEC["DMA_ERR_DESC_BIT"]
    refused = desc | (desc << SPEC["SOC_STATUS_S2MM_LSB"])
    for bad in ((SAMPLES_AT + 2, 40, TABLES_AT, 400), (SAMPLES_AT, 0, TABLES_AT, 400),
                (SAMPLES_AT, 40, TABLES_AT, 401)):
        await soc._epoch(*bad)
        assert await soc.port.read(SOC["STATUS"]) == refused, bad
        assert await soc.port.read(LOOP["CYCLES"]) == 0, "the loop ran"
    # N = 2, then a reset in mid-epoch (node and edge memories are block RAM: cleared and reloaded)
    await soc.configure(2, 10)
    await soc.load([(10, 10), (50, 50)])
    await soc.run(_points(rng, 20, 64))
    words = [sample_word(x, y) for x, y in _points(rng, 40, 64)]
    soc.ram.write(SAMPLES_AT, b"".join(w.to_bytes(BEAT, "little") for w in words))
    for reg, value in (("MM2S_ADDR", SAMPLES_AT), ("MM2S_LEN", 40 * BEAT), ("S2MM_ADDR", TABLES_AT),
                       ("S2MM_LEN", 4096)):
        await soc.port.write(SOC[reg], value)
    await soc.port.write(SOC["CTRL"], START | IRQ_EN)
    await ClockCycles(dut.clk, 400)
    assert await soc.port.read(SOC["CTRL"]) & START, "not busy in mid-epoch"
    await soc.reset()
    assert await soc.port.read(SOC["CTRL"]) == 0
    await soc.configure(6, 3)
    await soc.load(_points(rng, 6, 64))
    await soc.run(_points(rng, 30, 64))
    await soc.run(_points(rng, 30, 64), samples_at=SAMPLES_AT + 4096 - 3 * BEAT)  # across a page
