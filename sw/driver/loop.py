"""The ARM side of the sample loop in fabric (hw/rtl/gng_soc.v), PYNQ style: what runs on the ARM and
nothing else. One MMIO window (`read`/`write`), two DMA buffers and the irq (or a poll of CTRL).

Buffers are what PYNQ's `allocate(shape, dtype=np.uint32)` returns: a numpy array with
`physical_address`, `flush()` (write the CPU's cache to DDR before the device reads it) and
`invalidate()` (drop stale cache lines before the CPU reads what the device wrote). The interrupt is an
object whose `wait()` blocks until the line rises (PYNQ's `Interrupt.wait()` is a coroutine: wrap it in
`asyncio.run`); without one the driver polls CTRL. Register offsets and word layouts come from
hw/gng_spec.toml (`LOOP_REG_*`, `SOC_REG_*`, `[dma]`).

One epoch (`run_epoch`): the samples into the sample buffer (one word each, `LOOP_X_LSB` / `LOOP_Y_LSB`)
and flushed; MM2S_ADDR, MM2S_LEN, S2MM_ADDR, S2MM_LEN; CTRL start with the irq enabled; wait; STATUS and
S2MM_BYTES; the table buffer invalidated and decoded (per slot {valid, x}, y, error; the edges; the
epoch's update count, winner distance sum and error gain; END);
CTRL irq acknowledge: six register writes and three reads an epoch whatever its length, plus the
parameters (`configure`: 10 writes, insertion's lambda, max_nodes and split included) and, when the
graph is not kept on chip, its load (`load`: a clear of the nodes and of the edges, then 6 writes and a
poll per node).

Epochs back to back (`run_epochs`, a second sample and table buffer): the ARM's own work overlaps the
fabric's, as double buffering on the board would have it. While the fabric runs epoch k the driver
writes epoch k+1's words into the other sample buffer; once k is done it starts k+1 and decodes k's
tables while k+1 runs. The same register accesses an epoch; only the wait, the status reads and the
next start stand between two epochs.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from collections.abc import Iterable, Iterator
from typing import Protocol

import numpy as np

from discmahn_driver.errors import DeviceError, DriverInputError
from discmahn_driver.fixedpoint import ERR_SCALE, gain_to_float
from discmahn_driver.mmio import Mmio
from discmahn_models.spec import SPEC

LOOP_REGS = {name[len("LOOP_REG_"):]: value for name, value in SPEC.items() if name.startswith("LOOP_REG_")}
SOC_REGS = {name[len("SOC_REG_"):]: value for name, value in SPEC.items() if name.startswith("SOC_REG_")}
BEAT_BYTES = SPEC["DMA_DATA_BITS"] // 8
WORDS_PER_NODE = SPEC["LOOP_NODE_WORDS"]
STAT_WORDS = SPEC["LOOP_STAT_WORDS"]  # before END: the updates, the distance sum's low and high words, the gain
_START, _ACK, _IRQ_EN = (1 << SPEC[f"SOC_CTRL_{b}_BIT"] for b in ("START", "DONE", "IRQ_EN"))
_COORD_MASK = (1 << SPEC["COORD_BITS"]) - 1
_MAX_LEN = (1 << SPEC["DMA_LEN_BITS"]) - 1
_VALID_BIT = SPEC["LOOP_NODE_VALID_BIT"]  # a node's first word: {valid, x}
_NODE = (1 << SPEC["MARK_ENTRY_BITS"]) - 1  # an EDGE word's node fields
_END_COUNT = (1 << SPEC["LOOP_END_COUNT_BITS"]) - 1  # END's edge count field
_SAMPLE_BITS = max(SPEC["LOOP_X_LSB"], SPEC["LOOP_Y_LSB"]) + SPEC["SAMPLE_MAX"].bit_length()  # a word's fields


@dataclass(frozen=True)
class NodeWord:
    """One node slot as stored: Q12.8 coordinates, Q24.8 error, valid bit."""

    x: int
    y: int
    err: int
    valid: bool


class Buffer(Protocol):
    """A DMA buffer: PYNQ's PynqBuffer (a numpy array in contiguous memory) or the simulation's."""

    physical_address: int
    nbytes: int

    def __setitem__(self, key, value) -> None: ...

    def __getitem__(self, key): ...

    def flush(self) -> None: ...

    def invalidate(self) -> None: ...


class Interrupt(Protocol):
    def wait(self) -> None: ...


@dataclass(frozen=True, eq=False)
class LoopTables:
    """An epoch's write-back, decoded: per slot in use (NODES; invalid ones included) a row
    [x Q12.8, y Q12.8, error e' Q24.8, valid], the edges as rows [a, b, age] with a < b in slot order, the
    epoch's updates (samples not skipped by min_dist2), the sum of its winners' distances (every sample's,
    skipped ones too, each floor(sqrt(dist2)) in Q.8 pixels: the kernel's dsum, Q40.8), the error gain H
    (Q2.30: a node's error is E = e' / H, see `errors`) and the bytes the S2MM engine wrote."""

    nodes: np.ndarray
    edges: np.ndarray
    updates: int
    distance_sum: int
    gain: int
    bytes: int

    def errors(self) -> np.ndarray:
        """Every slot's error E = e' / H in pixels (float; the gain is common to all nodes)."""
        return self.nodes[:, 2].astype(np.float64) / ERR_SCALE / gain_to_float(self.gain)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, LoopTables) and self.bytes == other.bytes and self.updates == other.updates
                and self.distance_sum == other.distance_sum and self.gain == other.gain
                and np.array_equal(self.nodes, other.nodes) and np.array_equal(self.edges, other.edges))

    __hash__ = None


def table_words(n_active: int, deg: int) -> int:
    """The most words a write-back of n_active slots can take: the node words, every slot's full row of
    edges counted once (each edge sits in two rows), the statistics, END."""
    return WORDS_PER_NODE * n_active + (n_active * deg) // 2 + STAT_WORDS + 1


def sample_words(points: np.ndarray) -> np.ndarray:
    """(M, 2) integer pixel samples as the stream's words; checked before anything is written. Words
    already (a 1-D uint32 array, as this returns: a trainer packs its samples once and gathers each
    epoch's order from them) are checked and passed through."""
    p = np.asarray(points)
    if p.ndim == 1 and p.dtype == np.uint32 and len(p):
        if p.max() >> _SAMPLE_BITS:
            raise DriverInputError(f"sample words must have bits {_SAMPLE_BITS} and up clear")
        return p
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise DriverInputError(f"samples must have shape (M, 2) with M > 0, got {p.shape}")
    if not np.issubdtype(p.dtype, np.integer) or p.min() < 0 or p.max() > SPEC["SAMPLE_MAX"]:
        raise DriverInputError(f"samples must be integer pixels in 0..{SPEC['SAMPLE_MAX']}")
    p = p.astype(np.uint32)
    return (p[:, 0] << SPEC["LOOP_X_LSB"]) | (p[:, 1] << SPEC["LOOP_Y_LSB"])


class LoopDriver:
    """Per-epoch driver of gng_soc over one MMIO window, with its sample and table buffers."""

    def __init__(self, mmio: Mmio, samples: Buffer, tables: Buffer, interrupt: Interrupt | None = None,
                 max_polls: int = 10_000_000):
        self.mmio = mmio
        self.samples, self.tables = samples, tables
        self.interrupt = interrupt
        self.max_polls = max_polls
        info = mmio.read(LOOP_REGS["INFO"])
        self.lanes = info & SPEC["INFO_LANES_MASK"]
        self.n_max = info >> SPEC["INFO_NMAX_LSB"]
        if self.lanes < 1 or self.n_max < 2:
            raise DeviceError(f"INFO register {info:#x} does not describe the GNG loop")
        for name, buf in (("sample", samples), ("table", tables)):
            self._check_buffer(name, buf)
        self.n_active = 0
        mmio.write(SOC_REGS["CTRL"], _IRQ_EN if interrupt is not None else 0)

    # ------------------------------------------------------------------ once per epoch or less
    def configure(self, n_active: int, rate_win: int, rate_neigh: int, inv_decay: int, min_dist2: int,
                  max_age: int, *, lam: int = 0, max_nodes: int | None = None, split: int = 0) -> None:
        """The loop's parameters (fixed point as hw/gng_spec.toml says: Q1.16 rates and split, 1 / decay in
        Q2.30 (fixedpoint.inv_decay_to_fixed), Q25.16 min_dist2); held until changed. `lam` is NeuPy's
        n_iter_before_neuron_added (0, gng_loop's reset value, turns insertion off), `max_nodes` the cap
        on live nodes (n_active when not given), `split` after_split_error_decay_rate. All ten registers
        are written every time, so nothing of an earlier configuration survives."""
        one = SPEC["RATE_ONE"]
        cap = n_active if max_nodes is None else max_nodes
        checks = (("n_active", n_active, 2, self.n_max), ("rate_win", rate_win, 0, one),
                  ("rate_neigh", rate_neigh, 0, one),
                  ("inv_decay", inv_decay, SPEC["GAIN_ONE"], SPEC["INV_DECAY_MAX"]),
                  ("min_dist2", min_dist2, 0, (1 << SPEC["DIST2_BITS"]) - 1),
                  ("max_age", max_age, 0, (1 << SPEC["AGE_BITS"]) - 1),
                  ("lam", lam, 0, (1 << SPEC["N_ACTIVE_BITS"]) - 1), ("max_nodes", cap, 2, self.n_max),
                  ("split", split, 0, one))
        for name, value, low, high in checks:
            if not low <= value <= high:
                raise DriverInputError(f"{name} {value} is outside {low}..{high}")
        slots = max(n_active, cap) if lam else n_active  # insertion grows the table up to the cap
        if table_words(slots, SPEC["DEG_MAX"]) * BEAT_BYTES > self.tables.nbytes:
            raise DriverInputError(f"the table buffer ({self.tables.nbytes} bytes) cannot hold the write-back "
                                   f"of {slots} slots")
        w = self.mmio.write
        w(LOOP_REGS["N_ACTIVE"], n_active)
        w(LOOP_REGS["RATE_WIN"], rate_win)
        w(LOOP_REGS["RATE_NEIGH"], rate_neigh)
        w(LOOP_REGS["INV_DECAY"], inv_decay)
        w(LOOP_REGS["MIN_DIST2_LO"], min_dist2 & SPEC["WORD_MASK"])
        w(LOOP_REGS["MIN_DIST2_HI"], min_dist2 >> SPEC["WORD_BITS"])
        w(LOOP_REGS["MAX_AGE"], max_age)
        w(LOOP_REGS["LAMBDA"], lam)
        w(LOOP_REGS["MAX_NODES"], cap)
        w(LOOP_REGS["SPLIT"], split)
        self.n_active = n_active

    def nodes(self) -> int:
        """The slots in use now (NODES: n_active as loaded, grown by insertions); one read."""
        return self.mmio.read(LOOP_REGS["NODES"])

    def load(self, nodes: list[NodeWord]) -> None:
        """Clear the node table and the edges, then write the nodes into slots 0.. (only when the graph
        is not already on chip: it stays there from one epoch to the next)."""
        if not 2 <= len(nodes) <= self.n_max:
            raise DriverInputError(f"{len(nodes)} nodes: the loop holds 2..{self.n_max}")
        for node in nodes:
            if not (0 <= node.x <= _COORD_MASK and 0 <= node.y <= _COORD_MASK and 0 <= node.err <= SPEC["ERR_MAX"]):
                raise DriverInputError(f"node {node} is outside the Q12.8 / Q24.8 ranges")
        self._host(SPEC["OP_CLEAR"], (0, 0, 0, 0))
        self.mmio.write(LOOP_REGS["CTRL"], 1 << SPEC["LOOP_CTRL_CLEAR_EDGES_BIT"])
        self._wait_idle()
        valid = 1 << SPEC["ARG0_VALID_BIT"]
        for slot, node in enumerate(nodes):
            self._host(SPEC["OP_WRITE"], (slot | (valid if node.valid else 0), node.x, node.y, node.err))

    def run_epoch(self, points: np.ndarray) -> LoopTables:
        """One epoch of the samples (integer pixels or their words, `sample_words`, in the order given)
        through the DMA; the tables."""
        nbytes = self._fill(self.samples, points)
        self._start(self.samples, nbytes, self.tables)
        return self._decode(self.tables, self._finish())

    def run_epochs(self, epochs: Iterable[np.ndarray], spare_samples: Buffer, spare_tables: Buffer
                   ) -> Iterator[LoopTables]:
        """Epochs back to back, each epoch's tables yielded in order, with the ARM's work overlapped
        with the fabric's (double buffering over this driver's buffers and the spare pair): epoch k+1's
        words are written while the fabric runs epoch k, and k's tables are decoded while it runs k+1.
        The tables are those `run_epoch` would give one epoch after the other. An epoch refused (its
        samples checked before anything is written, or `epochs` itself raising a DriverInputError) stops
        the run: the one running is finished and its tables yielded, then the error is raised. Closed
        early (the caller stops iterating), the epoch already started is finished and its tables dropped,
        so the device is idle for what comes next; the graph on chip has then had that epoch too."""
        self._check_buffer("spare sample", spare_samples)
        self._check_buffer("spare table", spare_tables)
        if spare_tables.nbytes < self.tables.nbytes:
            raise DriverInputError("the spare table buffer is smaller than the driver's")
        pairs = [(self.samples, self.tables), (spare_samples, spare_tables)]
        it = iter(epochs)
        running = None  # the table buffer of the epoch the fabric runs
        try:
            for k in itertools.count():
                samples, tables = pairs[k % 2]
                try:
                    nbytes = self._fill(samples, next(it))  # beside the running epoch
                except StopIteration:
                    break
                except DriverInputError:
                    if running is not None:
                        done, running = running, None
                        yield self._decode(done, self._finish())
                    raise
                done, running = running, None
                written = self._finish() if done is not None else 0
                self._start(samples, nbytes, tables)
                running = tables
                if done is not None:
                    yield self._decode(done, written)  # beside the epoch just started
            if running is not None:
                done, running = running, None
                yield self._decode(done, self._finish())
        finally:
            if running is not None:  # closed while an epoch runs: leave the device idle
                self._finish()

    def cycles(self) -> tuple[int, int]:
        """(the loop's working cycles since reset, the last epoch's cycles from start to done)."""
        return self.mmio.read(LOOP_REGS["CYCLES"]), self.mmio.read(SOC_REGS["EPOCH_CYCLES"])

    # ------------------------------------------------------------------ helpers
    def _check_buffer(self, name: str, buf: Buffer) -> None:
        if buf.physical_address % BEAT_BYTES or not 0 < buf.nbytes <= _MAX_LEN:
            raise DriverInputError(f"the {name} buffer at {buf.physical_address:#x} ({buf.nbytes} bytes) "
                                   f"is not a whole number of {BEAT_BYTES}-byte beats the DMA can take")

    def _fill(self, buf: Buffer, points: np.ndarray) -> int:
        """The samples' words into `buf`, flushed; their bytes. Checked before anything is written."""
        if self.n_active < 2:
            raise DriverInputError("configure the loop (n_active) before an epoch")
        words = sample_words(points)
        if words.nbytes > buf.nbytes:
            raise DriverInputError(f"{len(words)} samples do not fit the sample buffer ({buf.nbytes} bytes)")
        buf[:len(words)] = words
        buf.flush()
        return words.nbytes

    def _start(self, samples: Buffer, nbytes: int, tables: Buffer) -> None:
        """The two DMA descriptors and the epoch's start."""
        w = self.mmio.write
        w(SOC_REGS["MM2S_ADDR"], samples.physical_address)
        w(SOC_REGS["MM2S_LEN"], nbytes)
        w(SOC_REGS["S2MM_ADDR"], tables.physical_address)
        w(SOC_REGS["S2MM_LEN"], tables.nbytes)
        w(SOC_REGS["CTRL"], _START | _IRQ_EN)

    def _finish(self) -> int:
        """Wait for the running epoch, check its DMA status, acknowledge; the bytes it wrote back."""
        self._wait_done()
        status = self.mmio.read(SOC_REGS["STATUS"])
        written = self.mmio.read(SOC_REGS["S2MM_BYTES"])
        self.mmio.write(SOC_REGS["CTRL"], _ACK | (_IRQ_EN if self.interrupt is not None else 0))
        if status:
            raise DeviceError(f"the epoch's DMA reported STATUS {status:#x} (MM2S [2:0], S2MM [6:4]: "
                              "descriptor, response, overflow)")
        return written

    def _decode(self, tables: Buffer, written: int) -> LoopTables:
        tables.invalidate()
        return decode_tables(np.asarray(tables[:written // BEAT_BYTES]), written)

    def _host(self, op: int, args: tuple[int, int, int, int]) -> None:
        self.mmio.write(LOOP_REGS["CMD"], op << SPEC["CMD_OP_LSB"])
        for k, a in enumerate(args):
            self.mmio.write(LOOP_REGS[f"ARG{k}"], a)
        self.mmio.write(LOOP_REGS["CTRL"], 1 << SPEC["LOOP_CTRL_START_BIT"])
        self._wait_idle()

    def _wait_idle(self) -> None:
        for _ in range(self.max_polls):
            if not self.mmio.read(LOOP_REGS["CTRL"]) >> SPEC["LOOP_CTRL_BUSY_BIT"] & 1:
                return
        raise DeviceError(f"the loop stayed busy for {self.max_polls} polls")

    def _wait_done(self) -> None:
        if self.interrupt is not None:
            self.interrupt.wait()
        for _ in range(self.max_polls):
            if self.mmio.read(SOC_REGS["CTRL"]) & _ACK:
                return
        raise DeviceError(f"the epoch did not finish within {self.max_polls} polls")


def decode_tables(words: np.ndarray, written: int) -> LoopTables:
    """The write-back, decoded with array operations (a Python loop over its thousands of words would be
    most of the ARM's time an epoch): WORDS_PER_NODE words per slot, then EDGE words (`LOOP_TAG_*`,
    `LOOP_EDGE_*`), STAT_WORDS (updates, distance sum low, high, gain) and END. The slot count is not read from NODES
    but taken from the frame (its words less the tail and END's edge count, WORDS_PER_NODE a slot), which
    keeps the epoch at three reads; a frame that is not whole (no END last, another tag, counts that do
    not add up) is a DeviceError."""
    ws = np.asarray(words)
    if ws.dtype != np.uint32:  # the table buffer's own words are decoded as they are, without a copy
        ws = ws.astype(np.int64)
    if len(ws) < 1 or ws[-1] >> SPEC["LOOP_TAG_LSB"] != SPEC["LOOP_TAG_END"]:
        raise DeviceError("the table frame does not end with END")
    n_edges = int(ws[-1]) & _END_COUNT
    n_slots, rest_words = divmod(len(ws) - 1 - STAT_WORDS - n_edges, WORDS_PER_NODE)
    if n_slots < 2 or rest_words:
        raise DeviceError(f"{len(ws)} table words with END counting {n_edges} edges are not whole "
                          f"{WORDS_PER_NODE}-word slots (at least 2) and the edges")
    node = ws[:WORDS_PER_NODE * n_slots].reshape(n_slots, WORDS_PER_NODE)
    nodes = np.empty((n_slots, 4), np.int64)
    nodes[:, 0], nodes[:, 1], nodes[:, 2] = node[:, 0] & _COORD_MASK, node[:, 1] & _COORD_MASK, node[:, 2]
    nodes[:, 3] = node[:, 0] >> _VALID_BIT & 1
    body = ws[WORDS_PER_NODE * n_slots:-1 - STAT_WORDS]
    if (body >> SPEC["LOOP_TAG_LSB"] != SPEC["LOOP_TAG_EDGE"]).any():
        raise DeviceError("the table frame is not EDGE words then END")
    edges = np.empty((len(body), 3), np.int64)
    edges[:, 0], edges[:, 1] = (body >> SPEC["LOOP_EDGE_A_LSB"]) & _NODE, body & _NODE
    edges[:, 2] = (body >> SPEC["LOOP_EDGE_AGE_LSB"]) & ((1 << SPEC["AGE_BITS"]) - 1)
    updates, low, high, gain = (int(w) for w in ws[-1 - STAT_WORDS:-1])
    if not SPEC["GAIN_ONE"] <= gain < 4 * SPEC["GAIN_ONE"]:
        raise DeviceError(f"the table frame's error gain {gain:#x} is outside [1, 4) (Q2.30)")
    return LoopTables(nodes, edges, updates, low | high << SPEC["WORD_BITS"], gain, written)
