"""Register-level model of hw/rtl/gng_soc.v, the loop with its DMA: gng_loop's register file (forwarded
below SOC_DMA_BASE), the DMA registers, a DDR image, and an epoch run on CTRL start through
discmahn_models.dma (the samples read, the tables written) and discmahn_models.loop (the loop itself).
With LAMBDA on, the loop inserts nodes (NODES reads the slots in use).
It stands in for the device behind the driver's MMIO window. What it does not model: the wall-clock
cycles of an epoch (EPOCH_CYCLES), which depend on the memory's wait states; it
reports the loop's working cycles of the epoch there, a lower bound.
"""
from __future__ import annotations

from discmahn_models import dma
from discmahn_models.loop import LoopModel
from discmahn_models.spec import SPEC

LOOP_REGS = {name[len("LOOP_REG_"):]: value for name, value in SPEC.items() if name.startswith("LOOP_REG_")}
SOC_REGS = {name[len("SOC_REG_"):]: value for name, value in SPEC.items() if name.startswith("SOC_REG_")}
_PARAMS = {"N_ACTIVE": ("n_active", SPEC["N_ACTIVE_BITS"]), "RATE_WIN": ("rate_win", SPEC["RATE_BITS"]),
           "RATE_NEIGH": ("rate_neigh", SPEC["RATE_BITS"]), "INV_DECAY": ("inv_decay", SPEC["GAIN_BITS"]),
           "MAX_AGE": ("max_age", SPEC["AGE_BITS"]), "LAMBDA": ("lam", SPEC["N_ACTIVE_BITS"]),
           "MAX_NODES": ("max_nodes", SPEC["N_ACTIVE_BITS"]), "SPLIT": ("split", SPEC["RATE_BITS"])}
# LAMBDA, MAX_NODES and NODES are N_ACTIVE_BITS wide in gng_loop, as N_ACTIVE
_READ_BACK = ("N_ACTIVE", "MAX_AGE", "LAMBDA", "MAX_NODES", "SPLIT", "INV_DECAY")  # gng_loop reads these back; rates read 0
_ADDR_MASK = (1 << SPEC["DMA_ADDR_BITS"]) - 1
_LEN_MASK = (1 << SPEC["DMA_LEN_BITS"]) - 1


def count_held(value: int, n_max: int) -> int:
    """What gng_loop's N_ACTIVE and MAX_NODES registers hold after a write of the 32-bit `value`: at most
    N_MAX (a larger word saturates, so neither the write-back's slots nor an insertion's next slot index
    can wrap onto slot 0)."""
    return min(value & SPEC["WORD_MASK"], n_max)


def inv_decay_held(value: int) -> int:
    """What gng_loop's INV_DECAY register holds after a write of `value`: 1 / decay in [1, 2) (Q2.30), a
    word below 1.0 as 1.0 and one of 2.0 or more as the largest below 2, so the gain H stays in [1, 4)
    and a sweep never needs more than one renormalising shift."""
    return min(max(value, SPEC["GAIN_ONE"]), SPEC["INV_DECAY_MAX"])


class SocModel:
    """gng_soc's registers and its DDR (`memory`, byte 0 at address 0)."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"], deg: int = SPEC["DEG_MAX"],
                 memory_bytes: int = 1 << 24):
        self.lanes, self.n_max = lanes, n_max
        self.loop = LoopModel(lanes, n_max, deg)
        self.memory = bytearray(memory_bytes)
        self.cfg = {"n_active": 0, "rate_win": 0, "rate_neigh": 0, "inv_decay": SPEC["GAIN_ONE"], "min_dist2": 0, "max_age": 0,
                    "lam": 0, "max_nodes": 0, "split": 0}
        self.regs = {name: 0 for name in ("CMD", "ARG0", "ARG1", "ARG2", "ARG3")}
        self.dma = {name: 0 for name in ("MM2S_ADDR", "MM2S_LEN", "S2MM_ADDR", "S2MM_LEN")}
        self.pending = self.irq_en = False
        self.loop_pending = self.loop_irq_en = False  # the loop's own irq (gng_soc does not export it)
        self.status = self.bytes = self.epoch_cycles = 0

    @property
    def irq(self) -> bool:
        return self.pending and self.irq_en

    def write(self, offset: int, value: int) -> None:
        value &= SPEC["WORD_MASK"]
        if offset >= SPEC["SOC_DMA_BASE"]:
            self._write_dma(offset, value)
            return
        name = next((k for k, v in LOOP_REGS.items() if v == offset), None)
        if name in ("N_ACTIVE", "MAX_NODES"):
            self.cfg[_PARAMS[name][0]] = count_held(value, self.n_max)
        elif name == "INV_DECAY":
            self.cfg["inv_decay"] = inv_decay_held(value)
        elif name in _PARAMS:
            key, bits = _PARAMS[name]
            self.cfg[key] = value & ((1 << bits) - 1)
        elif name == "MIN_DIST2_LO":
            self.cfg["min_dist2"] = (self.cfg["min_dist2"] & ~SPEC["WORD_MASK"]) | value
        elif name == "MIN_DIST2_HI":
            high = value & ((1 << (SPEC["DIST2_BITS"] - SPEC["WORD_BITS"])) - 1)
            self.cfg["min_dist2"] = (self.cfg["min_dist2"] & SPEC["WORD_MASK"]) | (high << SPEC["WORD_BITS"])
        elif name in self.regs:
            self.regs[name] = value
        elif name == "CTRL":
            if value >> SPEC["LOOP_CTRL_START_BIT"] & 1:
                self.loop.host(self.regs["CMD"], tuple(self.regs[f"ARG{k}"] for k in range(4)), self.cfg)
            if value >> SPEC["LOOP_CTRL_CLEAR_EDGES_BIT"] & 1:
                self.loop.clear_edges()
            if value >> SPEC["LOOP_CTRL_IRQ_BIT"] & 1:
                self.loop_pending = False
            self.loop_irq_en = bool(value >> SPEC["LOOP_CTRL_IRQ_EN_BIT"] & 1)

    def _write_dma(self, offset: int, value: int) -> None:
        name = next((k for k, v in SOC_REGS.items() if v == offset), None)
        if name in ("MM2S_ADDR", "S2MM_ADDR"):
            self.dma[name] = value & _ADDR_MASK
        elif name in ("MM2S_LEN", "S2MM_LEN"):
            self.dma[name] = value & _LEN_MASK
        elif name == "CTRL":
            if value >> SPEC["SOC_CTRL_DONE_BIT"] & 1:
                self.pending = False
            self.irq_en = bool(value >> SPEC["SOC_CTRL_IRQ_EN_BIT"] & 1)
            if value >> SPEC["SOC_CTRL_START_BIT"] & 1:
                self._epoch()

    def _epoch(self) -> None:
        d = self.dma
        self.pending = True
        self.bytes = 0
        if not (dma.descriptor_ok(d["MM2S_ADDR"], d["MM2S_LEN"]) and dma.descriptor_ok(d["S2MM_ADDR"], d["S2MM_LEN"])):
            desc = 1 << SPEC["DMA_ERR_DESC_BIT"]
            self.status = desc | desc << SPEC["SOC_STATUS_S2MM_LSB"]
            return
        read = dma.mm2s(self.memory, d["MM2S_ADDR"], d["MM2S_LEN"])
        c0 = self.loop.cycles
        frame = None
        for k, word in enumerate(read.words):
            frame = self.loop.sample(word, k == len(read.words) - 1, self.cfg)
        assert frame is not None  # a descriptor of at least one beat ends with TLAST
        self.loop_pending = True
        wrote = dma.s2mm(frame, d["S2MM_ADDR"], d["S2MM_LEN"])
        at = d["S2MM_ADDR"]
        self.memory[at:at + wrote.bytes] = b"".join(w.to_bytes(dma.BEAT_BYTES, "little") for w in wrote.words)
        self.status = read.status | wrote.status << SPEC["SOC_STATUS_S2MM_LSB"]
        self.bytes = wrote.bytes
        self.epoch_cycles = self.loop.cycles - c0

    def read(self, offset: int) -> int:
        if offset >= SPEC["SOC_DMA_BASE"]:
            name = next((k for k, v in SOC_REGS.items() if v == offset), None)
            if name in self.dma:
                return self.dma[name]
            return {"CTRL": int(self.pending) << SPEC["SOC_CTRL_DONE_BIT"] | int(self.irq_en) << SPEC["SOC_CTRL_IRQ_EN_BIT"],
                    "STATUS": self.status, "S2MM_BYTES": self.bytes, "EPOCH_CYCLES": self.epoch_cycles}.get(name, 0)
        name = next((k for k, v in LOOP_REGS.items() if v == offset), None)
        if name in _PARAMS:
            return self.cfg[_PARAMS[name][0]] if name in _READ_BACK else 0
        ctrl = int(self.loop_pending) << SPEC["LOOP_CTRL_IRQ_BIT"] | int(self.loop_irq_en) << SPEC["LOOP_CTRL_IRQ_EN_BIT"]
        return {"CTRL": ctrl, "CYCLES": self.loop.cycles & SPEC["WORD_MASK"],
                "INFO": self.n_max << SPEC["INFO_NMAX_LSB"] | self.lanes,
                "NODES": self.loop.n_cur}.get(name, 0)
