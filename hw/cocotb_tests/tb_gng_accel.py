"""cocotb bench for gng_accel: random register traffic compared with the model bit for bit and cycle for
cycle, plus edge cases (ties, N = 2, invalid nodes, limits, saturation, skips, overflow, busy writes, reset)
and the AXI4-Lite port itself (AW before W, W before AW, both together, BREADY/RREADY backpressure).
Every bus access goes through cocotbext-axi; the random tests stall every channel at random.
"""
from __future__ import annotations

import os
import random

import cocotb
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from discmahn_models.device import GngDeviceModel
from discmahn_models.spec import SPEC
from discmahn_sim.axil import AxilPort

LANES = int(os.environ["GNG_LANES"])
N_MAX = int(os.environ["GNG_N_MAX"])
N_COMMANDS = int(os.environ.get("GNG_TB_COMMANDS", "2000"))
SEED = int(os.environ.get("GNG_TB_SEED", "1"))
PAUSE_SHARE = 0.25   # share of cycles each AXI channel stalls in the random tests
R = SPEC
# read back after each command; every register is covered, the rarer ones every few commands
SWEEP_RESULTS = ["REG_CYCLES", "REG_RES_WIN", "REG_RES_MAX", "REG_RES_MAXERR"]
NODE_RESULTS = ["REG_CYCLES", "REG_RES_X", "REG_RES_Y", "REG_RES_ERR", "REG_RES_NODE"]
RARE_RESULTS = ["REG_CTRL", "REG_RES_DSUM_LO", "REG_RES_DSUM_HI", "REG_CMD", "REG_N_ACTIVE", "REG_INFO"]


class Harness:
    """The RTL behind an AXI4-Lite master and the model, fed the same writes."""

    def __init__(self, dut, seed: int = SEED, pause_share: float = 0.0):
        self.dut = dut
        self.bus = AxilPort(dut, seed, pause_share)
        self.model = GngDeviceModel(LANES, N_MAX)
        self.commands = 0

    async def reset(self) -> None:
        await self.bus.reset()
        self.model.reset()

    async def write(self, name: str, value: int) -> None:
        await self.bus.write(R[name], value)
        self.model.write(R[name], value)

    async def compare(self, names: list[str], context: str) -> None:
        for name in names:
            got = await self.bus.read(R[name])
            want = self.model.read(R[name])
            assert got == want, f"{context}: {name} rtl {got:#x} != model {want:#x}"

    async def command(self, word: int, via_ctrl: bool = False) -> None:
        """Start a command (CMD_GO, or CMD then CTRL.ap_start), wait for ap_done, compare its results."""
        if via_ctrl:
            await self.write("REG_CMD", word)
            await self.write("REG_CTRL", 1 << R["CTRL_START_BIT"])
        else:
            await self.write("REG_CMD_GO", word)
        if not int(self.dut.irq.value):
            self.bus.stalls(False)
            await RisingEdge(self.dut.irq)
            await FallingEdge(self.dut.clk)
            self.bus.stalls(True)
        self.commands += 1
        op = word & ((1 << R["CMD_OP_BITS"]) - 1)
        names = NODE_RESULTS if op == R["OP_READ"] else SWEEP_RESULTS if op == R["OP_SWEEP"] else \
            ["REG_CYCLES"]
        if self.commands % 16 == 0:
            names = names + RARE_RESULTS
        await self.compare(names, f"command {self.commands} word {word:#x}")

    async def write_node(self, idx: int, x: int, y: int, err: int, valid: bool = True) -> None:
        await self.write("REG_ARG0", idx | (int(valid) << R["ARG0_VALID_BIT"]))
        await self.write("REG_ARG1", x)
        await self.write("REG_ARG2", y)
        await self.write("REG_ARG3", err)
        await self.command(R["OP_WRITE"])

    async def read_node(self, idx: int) -> None:
        await self.write("REG_ARG0", idx)
        await self.command(R["OP_READ"])


def sweep_word(x: int, y: int, decay: bool, search: bool) -> int:
    return (R["OP_SWEEP"] | (int(decay) << R["CMD_DECAY_BIT"]) | (int(search) << R["CMD_SEARCH_BIT"])
            | (x << R["CMD_X_LSB"]) | (y << R["CMD_Y_LSB"]))


def mark_word(entries: list[int]) -> int:
    word = len(entries) << R["MARK_COUNT_LSB"]
    for p, idx in enumerate(entries):
        word |= idx << (p * R["MARK_ENTRY_BITS"])
    return word


async def setup(dut, seed: int = SEED, pause_share: float = 0.0) -> Harness:
    h = Harness(dut, seed, pause_share)
    await h.reset()
    await h.command(R["OP_CLEAR"])
    return h


def rand_coord(rng: random.Random) -> int:
    pick = rng.random()
    if pick < 0.05:
        return rng.choice([0, R["COORD_MAX"]])
    return rng.randrange(0, R["COORD_MAX"] + 1) if pick < 0.3 else rng.randrange(0, 64 << 8)


def rand_sample(rng: random.Random) -> int:
    pick = rng.random()
    if pick < 0.05:
        return rng.choice([0, R["SAMPLE_MAX"]])
    return rng.randrange(0, R["SAMPLE_MAX"] + 1) if pick < 0.3 else rng.randrange(0, 64)


async def random_config(h: Harness, rng: random.Random, n_active: int) -> None:
    one = R["RATE_ONE"]
    await h.write("REG_N_ACTIVE", n_active if rng.random() < 0.95 else rng.choice([0, n_active + 1, 0xFFFF]))
    await h.write("REG_RATE_WIN", rng.choice([rng.randrange(0, one + 1), 13107, one]))
    await h.write("REG_RATE_NEIGH", rng.choice([rng.randrange(0, one + 1), 3277, 0]))
    await h.write("REG_DECAY", rng.choice([rng.randrange(0, one + 1), 65208, one]))
    min_d2 = 0 if rng.random() < 0.7 else rng.randrange(0, 1 << R["DIST2_BITS"]) >> rng.randrange(0, 41)
    await h.write("REG_MIN_DIST2_LO", min_d2 & 0xFFFFFFFF)
    await h.write("REG_MIN_DIST2_HI", min_d2 >> 32)


@cocotb.test()
@cocotb.parametrize(n_active=[2, 37, N_MAX])
async def random_commands(dut, n_active: int) -> None:
    """N_COMMANDS started commands of random kinds and operands, compared after every one."""
    rng = random.Random(SEED * 7919 + n_active)
    h = await setup(dut, SEED * 7919 + n_active, PAUSE_SHARE)
    await random_config(h, rng, n_active)
    span = min(n_active + LANES, N_MAX)
    # long sweeps cost simulation time: over many slots, sweep less often
    sweep_share = 0.4 if n_active < 256 else 0.08
    while h.commands < N_COMMANDS:
        pick = rng.random()
        if pick < sweep_share:
            await h.command(sweep_word(rand_sample(rng), rand_sample(rng), rng.random() < 0.7,
                                       rng.random() < 0.8), via_ctrl=rng.random() < 0.1)
        elif pick < sweep_share + 0.3:
            err = rng.choice([0, R["ERR_MAX"], R["ERR_MAX"] - rng.randrange(0, 1 << 16),
                              rng.randrange(0, 1 << 20)])
            await h.write_node(rng.randrange(0, span), rand_coord(rng), rand_coord(rng), err,
                               rng.random() < 0.9)
        elif pick < sweep_share + 0.45:
            await h.read_node(rng.randrange(0, N_MAX))
        elif pick < sweep_share + 0.55:
            entries = [rng.randrange(0, span) for _ in range(rng.randrange(0, 4))]
            await h.write(rng.choice(["REG_MARK_MOVE", "REG_MARK_MOVE", "REG_MARK_KILL"]), mark_word(entries))
            if rng.random() < 0.1:
                await h.compare(["REG_CTRL"], "after marks")
                await h.write("REG_CTRL", 1 << R["CTRL_DROP_BIT"])
        elif pick < sweep_share + 0.58:
            await random_config(h, rng, n_active)
        elif pick < sweep_share + 0.59:
            await h.command(R["OP_CLEAR"])
        else:
            await h.command(rng.choice([0, 5, 6, 7]) | (rng.getrandbits(29) << 3))
    for idx in range(span):
        await h.read_node(idx)


@cocotb.test()
async def ties_and_limits(dut) -> None:
    """Equal distances go to the lower index; N = 2; invalid nodes never win; limits and saturation."""
    h = await setup(dut)
    one = R["RATE_ONE"]
    for name, value in [("REG_N_ACTIVE", 2), ("REG_RATE_WIN", one), ("REG_RATE_NEIGH", 0),
                        ("REG_DECAY", one), ("REG_MIN_DIST2_LO", 0), ("REG_MIN_DIST2_HI", 0)]:
        await h.write(name, value)
    # two nodes at the same distance from (10, 10): node 0 wins, node 1 is second
    await h.write_node(0, 9 << 8, 10 << 8, R["ERR_MAX"] - 5)
    await h.write_node(1, 11 << 8, 10 << 8, 0)
    await h.command(sweep_word(10, 10, False, True))
    res = await h.bus.read(R["REG_RES_WIN"])
    assert res == (1 << 31) | (1 << 16) | 0, f"tie-break {res:#x}"
    # the winner's error saturates (ERR_MAX - 5 + 256) and it jumps onto the sample (rate 1.0)
    await h.command(sweep_word(0, 0, False, False))
    await h.read_node(0)
    assert await h.bus.read(R["REG_RES_ERR"]) == R["ERR_MAX"]
    assert await h.bus.read(R["REG_RES_X"]) == 10 << 8
    # an invalid node is never found: one valid node gives no result
    await h.write_node(1, 10 << 8, 10 << 8, 0, valid=False)
    await h.command(sweep_word(10, 10, False, True))
    assert await h.bus.read(R["REG_RES_WIN"]) == 0
    # coordinates at the limits: the farthest corner's squared distance fits the width
    await h.write_node(0, R["COORD_MAX"], R["COORD_MAX"], 0)
    await h.write_node(1, 0, 0, 0)
    await h.command(sweep_word(0, R["SAMPLE_MAX"], True, True))
    await h.command(sweep_word(R["SAMPLE_MAX"], 0, True, True))
    # a sample at least MIN_DIST2 away updates, a closer one is skipped
    await h.command(sweep_word(0, 0, False, False))
    await h.write_node(0, 0, 0, 0)
    await h.write_node(1, 100 << 8, 100 << 8, 0)
    await h.write("REG_MIN_DIST2_LO", 1 << 16)
    await h.command(sweep_word(0, 0, False, True))
    assert (await h.bus.read(R["REG_RES_WIN"])) >> R["RES_SKIP_BIT"] & 1 == 1
    await h.command(sweep_word(1, 1, False, True))
    assert (await h.bus.read(R["REG_RES_WIN"])) >> R["RES_SKIP_BIT"] & 1 == 0
    # the search floors each node to 1/2**SEARCH_FRAC_BITS px: node 0, 1 + 7/256 px from (10, 10), is
    # searched at 1 px, ties node 1 at exactly 1 px and wins as the lower index (exact distances: node 1)
    await h.command(sweep_word(0, 0, False, False))  # the last winner's move done first
    await h.write("REG_MIN_DIST2_LO", 0)
    await h.write_node(0, (11 << 8) + (1 << R["SEARCH_SHIFT"]) - 1, 10 << 8, 0)
    await h.write_node(1, 9 << 8, 10 << 8, 0)
    await h.command(sweep_word(10, 10, False, True))
    res = await h.bus.read(R["REG_RES_WIN"])
    assert res == (1 << 31) | (1 << 16) | 0, f"floored tie {res:#x}"


@cocotb.test()
async def list_overflow_and_busy_writes(dut) -> None:
    """More than LIST_MAX marks, and any write while a command runs, set the sticky drop flag."""
    h = await setup(dut)
    await h.write("REG_N_ACTIVE", N_MAX)
    for _ in range(R["LIST_MAX"] // R["MARKS_PER_WORD"] + 1):
        await h.write("REG_MARK_MOVE", mark_word([1, 2, 3]))
    await h.compare(["REG_CTRL"], "overflow")
    assert (await h.bus.read(R["REG_CTRL"])) >> R["CTRL_DROP_BIT"] & 1
    await h.write("REG_CTRL", 1 << R["CTRL_DROP_BIT"])
    await h.write("REG_CMD_GO", sweep_word(0, 0, False, False))   # a long sweep over N_MAX slots
    await h.bus.write(R["REG_ARG1"], 123)                         # dropped: the model never sees it
    ctrl = await h.bus.read(R["REG_CTRL"])
    if N_MAX // LANES > 8:
        assert ctrl >> R["CTRL_DROP_BIT"] & 1 and not ctrl >> R["CTRL_IDLE_BIT"] & 1, f"ctrl {ctrl:#x}"
    await RisingEdge(dut.irq)
    await FallingEdge(dut.clk)
    await h.bus.write(R["REG_CTRL"], 1 << R["CTRL_DROP_BIT"])
    h.model.drop = False
    await h.compare(["REG_CTRL", "REG_CYCLES"], "after busy write")


@cocotb.test()
async def reset_mid_command(dut) -> None:
    """A reset during a sweep returns to idle with registers cleared; CLEAR then restores lock-step."""
    h = await setup(dut)
    await h.write("REG_N_ACTIVE", N_MAX)
    await h.write_node(3, 5 << 8, 5 << 8, 77)
    await h.bus.write(R["REG_CMD_GO"], sweep_word(1, 1, True, True))
    await ClockCycles(dut.clk, max(2, N_MAX // LANES // 2))
    await h.reset()
    assert await h.bus.read(R["REG_CTRL"]) == 1 << R["CTRL_IDLE_BIT"]
    await h.compare(["REG_CYCLES", "REG_RES_WIN", "REG_N_ACTIVE"], "after reset")
    await h.command(R["OP_CLEAR"])
    await h.write("REG_N_ACTIVE", 4)
    await h.write("REG_DECAY", R["RATE_ONE"])
    for idx in range(3):
        await h.write_node(idx, idx << 10, 0, idx)
    await h.command(sweep_word(2, 0, True, True))
    for idx in range(4):
        await h.read_node(idx)


@cocotb.test()
@cocotb.parametrize(first=["aw", "w"], gap=[1, 3])
async def split_write_is_not_lost(dut, first: str, gap: int) -> None:
    """Regression: AW accepted `gap` cycles before W (and W before AW) still writes, with one BRESP.
    The first slave lost such a write: it raised AWREADY without WVALID and never answered it."""
    h = await setup(dut)
    value = 0x5A5A0000 | gap << 4 | (first == "aw")
    await h.bus.split_write(R["REG_CMD"], value, first, gap)  # one OKAY, no second response
    assert await h.bus.read(R["REG_CMD"]) == value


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


@cocotb.test(timeout_time=1, timeout_unit="ms")  # a slave that loses a write hangs the master
async def register_traffic_under_backpressure(dut) -> None:
    """Writes and read-backs of every writable plain register with every channel stalled at random
    (AWVALID, WVALID, BREADY, ARVALID, RREADY): all values arrive, in order, and every ordering of AW
    and W occurs."""
    rng = random.Random(SEED + 101)
    h = await setup(dut, SEED + 101, 0.5)
    log = HandshakeLog(dut)
    cocotb.start_soon(log.run())
    plain = {"REG_CMD": R["WORD_MASK"], "REG_N_ACTIVE": R["N_ACTIVE_MASK"]}
    for _ in range(300):
        name = rng.choice(sorted(plain))
        value = rng.getrandbits(32)
        await h.write(name, value)
        if rng.random() < 0.5:
            got = await h.bus.read(R[name])
            assert got == value & plain[name] == h.model.read(R[name]), f"{name}: {got:#x} != {value:#x}"
    await ClockCycles(dut.clk, 2)
    assert min(log.order.values()) > 10, f"AW/W orderings seen: {log.order}"
