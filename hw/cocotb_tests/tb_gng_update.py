"""cocotb bench for gng_update, the streaming update engine: epochs of (winner, second) pairs sent by
cocotbext-axi's AxiStreamSource with random TVALID pauses, the output frame (ISO words, the edge table,
END) taken by an AxiStreamSink with random TREADY backpressure, both compared word for word with
discmahn_models.update, and the engine's working cycles and irq with it after every epoch. Random
epochs back to back (dense nodes: the degree limit; few nodes and small max_age: pruning, isolation and
reuse of isolated slots; the whole table), targeted tests for the degree limit in both rows, N = 2,
pairs with winner == second, ages saturating, a reset in mid-epoch, and the cycle count's independence
of the streams' pauses."""
from __future__ import annotations

import itertools
import logging
import os
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge
from cocotbext.axi import AxiStreamBus, AxiStreamFrame, AxiStreamSink, AxiStreamSource

from discmahn_models.adjacency import AGE_TOP
from discmahn_models.spec import SPEC
from discmahn_models.update import ISO_WORD, UpdateEngineModel, pair_word

N_MAX = int(os.environ["GNG_N_MAX"])
DEG = int(os.environ["GNG_DEG"])
N_PAIRS = int(os.environ.get("GNG_TB_PAIRS", "1200"))
TAG_MASK = 3 << SPEC["UPD_TAG_LSB"]


def _pauses(rng: random.Random, share: float):
    """An endless seeded per-cycle pause pattern: True (stall) with probability `share`."""
    return (rng.random() < share for _ in itertools.count())


class Harness:
    """The engine's own ports: clear, irq_ack, max_age and cycles driven and read directly.
    (tb_gng_update_axil's subclass goes through the AXI4-Lite register file instead.)"""

    def __init__(self, dut, seed: int, pause_share: float = 0.3):
        self.dut = dut
        self._control_init()
        for name in ("s_axis", "m_axis"):
            logging.getLogger(f"cocotb.{dut._name}.{name}").setLevel(logging.WARNING)
        # byte_size 32: one stream word per list element (the ports have no TKEEP)
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_axis"), dut.clk, dut.rst, byte_size=32)
        self.sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.clk, dut.rst, byte_size=32)
        self.rng = random.Random(seed)
        self.pauses(pause_share)
        self.model = UpdateEngineModel(N_MAX, DEG)
        self.cover = {"iso": 0, "reused": 0, "drop_a": 0, "drop_b": 0, "saturated": 0}
        self.epochs = 0

    def _control_init(self) -> None:
        self.dut.rst.value = 1
        self.dut.clear.value = 0
        self.dut.irq_ack.value = 0
        self.dut.max_age.value = 0
        Clock(self.dut.clk, 10, unit="ns").start()

    async def set_max_age(self, value: int) -> None:
        self.dut.max_age.value = value

    async def pulse_clear(self) -> None:
        await FallingEdge(self.dut.clk)
        self.dut.clear.value = 1
        await FallingEdge(self.dut.clk)
        self.dut.clear.value = 0

    async def busy(self) -> bool:
        return bool(int(self.dut.busy.value))

    async def cycles(self) -> int:
        return int(self.dut.cycles.value)

    async def irq(self) -> bool:
        return bool(int(self.dut.irq.value))

    async def ack_irq(self) -> None:
        self.dut.irq_ack.value = 1
        await FallingEdge(self.dut.clk)
        self.dut.irq_ack.value = 0

    def pauses(self, share: float) -> None:
        """Fresh seeded pause patterns on TVALID (source) and TREADY (sink); 0 switches them off."""
        for side in (self.source, self.sink):
            if share > 0:
                side.set_pause_generator(_pauses(random.Random(self.rng.getrandbits(32)), share))
            else:
                side.clear_pause_generator()
                side.pause = False

    async def reset(self) -> None:
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 3)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0
        self.sink.clear()
        self.model.reset()

    async def clear(self) -> None:
        await self.pulse_clear()
        while await self.busy():
            await FallingEdge(self.dut.clk)
        self.model.clear()
        got = await self.cycles()
        assert got == self.model.cycles, f"clear: cycles {got} != model {self.model.cycles}"

    def _cover(self, a: int, b: int, freed: set[int]) -> None:
        adj = self.model.adj
        row_a = {int(adj.nb[a, j]) for j in range(DEG) if adj.valid[a, j]}
        if b not in row_a and adj.valid[a].all():
            self.cover["drop_a"] += 1
        if b not in row_a and adj.valid[b].all():
            self.cover["drop_b"] += 1
        self.cover["reused"] += len(freed & {a, b})

    async def epoch(self, pairs: list[tuple[int, int]], max_age: int) -> list[int]:
        """One epoch through RTL and model; every output word, the cycles and irq compared."""
        self.epochs += 1
        await self.set_max_age(max_age)
        await self.source.send(AxiStreamFrame([pair_word(a, b) for a, b in pairs]))
        want: list[int] | None = None
        freed: set[int] = set()
        for k, (a, b) in enumerate(pairs):
            if a != b:
                self._cover(a, b, freed)
            before = len(self.model.out)
            want = self.model.pair(pair_word(a, b), max_age, k == len(pairs) - 1)
            new = (want if want is not None else self.model.out)[before:]
            freed |= {w & 0xFFFF for w in new if w & TAG_MASK == ISO_WORD}
        got = list((await self.sink.recv()).tdata)
        ctx = f"epoch {self.epochs} ({len(pairs)} pairs, max_age {max_age})"
        assert want is not None and len(got) == len(want), f"{ctx}: {len(got)} words, model {len(want or [])}"
        for k, (g, w) in enumerate(zip(got, want)):
            assert g == w, f"{ctx}: word {k} {g:#010x} != model {w:#010x}"
        self.cover["iso"] += sum(1 for w in want if w & TAG_MASK == ISO_WORD)
        if any(age == AGE_TOP for *_, age in self.model.edges()):
            self.cover["saturated"] += 1
        await FallingEdge(self.dut.clk)
        assert not await self.busy(), f"{ctx}: busy after END"
        cycles = await self.cycles()
        assert cycles == self.model.cycles, f"{ctx}: cycles {cycles} != model {self.model.cycles}"
        assert await self.irq(), f"{ctx}: no irq"
        await FallingEdge(self.dut.clk)
        assert await self.irq(), f"{ctx}: irq not held"
        await self.ack_irq()
        assert not await self.irq(), f"{ctx}: irq not acknowledged"
        return got


async def _start(dut, seed: int, pause_share: float = 0.3, harness: type[Harness] = Harness) -> Harness:
    h = harness(dut, seed, pause_share)
    await h.reset()
    await h.clear()
    return h


def _pairs(rng: random.Random, nodes: int, count: int, same_share: float = 0.0) -> list[tuple[int, int]]:
    out = []
    for _ in range(count):
        a = rng.randrange(nodes)
        if rng.random() < same_share:
            out.append((a, a))
            continue
        b = rng.randrange(nodes - 1)
        out.append((a, b + (b >= a)))
    return out


async def random_epochs_on(h: Harness, n_pairs: int) -> None:
    """Random epochs back to back; shared with tb_gng_update_axil."""
    rng = random.Random(5)
    # dense (the degree limit), sparse with max_age 0, 1, 2, 3 in turn (pruning, isolation, reuse: max_age
    # 0 leaves the winner one edge, so its other neighbours lose theirs), the whole table; four epochs per
    # phase, back to back without a clear
    sparse_ages = iter(range(4))
    phases = [(min(DEG + 8, N_MAX), lambda: rng.randrange(20, 256)),
              (min(6, N_MAX), lambda: next(sparse_ages)),
              (N_MAX, lambda: rng.randrange(0, 256))]
    per_epoch = max(1, n_pairs // (4 * len(phases)))
    for nodes, max_age in phases:
        for _ in range(4):
            await h.epoch(_pairs(rng, nodes, per_epoch, same_share=0.02), max_age())
    assert h.cover["drop_a"] and h.cover["drop_b"] and h.cover["iso"] and h.cover["reused"], h.cover


@cocotb.test()
async def random_epochs(dut) -> None:
    await random_epochs_on(await _start(dut, 21), N_PAIRS)


@cocotb.test()
async def degree_limit_n2_and_saturation(dut) -> None:
    h = await _start(dut, 22)
    # N = 2: one edge, refreshed from both sides; a pair with winner == second changes nothing
    await h.epoch([(0, 1), (1, 0), (1, 1), (0, 1)], 10)
    # a hub takes DEG + 3 neighbours: its row fills and gives up its oldest edge each time; then full
    # rows as the second node
    await h.epoch([(0, n) for n in range(1, DEG + 4)], AGE_TOP)
    await h.epoch([(n, 0) for n in range(DEG + 4, min(DEG + 6, N_MAX))], AGE_TOP)
    assert h.cover["drop_a"] >= 3 and h.cover["drop_b"] >= 1, h.cover
    # ages saturate at AGE_TOP and are kept under max_age = AGE_TOP; then max_age 0 isolates the rest
    await h.clear()
    await h.epoch([(0, 3)] + [(0, 1 + (k & 1)) for k in range(AGE_TOP + 20)], AGE_TOP)
    assert h.cover["saturated"]
    before = h.cover["iso"]
    await h.epoch([(0, 4)], 0)
    assert h.cover["iso"] > before
    await h.epoch([(3, 5), (1, 2)], 10)  # the isolated nodes come back


async def reset_mid_epoch_on(h: Harness) -> None:
    """A reset with pairs in flight; shared with tb_gng_update_axil."""
    dut = h.dut
    rng = random.Random(9)
    await h.epoch(_pairs(rng, min(12, N_MAX), 40), 30)
    await h.set_max_age(30)
    await h.source.send(AxiStreamFrame([pair_word(a, b) for a, b in _pairs(rng, min(12, N_MAX), 40)]))
    await ClockCycles(dut.clk, 300)  # some pairs in, one update in flight
    await h.reset()
    assert not await h.busy() and not await h.irq() and await h.cycles() == 0
    await h.clear()  # the rows are not reset: clear, then the model and the RTL agree again
    await h.epoch(_pairs(rng, min(12, N_MAX), 40), 30)
    await h.epoch(_pairs(rng, min(12, N_MAX), 40), 30)


@cocotb.test()
async def reset_mid_epoch(dut) -> None:
    await reset_mid_epoch_on(await _start(dut, 23))


@cocotb.test()
async def cycles_do_not_depend_on_pauses(dut) -> None:
    h = await _start(dut, 24, 0.0)
    pairs = _pairs(random.Random(13), min(10, N_MAX), 60)
    counts = []
    for share in (0.0, 0.7):  # the same epoch from the same state, without and with heavy pauses
        h.pauses(share)
        await h.reset()
        await h.clear()
        await h.epoch(pairs, 3)
        counts.append(await h.cycles())
    assert counts[0] == counts[1] == h.model.cycles, counts
