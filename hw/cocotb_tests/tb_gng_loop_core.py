"""cocotb bench for gng_loop_core, the sample loop in fabric (fixed node count): epochs of samples sent by
cocotbext-axi's AxiStreamSource with random TVALID pauses, the node and edge tables taken by an
AxiStreamSink with random TREADY backpressure; the same samples through discmahn_models.loop: every
output word, the per-sample search result (winner, second, skipped, found) and the per-sample working
cycles (differences of `cycles` between consecutive results), the epoch's cycles and irq compared.
Random epochs back to back without reloading, N = 2, ties (nodes on the same spot), a reset in
mid-epoch (then both memories cleared and reloaded, and model and RTL agree again), and searches
replayed after an early start (a node killed by the last update won): the per-sample replays compared.
The errors' lazy gain at its boundaries: decay 1.0 (no renormalisation), decay just above 0.5 (a shift
almost every sample, pending adds applied on the very sweep that shifts, errors near saturation).
The fix-up unit: a hub with DEG_MAX neighbours, four moved nodes in one row (lanes 0 and L - 1 among
them), DEG_MAX + 1 nodes moved a sweep, moved nodes as the next winner and second, the unit setting the
sweep's length (the model's coverage counters required). The early start with its sample there (with the
result strobe) and without it (S_EARLY), under a source stalling 97 % of the cycles (both required)."""
from __future__ import annotations

import itertools
import logging
import math
import os
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, RisingEdge
from cocotbext.axi import AxiStreamBus, AxiStreamFrame, AxiStreamSink, AxiStreamSource

from discmahn_models.loop import LoopModel, sample_word
from discmahn_models.spec import SPEC

LANES = int(os.environ["GNG_LANES"])
N_MAX = int(os.environ["GNG_N_MAX"])
DEG = int(os.environ["GNG_DEG"])
N_SAMPLES = int(os.environ.get("GNG_TB_SAMPLES", "300"))
FRAC = SPEC["COORD_FRAC_BITS"]
OP = SPEC["CMD_OP_LSB"]
ONE = SPEC["GAIN_ONE"]


def _pauses(rng: random.Random, share: float):
    """An endless seeded per-cycle pause pattern: True (stall) with probability `share`."""
    return (rng.random() < share for _ in itertools.count())


class Harness:
    """The core's own ports: parameters, host commands, irq_ack and cycles driven and read directly.
    (tb_gng_loop's subclass goes through the AXI4-Lite register file instead.)"""

    def __init__(self, dut, seed: int, pause_share: float = 0.3):
        self.dut = dut
        self._control_init()
        for name in ("s_axis", "m_axis"):
            logging.getLogger(f"cocotb.{dut._name}.{name}").setLevel(logging.WARNING)
        self.source = AxiStreamSource(AxiStreamBus.from_prefix(dut, "s_axis"), dut.clk, dut.rst, byte_size=32)
        self.sink = AxiStreamSink(AxiStreamBus.from_prefix(dut, "m_axis"), dut.clk, dut.rst, byte_size=32)
        self.rng = random.Random(seed)
        for side in (self.source, self.sink):
            if pause_share > 0:
                side.set_pause_generator(_pauses(random.Random(self.rng.getrandbits(32)), pause_share))
        self.model = LoopModel(LANES, N_MAX, DEG)
        self.trace: list[tuple[int, int]] = []
        self.ins: list[int] = []  # the slots the RTL inserted (trace_ins)
        self.marks: list[tuple[bool, int]] = []  # the sequencer's (kill, word) pushes: moved and killed nodes
        self.replays: list[bool] = []  # per search result taken: a replay ran since the last one
        self.replay_seen = False  # a replay started since the last result (a reset forgets it)
        # early starts: with the result's release (the kernel's auto start), with the result strobe (the
        # sample came a cycle late, or H >= 2), waited for in S_EARLY (not there) or uncounted at the strobe
        self.early_cover = {"auto": 0, "go": 0, "wait": 0}
        self.pre_cancels = 0  # the kernel's row 0 read a cycle before a release that became a replay
        self.epochs = 0
        self.cover = {"updates": 0, "dead": 0, "skips": 0}
        # the write-back's output word held (TREADY low) while a slot's kernel READ or a row's adjacency
        # READ runs (the pipelined write-back's count must not see it)
        self.wb_stalls = {"slot_read": 0, "row_read": 0}
        self.cfg: dict[str, int] = {}

    def _control_init(self) -> None:
        dut = self.dut
        dut.rst.value = 1
        for name in ("host_start", "host_clear_edges", "irq_ack", "host_cmd", "host_arg0", "host_arg1",
                     "host_arg2", "host_arg3"):
            getattr(dut, name).value = 0
        self.cycles_signal = dut.cycles
        self.ins_signals = (dut.trace_ins, dut.trace_ins_slot)
        self.mark_signals = (dut.u_seq.mark_push, dut.u_seq.mark_kill, dut.u_seq.mark_word)
        self.replay_signal = dut.u_kernel.replay
        self.cancel_signal = dut.u_kernel.pre_cancel
        self.early_signals = (dut.early_go, dut.early_wait, dut.k_auto)
        self.wb_signals = (dut.held, dut.kbusy, dut.u_seq.u_adj.busy)
        Clock(dut.clk, 10, unit="ns").start()

    async def set_params(self, cfg: dict[str, int]) -> None:
        for name, value in cfg.items():
            getattr(self.dut, name).value = value

    async def issue(self, cmd: int, args: tuple[int, int, int, int]) -> None:
        dut = self.dut
        dut.host_cmd.value = cmd
        for k, a in enumerate(args):
            getattr(dut, f"host_arg{k}").value = a
        dut.host_start.value = 1
        await FallingEdge(dut.clk)
        dut.host_start.value = 0

    async def pulse_clear_edges(self) -> None:
        self.dut.host_clear_edges.value = 1
        await FallingEdge(self.dut.clk)
        self.dut.host_clear_edges.value = 0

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

    async def watch(self) -> None:
        """Every search result the sequencer takes, with the cycle counter at that edge, and whether a
        replay pass started since the last one."""
        dut = self.dut
        was = False
        while True:
            await RisingEdge(dut.clk)
            now = bool(int(self.replay_signal.value))
            self.replay_seen, was = self.replay_seen or (now and not was), now
            if int(dut.trace_valid.value):
                self.trace.append((int(dut.trace_result.value), int(self.cycles_signal.value)))
                self.replays.append(self.replay_seen)
                self.replay_seen = False
            if int(self.ins_signals[0].value):
                self.ins.append(int(self.ins_signals[1].value))
            self.early_cover["go"] += int(self.early_signals[0].value)
            self.early_cover["wait"] += int(self.early_signals[1].value)
            self.early_cover["auto"] += int(self.early_signals[2].value)
            self.pre_cancels += int(self.cancel_signal.value)
            held, kbusy, abusy = self.wb_signals
            if int(held.value):
                self.wb_stalls["slot_read"] += int(kbusy.value)
                self.wb_stalls["row_read"] += int(abusy.value)
            push, kill, word = self.mark_signals
            if int(push.value):
                self.marks.append((bool(int(kill.value)), int(word.value)))

    async def configure(self, n_active: int, max_age: int, lam: int = 0, max_nodes: int = 0,
                        split: int = 0) -> None:
        cfg = {"n_active": n_active, "rate_win": self.rng.randrange(0, 1 << 16),
               "rate_neigh": self.rng.randrange(0, 1 << 13),
               # 1 / decay: near the paper's 1 / 0.995, or anywhere in [1, 2) (decay 1.0 .. just above 0.5)
               "inv_decay": self.rng.choice([self.rng.randrange(ONE, ONE + ONE // 64),
                                             self.rng.randrange(ONE, SPEC["INV_DECAY_MAX"] + 1)]),
               "min_dist2": self.rng.choice([0, 9 << 16]), "max_age": max_age, "lam": lam,
               "max_nodes": max_nodes, "split": split}
        await self.set_params(cfg)
        self.cfg = cfg

    async def reset(self) -> None:
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 3)
        await FallingEdge(self.dut.clk)
        self.dut.rst.value = 0
        self.sink.clear()
        self.model.reset()
        self.trace = []
        self.replays = []
        self.replay_seen = False

    async def _idle(self) -> None:
        await FallingEdge(self.dut.clk)
        while await self.busy():
            await FallingEdge(self.dut.clk)

    async def host(self, op: int, args: tuple[int, int, int, int] = (0, 0, 0, 0)) -> None:
        await self.issue(op << OP, args)
        await self._idle()
        self.model.host(op << OP, args, self.cfg)
        got = await self.cycles()
        assert got == self.model.cycles, f"host op {op} args {args}: cycles {got} != model {self.model.cycles}"

    async def clear_edges(self) -> None:
        await self.pulse_clear_edges()
        await self._idle()
        self.model.clear_edges()
        assert await self.cycles() == self.model.cycles, "clear edges: cycles"

    async def load(self, nodes: list[tuple[int, int]], errors: list[int] | None = None) -> None:
        """Clear both memories, write the nodes (integer pixels) with their errors (Q24.8; default 0)."""
        await self.host(SPEC["OP_CLEAR"])
        await self.clear_edges()
        for slot, (x, y) in enumerate(nodes):
            err = errors[slot] if errors else 0
            await self.host(SPEC["OP_WRITE"], (slot | (1 << SPEC["ARG0_VALID_BIT"]), x << FRAC, y << FRAC, err))

    async def epoch(self, samples: list[tuple[int, int]]) -> None:
        self.epochs += 1
        ctx = f"epoch {self.epochs} ({len(samples)} samples)"
        words = [sample_word(x, y) for x, y in samples]
        first = len(self.model.trace)
        ins_first = len(self.ins)
        marks_first, want_marks_first = len(self.marks), len(self.model.marks)
        await self.source.send(AxiStreamFrame(words))
        want = None
        for k, w in enumerate(words):
            want = self.model.sample(w, k == len(words) - 1, self.cfg)
        got = list((await self.sink.recv()).tdata)
        assert want is not None and len(got) == len(want), f"{ctx}: {len(got)} words, model {len(want or [])}"
        for k, (g, w) in enumerate(zip(got, want)):
            assert g == w, f"{ctx}: word {k} {g:#010x} != model {w:#010x}"
        await self._idle()
        results = [r for r, _ in self.trace[first:]]
        assert results == self.model.trace[first:], f"{ctx}: search results differ"
        assert self.replays[first:] == self.model.replays[first:], f"{ctx}: replayed searches differ"
        stamps = [c for _, c in self.trace[first:]]
        want_stamps = self.model.stamps[first:]
        for k in range(1, len(stamps)):
            assert stamps[k] - stamps[k - 1] == want_stamps[k] - want_stamps[k - 1], f"{ctx}: sample {k - 1} cycles"
        assert await self.cycles() == self.model.cycles, f"{ctx}: cycles"
        assert self.marks[marks_first:] == self.model.marks[want_marks_first:], f"{ctx}: moved / killed nodes differ"
        want_ins = [slot for slot in self.model.inserted[first:] if slot >= 0]
        assert self.ins[ins_first:] == want_ins, f"{ctx}: inserted {self.ins[ins_first:]} != model {want_ins}"
        if len(stamps) > 1:  # the figure docs/accelerator.md quotes: measured on the RTL's counter
            self.dut._log.info(f"{ctx}: {(stamps[-1] - stamps[0]) / (len(stamps) - 1):.1f} working cycles a sample "
                               f"(L = {LANES}, n_active = {self.cfg['n_active']})")
        assert await self.irq(), f"{ctx}: no irq"
        await FallingEdge(self.dut.clk)
        assert await self.irq(), f"{ctx}: irq not held"
        await self.ack_irq()
        await FallingEdge(self.dut.clk)
        assert not await self.irq(), f"{ctx}: irq not acknowledged"
        self.cover["updates"] += sum(1 for r in results if r >> SPEC["RES_FOUND_BIT"] & 1
                                     and not r >> SPEC["RES_SKIP_BIT"] & 1)
        self.cover["skips"] += sum(1 for r in results if r >> SPEC["RES_SKIP_BIT"] & 1)
        self.cover["dead"] += sum(1 for k in range(0, 3 * self.cfg["n_active"], 3) if not want[k] >> 31)


async def _start(dut, seed: int, pause_share: float = 0.3, harness: type[Harness] = Harness) -> Harness:
    h = harness(dut, seed, pause_share)
    await h.reset()
    cocotb.start_soon(h.watch())
    return h


def _samples(rng: random.Random, count: int, span: int) -> list[tuple[int, int]]:
    return [(rng.randrange(span), rng.randrange(span)) for _ in range(count)]


async def random_epochs_on(h: Harness) -> None:
    """Random epochs back to back; shared with tb_gng_loop."""
    rng = random.Random(4)
    n = min(12, N_MAX)
    await h.configure(n, 4)
    await h.load(_samples(rng, n, 64))
    per = max(N_SAMPLES // 4, 1)
    row0 = dict(h.model.kernel.row0_cover)
    for max_age in (4, 0, 20, 1):  # epochs back to back, the graph kept; small ages kill nodes
        h.cfg["max_age"] = max_age
        await h.set_params({"max_age": max_age})
        await h.epoch(_samples(rng, per, 64))
    assert all(h.cover.values()), h.cover
    # auto starts reading row 0 early: from three rows on a cycle before the release (pre_go), with the
    # pending winner there unmasked and that winner stale in the lanes' pair (replayed); with two rows
    # in the release's cycle (row0_go), with the pending winner and an applied add in row 0
    got = {k: v - row0[k] for k, v in h.model.kernel.row0_cover.items()}
    h.dut._log.info(f"row 0 read early: {got}")
    want = ("pre", "pre_winner", "pre_stale") if h.model.kernel.sweep_rows(n) >= 3 else ("row0", "row0_winner", "row0_add")
    assert all(got[k] for k in want), got
    assert all(h.wb_stalls.values()), h.wb_stalls  # words held with READs in flight, in both loops


async def insertion_epochs_on(h: Harness) -> None:
    """Insertion every lam updates: epochs back to back without a reload, the node count growing to the
    max_nodes cap while small max_age values kill nodes whose slots the next insertions reuse; then a
    largest-error node without neighbours (max_age 0 removes every edge of the winner). Shared with
    tb_gng_loop."""
    rng = random.Random(8)
    cap = min(14, N_MAX)
    await h.configure(4, 20, lam=3, max_nodes=cap, split=rng.randrange(1 << 15, (1 << 16) + 1))
    await h.load(_samples(rng, 4, 64))
    per = max(N_SAMPLES // 5, 1)
    for max_age, lam in ((20, 3), (2, 2), (30, 4), (1, 1), (8, 2)):
        h.cfg.update(max_age=max_age, lam=lam)
        await h.set_params({"max_age": max_age, "lam": lam})
        await h.epoch(_samples(rng, per, 64))
    # top without a neighbour: a fresh graph without edges under max_age 0
    await h.configure(5, 0, lam=1, max_nodes=cap, split=1 << 15)
    await h.load(_samples(rng, 5, 64))
    await h.epoch(_samples(rng, 12, 64))
    out = h.model.outcomes
    assert out["new"] and out["reuse"] and out["cap"] and out["lonely"], out


async def corners_on(h: Harness) -> None:
    """N = 2, ties, a reset in mid-epoch; shared with tb_gng_loop."""
    dut = h.dut
    rng = random.Random(6)
    # N = 2
    await h.configure(2, 10)
    await h.load([(10, 10), (50, 50)])
    await h.epoch(_samples(rng, 20, 64))
    # ties: four nodes on two spots, samples on the spots and halfway between
    await h.configure(4, 10)
    await h.load([(20, 20), (20, 20), (40, 40), (40, 40)])
    await h.epoch([(20, 20), (40, 40), (30, 30), (20, 20), (30, 30), (40, 40)] * 3)
    # a reset in mid-epoch: rows and nodes are block RAM, so clear and reload; then both agree again
    await h.source.send(AxiStreamFrame([sample_word(x, y) for x, y in _samples(rng, 10, 64)]))
    await ClockCycles(dut.clk, 150)
    await FallingEdge(dut.clk)
    h.source.clear()
    await h.reset()
    assert not await h.busy()
    await h.configure(6, 3)
    await h.load(_samples(rng, 6, 64))
    await h.epoch(_samples(rng, 30, 64))
    await h.epoch(_samples(rng, 30, 64))


async def replays_on(h: Harness) -> None:
    """Searches replayed: groups of three nodes A (x, 10), B (x + 10, 10), C (x, 2) under max_age 1;
    a sample between A and B links them, one between A and C links those and removes (A, B), so B,
    left without edges, is killed late (the sweep of the next sample already runs); the next sample on
    B finds B as its winner in the first pass, and the search is replayed without it. Shared with
    tb_gng_loop."""
    rng = random.Random(10)
    groups = [10 + 50 * g for g in range(min(4, N_MAX // 4))]
    nodes = [p for x in groups for p in ((x, 10), (x + 10, 10), (x, 2))]
    await h.configure(len(nodes), 1)
    h.cfg.update(rate_win=1 << 12, rate_neigh=1 << 10, min_dist2=0)
    await h.set_params({"rate_win": 1 << 12, "rate_neigh": 1 << 10, "min_dist2": 0})
    await h.load(nodes)
    first = len(h.model.replays)
    await h.epoch([p for x in groups for p in ((x + 4, 10), (x, 7), (x + 10, 10))] + _samples(rng, 10, 200))
    assert sum(h.model.replays[first:]) >= len(groups), h.model.replays[first:]


async def fixup_on(h: Harness) -> None:
    """The fix-up unit (the nodes a sweep moves, one a cycle through the coordinates' second port): a hub
    in row 1 with DEG_MAX neighbours around it, three of them in its own row (lanes 0, 2 and L - 1), the
    others in the rows before and after; samples between the hub and each neighbour make the edges, then
    samples at the hub and at its neighbours: every sweep moves the hub (the pending winner) and its row
    (DEG_MAX + 1 nodes, the unit's bound, four of them in one row), and the next winner and second are
    nodes the sweep moves. The unit sets the sweep's length (L = 4: a few rows); releases that a stale late
    move turns into a replay after the next row 0 was read (pre_go, dropped). Shared with tb_gng_loop."""
    rng = random.Random(18)
    hub = LANES + 1
    ring = [k for k in range(3 * LANES) if k != hub][:DEG]
    n = max(ring) + 4  # three far nodes besides, never moved
    assert LANES >= 4 and n <= N_MAX, (LANES, N_MAX)
    nodes = [(200, 200)] * n
    nodes[hub] = (100, 100)
    for k, slot in enumerate(ring):
        t = 2 * math.pi * k / len(ring)
        nodes[slot] = (100 + round(20 * math.cos(t)), 100 + round(20 * math.sin(t)))
    for j, slot in enumerate(range(max(ring) + 1, n)):
        nodes[slot] = (200 + 20 * j, 10)
    await h.configure(n, 60)
    h.cfg.update(rate_win=1 << 10, rate_neigh=1 << 8, min_dist2=0)
    await h.set_params({"rate_win": 1 << 10, "rate_neigh": 1 << 8, "min_dist2": 0})
    await h.load(nodes)
    cover, cancels = dict(h.model.kernel.fixup_cover), h.pre_cancels
    edges = [(round(100 + 0.4 * (nodes[s][0] - 100)), round(100 + 0.4 * (nodes[s][1] - 100))) for s in ring]
    near = [(100 + rng.randrange(-2, 3), 100 + rng.randrange(-2, 3)) for _ in range(8)] \
        + [nodes[s] for s in ring] + [(100 + rng.randrange(-2, 3), 100 + rng.randrange(-2, 3)) for _ in range(8)]
    await h.epoch(edges + near)
    got = {k: v - cover[k] for k, v in h.model.kernel.fixup_cover.items()}
    got["pre_cancels"] = h.pre_cancels - cancels  # row 0 read a cycle before a release that replayed
    h.dut._log.info(f"fix-up unit: {got}")
    assert all(got.values()), got


async def late_samples_on(h: Harness) -> None:
    """The early start with the sample there (taken ahead: the sweep starts with the result's release),
    a cycle late (with the strobe, the strobe's cycle not counted) and without it (S_EARLY, the strobe's
    cycle, the wait and the start's cycle not counted), under a source that stalls 97 % of the cycles:
    every sample's working cycles equal to the pause-free model's either way, and all three cases
    required, and starts after results without an update (skips: min_dist2 9 px²). Shared with
    tb_gng_loop."""
    rng = random.Random(20)
    await h.configure(min(12, N_MAX), 20)
    h.cfg["min_dist2"] = 9 << 16
    await h.set_params({"min_dist2": 9 << 16})
    await h.load(_samples(rng, min(12, N_MAX), 64))
    h.source.set_pause_generator(_pauses(random.Random(21), 0.97))
    cover = dict(h.early_cover)
    starts = dict(h.model.start_cover)
    await h.epoch(_samples(rng, 150, 64))
    h.source.set_pause_generator(_pauses(random.Random(22), 0.3))
    got = {k: v - cover[k] for k, v in h.early_cover.items()}
    got.update({k: v - starts[k] for k, v in h.model.start_cover.items() if k != "strobe"})
    h.dut._log.info(f"early starts: {got}")
    assert all(got.values()), got


async def gain_boundaries_on(h: Harness) -> None:
    """The lazy error gain at its edges (RTL == model for every word, the gain word of the write-back's
    tail included): decay 1.0 never renormalises (H stays 1.0); 1 / decay at its largest (decay just above
    0.5) renormalises on almost every decay sweep, so pending adds are applied on the very sweep that
    shifts, and shifted once or twice since their search; errors loaded near 2**32 saturate the adds
    first. Shared with tb_gng_loop."""
    rng = random.Random(16)
    kern = h.model.kernel
    for inv, errors in ((ONE, [SPEC["ERR_MAX"] - (1 << 16)] * 6), (SPEC["INV_DECAY_MAX"], None),
                        (SPEC["INV_DECAY_MAX"], [SPEC["ERR_MAX"] - k for k in range(6)])):
        await h.configure(6, 6)
        h.cfg.update(inv_decay=inv, min_dist2=0)
        await h.set_params({"inv_decay": inv, "min_dist2": 0})
        await h.load(_samples(rng, 6, 64), errors)
        shifts, on_shift, twice = kern.shifts, kern.applied_on_shift, kern.applied_by_nr[2]
        strobe = h.model.start_cover["strobe"]
        for _ in range(2):  # two epochs back to back: H kept on chip
            await h.epoch(_samples(rng, max(N_SAMPLES // 10, 30), 64))
        if inv == ONE:
            assert kern.shifts == shifts and kern.gain == ONE, (kern.shifts, kern.gain)
        else:
            assert kern.shifts - shifts > N_SAMPLES // 12 and kern.applied_on_shift > on_shift \
                and kern.applied_by_nr[2] > twice, (kern.shifts - shifts, kern.applied_on_shift - on_shift,
                                                    kern.applied_by_nr[2] - twice)
            # H >= 2 before a sweep: the next sweep after an update starts with the strobe, not the release
            assert h.model.start_cover["strobe"] > strobe, h.model.start_cover


async def full_rows_on(h: Harness) -> None:
    """Every slot in use (N_MAX nodes: the last row full, the row counter wrapping from it to the drain's
    row 0): the auto starts read their row 0 a cycle before the release (pre_go: four rows and more, the
    update no longer than the sweep, so the release is known a cycle ahead), with the pending winner
    there unmasked among them, and none with the release (row0_go is for two-row sweeps)."""
    rng = random.Random(24)
    await h.configure(N_MAX, 20)
    await h.load(_samples(rng, N_MAX, 256))
    row0 = dict(h.model.kernel.row0_cover)
    await h.epoch(_samples(rng, max(N_SAMPLES, 40), 256))
    got = {k: v - row0[k] for k, v in h.model.kernel.row0_cover.items()}
    h.dut._log.info(f"row 0 read early (full rows): {got}")
    assert got["pre"] and got["pre_winner"] and not got["row0"], got


@cocotb.test()
async def full_rows(dut) -> None:
    await full_rows_on(await _start(dut, 23))


@cocotb.test()
async def gain_boundaries(dut) -> None:
    await gain_boundaries_on(await _start(dut, 17))


@cocotb.test()
async def replays(dut) -> None:
    await replays_on(await _start(dut, 11))


@cocotb.test()
async def late_samples(dut) -> None:
    await late_samples_on(await _start(dut, 23))


@cocotb.test()
async def fixup(dut) -> None:
    await fixup_on(await _start(dut, 19))


@cocotb.test()
async def random_epochs(dut) -> None:
    await random_epochs_on(await _start(dut, 3))


@cocotb.test()
async def two_nodes_ties_and_reset(dut) -> None:
    await corners_on(await _start(dut, 5))


@cocotb.test()
async def insertion(dut) -> None:
    await insertion_epochs_on(await _start(dut, 9))
