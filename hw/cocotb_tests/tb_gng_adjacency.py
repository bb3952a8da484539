"""cocotb bench for gng_adjacency: random UPDATE / READ / NOP commands compared with the Numba model
(row a, the isolated nodes, the cycle count from start to done and the cycles output) in dense, sparse
and wide node sets, then every row read back; targeted tests for the degree limit in both rows, age
saturation, max_age 0, an isolated node's slot reused, and a reset in the middle of an update."""
from __future__ import annotations

import os
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge

from discmahn_models.adjacency import AGE_TOP, AdjacencyModel
from discmahn_models.spec import SPEC

N_MAX = int(os.environ["GNG_N_MAX"])
DEG = int(os.environ["GNG_DEG"])
N_OPS = int(os.environ.get("GNG_TB_COMMANDS", "2000"))
IW = (N_MAX - 1).bit_length()
AW = SPEC["AGE_BITS"]
UPD, READ, CLEAR, SPLIT = SPEC["ADJ_OP_UPDATE"], SPEC["ADJ_OP_READ"], SPEC["ADJ_OP_CLEAR"], SPEC["ADJ_OP_SPLIT"]


def _fields(value: int, width: int, count: int) -> list[int]:
    return [(value >> (k * width)) & ((1 << width) - 1) for k in range(count)]


class Harness:
    def __init__(self, dut):
        self.dut = dut
        self.model = AdjacencyModel(N_MAX, DEG)
        self.count = 0
        self.cover = {"drop_a": 0, "drop_b": 0, "iso": 0, "saturated": 0, "split": 0}
        self.update_cycles: set[int] = set()  # the UPDATE lengths seen (they follow the rows' entries)

    async def reset(self) -> None:
        self.dut.rst.value = 1
        self.dut.start.value = 0
        self.dut.op.value = 0
        self.dut.node_a.value = 0
        self.dut.node_b.value = 0
        self.dut.node_c.value = 0
        self.dut.max_age.value = 0
        await ClockCycles(self.dut.clk, 3)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0
        self.model.reset()

    def _cover(self, a: int, b: int) -> None:
        m = self.model
        row_a = {int(m.nb[a, j]) for j in range(DEG) if m.valid[a, j]}
        if b not in row_a and m.valid[a].all():
            self.cover["drop_a"] += 1
        if b not in row_a and m.valid[b].all():
            self.cover["drop_b"] += 1

    async def command(self, op: int, a: int = 0, b: int = 0, max_age: int = 0, c: int = 0) -> None:
        dut = self.dut
        if op == UPD:
            self._cover(a, b)
        self.cover["split"] += op == SPLIT
        dut.op.value = op
        dut.node_a.value = a
        dut.node_b.value = b
        dut.node_c.value = c
        dut.max_age.value = max_age
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        measured = 1
        while not int(dut.done.value):
            await FallingEdge(dut.clk)
            measured += 1
            assert measured < 4 * N_MAX + 64, "no done"
        want = self.model.execute(op, a, b, max_age, c)
        self.count += 1
        ctx = f"command {self.count} op {op} a {a} b {b} c {c} max_age {max_age}"
        # measured: clock edges from the one that takes start to the one that raises done
        assert measured == want == int(dut.cycles.value), \
            f"{ctx}: start to done {measured}, cycles {int(dut.cycles.value)}, model {want}"
        if op == UPD:
            self.update_cycles.add(measured)
        if op in (UPD, READ):
            v, n, g = self.model.res
            got_v = _fields(int(dut.res_valid.value), 1, DEG)
            assert got_v == list(v), f"{ctx}: valid {got_v} != {list(v)}"
            got_n = _fields(int(dut.res_nb.value), IW, DEG)
            got_g = _fields(int(dut.res_age.value), AW, DEG)
            for j in range(DEG):
                if v[j]:
                    assert (got_n[j], got_g[j]) == (n[j], g[j]), f"{ctx}: entry {j} {got_n[j], got_g[j]} != {n[j], g[j]}"
            if max(g) == AGE_TOP:
                self.cover["saturated"] += 1
        if op == UPD:
            iso = _fields(int(dut.res_iso.value), 1, DEG + 2)
            assert iso == list(self.model.iso), f"{ctx}: isolated {iso} != {list(self.model.iso)}"
            nodes = _fields(int(dut.res_iso_node.value), IW, DEG + 2)
            for t in range(DEG + 2):
                if iso[t]:
                    assert nodes[t] == self.model.iso_node[t], f"{ctx}: isolated node {nodes[t]}"
            self.cover["iso"] += int(sum(iso))

    async def check_rows(self, rows) -> None:
        self.model.edges()  # both copies of every edge agree in the model
        for r in rows:
            await self.command(READ, r)


async def _start(dut) -> Harness:
    Clock(dut.clk, 10, unit="ns").start()
    h = Harness(dut)
    await h.reset()
    await h.command(CLEAR)
    return h


async def _random_split(h: Harness, rng: random.Random) -> None:
    """SPLIT of a random edge towards a random node without edges (the insertion's use), if both exist."""
    edges = sorted(h.model.edges())
    free = [n for n in range(N_MAX) if not h.model.valid[n].any()]
    if edges and free:
        a, b, _ = rng.choice(edges)
        if rng.random() < 0.5:
            a, b = b, a
        await h.command(SPLIT, a, b, c=rng.choice(free))


def _pair(rng: random.Random, nodes: int) -> tuple[int, int]:
    a = rng.randrange(nodes)
    b = rng.randrange(nodes - 1)
    return a, b + (b >= a)


@cocotb.test()
async def random_commands(dut) -> None:
    h = await _start(dut)
    rng = random.Random(11)
    phases = [(min(DEG + 8, N_MAX), lambda: rng.randrange(20, 256)),   # dense: the degree limit
              (min(6, N_MAX), lambda: rng.randrange(0, 4)),             # small max_age: pruning, isolation
              (N_MAX, lambda: rng.randrange(0, 256))]                   # the whole table
    for nodes, max_age in phases:
        for _ in range(N_OPS // len(phases)):
            r = rng.random()
            if r < 0.8:
                a, b = _pair(rng, nodes)
                await h.command(UPD, a, b, max_age())
            elif r < 0.88:
                await h.command(READ, rng.randrange(nodes))
            elif r < 0.95:
                await _random_split(h, rng)
            else:
                await h.command(0, rng.randrange(nodes), rng.randrange(nodes))
        await h.check_rows(range(min(nodes, N_MAX)))
    assert h.cover["drop_a"] and h.cover["drop_b"] and h.cover["iso"] and h.cover["split"], h.cover
    # the shortest update (one task: a's row holds just b, or is empty) and the longest (a's row full
    # without b, b's full: DEG + 1 tasks and the last)
    shortest = SPEC["ADJ_TASK_CYCLES"] + SPEC["ADJ_UPDATE_OVERHEAD"]
    longest = SPEC["ADJ_TASK_CYCLES"] * (DEG + 1) + SPEC["ADJ_UPDATE_OVERHEAD"] + SPEC["ADJ_DROP_CYCLES"]
    assert {shortest, longest} <= h.update_cycles, sorted(h.update_cycles)


@cocotb.test()
async def degree_limit_saturation_and_reuse(dut) -> None:
    h = await _start(dut)
    # node 0 takes DEG + 3 neighbours in turn: its row fills, then gives up its oldest edge each time
    for n in range(1, DEG + 4):
        await h.command(UPD, 0, n, AGE_TOP)
    assert h.cover["drop_a"] >= 3
    # a hub's row full from the other side: b's row drops its oldest edge for (a, b)
    for n in range(DEG + 4, DEG + 6):
        await h.command(UPD, n, 0, AGE_TOP)
    assert h.cover["drop_b"] >= 2
    # a split at the full hub: its entry of the old neighbour now names the new node, degree unchanged
    hub_edge = min(e for e in h.model.edges() if e[0] == 0)
    await h.command(SPLIT, 0, hub_edge[1], c=DEG + 6)
    assert h.model.valid[0].all() and (0, DEG + 6, 0) in h.model.edges()
    await h.check_rows(range(min(DEG + 7, N_MAX)))
    # ages saturate at AGE_TOP and are kept at max_age = AGE_TOP
    await h.command(CLEAR)
    await h.command(UPD, 0, 3, AGE_TOP)
    for k in range(AGE_TOP + 20):  # (0, 3) ages on (DEG 2: one other neighbour, so nothing drops it)
        await h.command(UPD, 0, 1 + (k & 1) * (DEG > 2), AGE_TOP)
    assert h.cover["saturated"]
    # max_age 0 prunes every other edge of the winner; the lost neighbours are isolated, then reused
    before = h.cover["iso"]
    await h.command(UPD, 0, 4, 0)
    assert h.cover["iso"] > before
    await h.command(UPD, 3, 5, 10)
    # the refreshed (a, b) ends at age 1 (cpu GNG order: set to 0, then aged), its other edges one older
    await h.command(UPD, 3, 5, 10)
    assert (3, 5, 1) in h.model.edges(), h.model.edges()
    # max_age 0 with a new (a, b): nothing is linked, and b, without edges, is isolated (task DEG)
    await h.command(UPD, 6, 7, 0)
    assert list(h.model.iso_node[DEG:DEG + 1]) == [7] and h.model.iso[DEG], list(h.model.iso)
    await h.check_rows(range(min(8, N_MAX)))


@cocotb.test()
async def reset_mid_update(dut) -> None:
    h = await _start(dut)
    for n in range(1, 5):
        await h.command(UPD, 0, n, 50)
    dut.op.value = UPD
    dut.node_a.value = 0
    dut.node_b.value = 7
    dut.start.value = 1
    await FallingEdge(dut.clk)
    dut.start.value = 0
    await ClockCycles(dut.clk, 5)
    await FallingEdge(dut.clk)
    await h.reset()
    assert not int(dut.busy.value)
    await h.command(CLEAR)   # the rows are not reset: clear, then the model and the RTL agree again
    for n in range(1, 6):
        await h.command(UPD, n, 0, 50)
    await h.check_rows(range(8))
