"""Model of hw/rtl/gng_loop_core.v, the GNG sample loop in fabric with a fixed node count: per sample the
kernel's sweep with search (discmahn_models.kernel), then the loop sequencer (discmahn_models.loop_seq:
the adjacency's UPDATE and the next sweep's marks, pushed into the kernel's list); after the epoch's last
sample a flush sweep and the node and edge tables as output words. Cycles are the core's working cycles
(hw/gng_spec.toml, LOOP_*), which the stream pauses do not change.
"""
from __future__ import annotations

from discmahn_models.kernel import KernelModel
from discmahn_models.loop_seq import CLEAR, READ, UPDATE, LoopSequencerModel
from discmahn_models.spec import SPEC
from discmahn_models.update import END_WORD, edge_word


def sample_word(x: int, y: int) -> int:
    """The input stream word of one sample (integer pixels)."""
    return (y << SPEC["LOOP_Y_LSB"]) | (x << SPEC["LOOP_X_LSB"])


class LoopModel:
    """State of one gng_loop_core: its kernel and sequencer, the trace of the epoch's search results, the
    working cycles since reset."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"], deg: int = SPEC["DEG_MAX"]):
        self.kernel = KernelModel(lanes, n_max)
        self.seq = LoopSequencerModel(n_max, deg)
        self.n_max, self.deg = n_max, deg
        self.reset()

    def reset(self) -> None:
        """Registers cleared, node and edge memories kept (block RAM)."""
        self.kernel.reset()
        self.seq.reset()
        self.pend = False
        self.cycles = 0
        self.trace: list[int] = []   # per sample: the kernel's RES_WIN word
        self.costs: list[int] = []   # per sample: its working cycles
        # per sample: `cycles` at the edge the sequencer takes its result (the RTL's trace_valid), so
        # the differences are what a bench measures between two results (the next sample's sweep
        # included, which is shorter when it finds fewer than two valid nodes)
        self.stamps: list[int] = []

    def host(self, cmd: int, args: tuple[int, int, int, int], cfg: dict[str, int]) -> None:
        """One kernel command from the host (CLEAR, WRITE of a node, ...)."""
        self.cycles += SPEC["LOOP_HOST_OVERHEAD"] + self.kernel.execute(cmd, args, cfg)

    def clear_edges(self) -> None:
        """Every adjacency row emptied."""
        self.cycles += SPEC["LOOP_HOST_OVERHEAD"] + self.seq.command(CLEAR)

    def sample(self, word: int, last: bool, cfg: dict[str, int]) -> list[int] | None:
        """One sample word; returns the epoch's output frame after its last sample, else None."""
        smask = SPEC["SAMPLE_MAX"]
        x, y = (word >> SPEC["LOOP_X_LSB"]) & smask, (word >> SPEC["LOOP_Y_LSB"]) & smask
        cmd = (SPEC["OP_SWEEP"] << SPEC["CMD_OP_LSB"]) | (1 << SPEC["CMD_SEARCH_BIT"]) \
            | (int(self.pend) << SPEC["CMD_DECAY_BIT"]) | (x << SPEC["CMD_X_LSB"]) | (y << SPEC["CMD_Y_LSB"])
        k = self.kernel.execute(cmd, (0, 0, 0, 0), cfg)
        self.trace.append(self.kernel.res_win)
        self.stamps.append(self.cycles + SPEC["LOOP_SAMPLE_OVERHEAD"] + k)
        s = self.seq.command(UPDATE, self.kernel.res_win, max_age=cfg["max_age"])
        for kill, mark in self.seq.marks:
            self.kernel.push_marks(mark, kill)
        self.pend = self.seq.updated
        self.costs.append(SPEC["LOOP_SAMPLE_OVERHEAD"] + k + s)
        self.cycles += self.costs[-1]
        if not last:
            return None
        flush = (SPEC["OP_SWEEP"] << SPEC["CMD_OP_LSB"]) | (int(self.pend) << SPEC["CMD_DECAY_BIT"])
        self.cycles += SPEC["LOOP_FLUSH_OVERHEAD"] + self.kernel.execute(flush, (0, 0, 0, 0), cfg)
        self.pend = False
        return self._write_back(cfg)

    def _write_back(self, cfg: dict[str, int]) -> list[int]:
        out = []
        n = cfg["n_active"]
        kern = self.kernel
        for slot in range(n):
            self.cycles += SPEC["LOOP_NODE_OVERHEAD"] + SPEC["LOOP_NODE_WORDS"] \
                + kern.execute(SPEC["OP_READ"] << SPEC["CMD_OP_LSB"], (slot, 0, 0, 0), cfg)
            out += [(kern.res_valid << 31) | kern.res_x, kern.res_y, kern.res_err]
        edges = 0
        for row in range(n):
            self.cycles += SPEC["LOOP_ROW_OVERHEAD"] + self.seq.command(READ, node_a=row)
            valid, nb, age = self.seq.adj.res
            for j in range(self.deg):
                if valid[j] and nb[j] > row:
                    out.append(edge_word(row, int(nb[j]), int(age[j])))
                    self.cycles += SPEC["UPD_WORD_CYCLES"]
                    edges += 1
        out.append(END_WORD | edges)
        self.cycles += SPEC["LOOP_END_CYCLES"]
        return out
