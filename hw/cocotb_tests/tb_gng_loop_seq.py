"""cocotb bench for gng_loop_seq: random search results (found, skipped, winner == second, dense and
sparse node sets, small and large max_age) go through the RTL and discmahn_models.loop_seq; every
command's mark words (kind, word, in order, as they appear on the kernel's mark port), `updated`, and
cycle count (counted on the clock and read from `cycles`) are compared, and every row read back after
each phase; targeted tests for N = 2, a hub over the degree limit (b's dropped neighbour killed), and a
reset in the middle of a sample."""
from __future__ import annotations

import os
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge

from discmahn_models.loop_seq import CLEAR, READ, SPLIT, UPDATE, LoopSequencerModel, result_word
from discmahn_models.spec import SPEC

N_MAX = int(os.environ["GNG_N_MAX"])
DEG = int(os.environ["GNG_DEG"])
N_OPS = int(os.environ.get("GNG_TB_COMMANDS", "2000"))
IW = (N_MAX - 1).bit_length()
AW = SPEC["AGE_BITS"]


def _fields(value: int, width: int, count: int) -> list[int]:
    return [(value >> (k * width)) & ((1 << width) - 1) for k in range(count)]


class Harness:
    def __init__(self, dut):
        self.dut = dut
        self.model = LoopSequencerModel(N_MAX, DEG)
        self.count = 0
        self.marks: list[tuple[bool, int]] = []
        self.cover = {"moves": 0, "kills": 0, "skips": 0, "words3": 0, "splits": 0}

    async def watch_marks(self) -> None:
        """Every word on the mark port, as the kernel would take it at the clock edge."""
        dut = self.dut
        while True:
            await RisingEdge(dut.clk)
            if int(dut.mark_push.value):
                self.marks.append((bool(int(dut.mark_kill.value)), int(dut.mark_word.value)))

    async def reset(self) -> None:
        dut = self.dut
        dut.rst.value = 1
        dut.start.value = 0
        dut.rd_start.value = 0  # gng_loop_core's write-back READs: not driven here
        dut.op.value = 0
        dut.result.value = 0
        dut.node_a.value = 0
        dut.node_b.value = 0
        dut.node_c.value = 0
        dut.max_age.value = 0
        await ClockCycles(dut.clk, 3)
        await FallingEdge(dut.clk)
        dut.rst.value = 0
        self.model.reset()
        self.marks = []

    async def command(self, op: int, result: int = 0, node_a: int = 0, max_age: int = 0, node_b: int = 0,
                      node_c: int = 0) -> None:
        dut = self.dut
        self.marks = []
        dut.op.value = op
        dut.result.value = result
        dut.node_a.value = node_a
        dut.node_b.value = node_b
        dut.node_c.value = node_c
        dut.max_age.value = max_age
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        measured = 1
        while not int(dut.done.value):
            await FallingEdge(dut.clk)
            measured += 1
            assert measured < 4 * N_MAX + 64, "no done"
        want = self.model.command(op, result, node_a, max_age, node_b, node_c)
        self.count += 1
        ctx = f"command {self.count} op {op} result {result:#010x} node {node_a} max_age {max_age}"
        assert measured == want == int(dut.cycles.value), \
            f"{ctx}: start to done {measured}, cycles {int(dut.cycles.value)}, model {want}"
        assert self.marks == self.model.marks, f"{ctx}: marks {self.marks} != {self.model.marks}"
        if op == UPDATE:
            assert bool(int(dut.updated.value)) == self.model.updated, f"{ctx}: updated"
            self.cover["skips"] += not self.model.updated
            self.cover["moves"] += sum(not k for k, _ in self.marks)
            self.cover["kills"] += sum(k for k, _ in self.marks)
            self.cover["words3"] += sum(w >> SPEC["MARK_COUNT_LSB"] == 3 for _, w in self.marks)
        if op == READ:
            v, n, g = self.model.adj.res
            got_v = _fields(int(dut.res_valid.value), 1, DEG)
            assert got_v == list(v), f"{ctx}: valid {got_v} != {list(v)}"
            got_n = _fields(int(dut.res_nb.value), IW, DEG)
            got_g = _fields(int(dut.res_age.value), AW, DEG)
            for j in range(DEG):
                if v[j]:
                    assert (got_n[j], got_g[j]) == (n[j], g[j]), f"{ctx}: entry {j}"

    async def check_rows(self, rows) -> None:
        self.model.adj.edges()  # both copies of every edge agree in the model
        for r in rows:
            await self.command(READ, node_a=r)


async def _start(dut) -> Harness:
    Clock(dut.clk, 10, unit="ns").start()
    h = Harness(dut)
    await h.reset()
    cocotb.start_soon(h.watch_marks())  # after reset: the port is X before it
    await h.command(CLEAR)
    return h


def _result(rng: random.Random, nodes: int) -> int:
    a = rng.randrange(nodes)
    b = rng.randrange(nodes - 1)
    b += b >= a
    r = rng.random()
    if r < 0.03:
        return result_word(a, a)                       # winner == second: no update
    if r < 0.06:
        return result_word(a, b, found=False)          # fewer than two valid nodes
    if r < 0.10:
        return result_word(a, b, skipped=True)         # closer than min_distance
    return result_word(a, b)


@cocotb.test()
async def random_samples(dut) -> None:
    h = await _start(dut)
    rng = random.Random(23)
    phases = [(min(DEG + 8, N_MAX), lambda: rng.randrange(20, 256)),   # dense: full rows, 3-mark words
              (min(6, N_MAX), lambda: rng.randrange(0, 4)),             # small max_age: kills
              (N_MAX, lambda: rng.randrange(0, 256))]                   # the whole table
    for nodes, max_age in phases:
        for _ in range(N_OPS // len(phases)):
            r = rng.random()
            edges = sorted(h.model.adj.edges())
            free = [n for n in range(N_MAX) if not h.model.adj.valid[n].any()]
            if r < 0.92:
                await h.command(UPDATE, _result(rng, nodes), max_age=max_age())
            elif r < 0.95 and edges and free:  # an insertion's edge split, towards a node without edges
                a, b, _ = rng.choice(edges)
                await h.command(SPLIT, node_a=a, node_b=b, node_c=rng.choice(free))
                h.cover["splits"] += 1
            else:
                await h.command(rng.choice([0, READ]), node_a=rng.randrange(nodes))
        await h.check_rows(range(min(nodes, N_MAX)))
    assert all(h.cover.values()), h.cover


@cocotb.test()
async def two_nodes_and_hub(dut) -> None:
    h = await _start(dut)
    # N = 2: the same pair again and again, winner and second swapped: one move each time, no kill
    for k in range(6):
        await h.command(UPDATE, result_word(k & 1, 1 - (k & 1)), max_age=3)
        assert h.model.marks == [(False, (1 << SPEC["MARK_COUNT_LSB"]) | (1 - (k & 1)))]
    # a hub: node 0 with DEG neighbours (three words of moves), then b = 0's full row drops its oldest
    # edge for a new node, whose row (only 0) is left, and the dropped neighbour is killed
    await h.command(CLEAR)
    for n in range(1, DEG + 1):
        await h.command(UPDATE, result_word(0, n), max_age=255)
    assert len(h.marks) == -(-DEG // SPEC["MARKS_PER_WORD"])
    await h.command(UPDATE, result_word(DEG + 1, 0), max_age=255)
    assert h.marks[-1][0], h.marks   # the dropped neighbour (node 1, only linked to 0) is a kill
    await h.check_rows(range(DEG + 2))


@cocotb.test()
async def reset_mid_sample(dut) -> None:
    h = await _start(dut)
    for n in range(1, 5):
        await h.command(UPDATE, result_word(0, n), max_age=50)
    dut.op.value = UPDATE
    dut.result.value = result_word(0, 7)
    dut.start.value = 1
    await FallingEdge(dut.clk)
    dut.start.value = 0
    await ClockCycles(dut.clk, 7)
    await FallingEdge(dut.clk)
    await h.reset()
    assert not int(dut.busy.value)
    await h.command(CLEAR)   # the rows are not reset: clear, then the model and the RTL agree again
    for n in range(1, 6):
        await h.command(UPDATE, result_word(n, 0), max_age=50)
    await h.check_rows(range(8))
