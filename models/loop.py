"""Model of hw/rtl/gng_loop_core.v, the GNG sample loop in fabric with a fixed node count: per sample the
kernel's sweep with search (discmahn_models.kernel), then the loop sequencer (discmahn_models.loop_seq:
the adjacency's UPDATE and the next sweep's marks, pushed into the kernel's list); after the epoch's last
sample a flush sweep and the node and edge tables as output words, with the epoch's update count, its
winner distance sum and the kernel's error gain H (the node errors are e' = E * H) before END. Cycles are
the core's working cycles (hw/gng_spec.toml, LOOP_*), which the stream pauses do not change.

The sequencer starts on the search's result strobe, while the kernel still takes the winner's square
root and adds it to the winner's error (its marks are taken meanwhile); the next kernel command waits for
that. The model keeps time in working cycles: `k_free` is the first cycle the kernel takes a command
again, and every kernel start waits for it (the RTL counts the cycles it idles for a sample while the
kernel finishes, so the count stays the same whatever the stream pauses).
"""
from __future__ import annotations

from discmahn_models.kernel import KernelModel
from discmahn_models.loop_seq import CLEAR, READ, SPLIT, UPDATE, LoopSequencerModel
from discmahn_models.spec import SPEC

END_WORD = SPEC["LOOP_TAG_END"] << SPEC["LOOP_TAG_LSB"]


def edge_word(a: int, b: int, age: int) -> int:
    """The write-back's EDGE word of edge a < b with its age."""
    return (SPEC["LOOP_TAG_EDGE"] << SPEC["LOOP_TAG_LSB"]) | (age << SPEC["LOOP_EDGE_AGE_LSB"]) \
        | (a << SPEC["LOOP_EDGE_A_LSB"]) | b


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
        # the benches' coverage of the early starts (kept across resets): with the release (H < 2), of
        # them after a result without an update, and with the strobe (an update, H >= 2)
        self.start_cover = {"release": 0, "release_no_update": 0, "strobe": 0}
        self.reset()

    def reset(self) -> None:
        """Registers cleared, node and edge memories kept (block RAM)."""
        self.kernel.reset()
        self.seq.reset()
        self.pend = False
        self.cycles = 0
        self.k_free = 0              # the first working cycle the kernel takes a command again
        self.hold_low = 0            # after an early start: the first cycle the kernel's hold is low
        self.auto = False            # the next sample's sweep starts from the last result's release
        self.early = False           # ... or early at least (with the release or the strobe)
        self.in_epoch = False        # a sample taken since the last write-back
        self.n_upd = 0               # the epoch's updates (samples not skipped)
        self.dsum_base = 0           # the kernel's dsum at the epoch's first sample
        self.n_cur = 0               # slots in use (swept, written back); the host's n_active at a host command
        self.lam_cnt = 0             # updates since the last insertion point, mod lambda
        self.free: set[int] = set()  # killed slots (their rows empty), reused lowest first
        self.inserted: list[int] = []  # per sample: the slot it inserted, -1 for none
        self.marks: list[tuple[bool, int]] = []  # every (kill, MARK word) the sequencer pushed, in order
        # insertion points by outcome: a new slot, a reused one, at the cap, top without a neighbour,
        # no largest-error node (fewer than one valid)
        self.outcomes = {"new": 0, "reuse": 0, "cap": 0, "lonely": 0, "none": 0}
        self.trace: list[int] = []   # per sample: the kernel's RES_WIN word
        self.costs: list[int] = []   # per sample: its working cycles
        # per sample: `cycles` at the edge the sequencer takes its result (the RTL's trace_valid), so
        # the differences are what a bench measures between two results (the next sample's sweep
        # included, which is shorter when it finds fewer than two valid nodes)
        self.stamps: list[int] = []
        self.replays: list[bool] = []  # per sample: its search was replayed (a late kill won)

    def _cfg(self, cfg: dict[str, int]) -> dict[str, int]:
        """The kernel sees the core's own node count."""
        return {**cfg, "n_active": self.n_cur}

    def host(self, cmd: int, args: tuple[int, int, int, int], cfg: dict[str, int]) -> None:
        """One kernel command from the host (CLEAR, WRITE of a node, ...); it (re)loads the node count
        from n_active and forgets the free slots and the insertion phase (a graph load)."""
        self.n_cur, self.lam_cnt, self.free = cfg["n_active"], 0, set()
        wait = self._wait(self.cycles + 2)
        self.cycles += SPEC["LOOP_HOST_OVERHEAD"] + wait + self.kernel.execute(cmd, args, self._cfg(cfg))

    def _wait(self, start: int) -> int:
        """Cycles a kernel start in working cycle `start` waits for the kernel to finish the last search."""
        return max(0, self.k_free - start)

    def clear_edges(self) -> None:
        """Every adjacency row emptied."""
        self.cycles += SPEC["LOOP_HOST_OVERHEAD"] + self.seq.command(CLEAR)

    def sample(self, word: int, last: bool, cfg: dict[str, int]) -> list[int] | None:
        """One sample word; returns the epoch's output frame after its last sample, else None."""
        if not self.in_epoch:
            self.in_epoch, self.n_upd, self.dsum_base = True, 0, self.kernel.dsum
        smask = SPEC["SAMPLE_MAX"]
        x, y = (word >> SPEC["LOOP_X_LSB"]) & smask, (word >> SPEC["LOOP_Y_LSB"]) & smask
        cmd = (SPEC["OP_SWEEP"] << SPEC["CMD_OP_LSB"]) | (1 << SPEC["CMD_SEARCH_BIT"]) \
            | (int(self.pend) << SPEC["CMD_DECAY_BIT"]) | (x << SPEC["CMD_X_LSB"]) | (y << SPEC["CMD_Y_LSB"])
        wait = self._wait(self.cycles + SPEC["LOOP_SAMPLE_OVERHEAD"])  # the kernel start: after the take
        start = self.cycles + SPEC["LOOP_SAMPLE_OVERHEAD"] + wait
        # an early start: the result waits until the last sample's update is finished (hold low)
        hold = max(0, self.hold_low - start + 1) if self.hold_low else 0
        busy = self.kernel.execute(cmd, (0, 0, 0, 0), self._cfg(cfg), now=start, hold_until=hold, auto=self.auto,
                                   early=self.early)
        self.k_free = start + busy
        self.replays.append(self.kernel.replayed)
        seq_start = start + self.kernel.result_cycles  # the sequencer starts on the result strobe
        self.trace.append(self.kernel.res_win)
        self.stamps.append(seq_start)
        s = self.seq.command(UPDATE, self.kernel.res_win, max_age=cfg["max_age"])
        self.pend = self.seq.updated
        self.n_upd += int(self.pend)
        due = False
        # the next sample's sweep at once: after any result that is neither a possible lambda-th update nor
        # the epoch's last, while H < 2 (with the release, LOOP_AUTO_START); else after such an update
        # (with the strobe, LOOP_EARLY_START)
        lam = cfg.get("lam", 0)
        lam_hit = bool(lam) and self.lam_cnt >= lam - 1  # >=: a smaller lam written mid-run is due at once
        elig = not last and not lam_hit
        auto = elig and self.kernel.gain < 2 * SPEC["GAIN_ONE"]
        self.auto = auto
        if self.pend and lam:
            due = lam_hit
            self.lam_cnt = 0 if due else self.lam_cnt + 1
        # the next sample starts as soon as the moves are out, unless an insertion or the flush follows;
        # the kills then go to the kernel's late list
        early = auto or (self.pend and elig)
        self.start_cover["release"] += int(auto)
        self.start_cover["release_no_update"] += int(auto and not self.pend)
        self.start_cover["strobe"] += int(early and not auto)
        per = SPEC["MARKS_PER_WORD"]
        self.early = early  # whether or not marks follow (gng_kernel's sw_early)
        self.marks += self.seq.marks
        for kill, mark in self.seq.marks:
            self.kernel.push_marks(mark, kill, late=early)
            if kill:
                bits = SPEC["MARK_ENTRY_BITS"]
                self.free |= {(mark >> (p * bits)) & (self.n_max - 1)
                              for p in range(min(mark >> SPEC["MARK_COUNT_LSB"], per))}
        self.hold_low = seq_start + s + SPEC["LOOP_HOLD_OVERHEAD"] if early else 0
        # (an early start: the next sample, accepted ahead, starts its sweep LOOP_EARLY_START after this
        # result, its LOOP_SAMPLE_OVERHEAD included)
        offset = SPEC["LOOP_AUTO_START"] if auto else SPEC["LOOP_EARLY_START"]
        end = seq_start + (offset - SPEC["LOOP_SAMPLE_OVERHEAD"] if early else s)
        if early:  # the kernel takes the early start at the release or in its done state, with the strobe
            self.k_free = seq_start + offset
        cost = end - self.cycles
        self.inserted.append(-1)
        if due:
            cost += self._insert(cfg, self.cycles + cost)
        self.costs.append(cost)
        self.cycles += cost
        if not last:
            return None
        flush = (SPEC["OP_SWEEP"] << SPEC["CMD_OP_LSB"]) | (int(self.pend) << SPEC["CMD_DECAY_BIT"])
        wait = self._wait(self.cycles + 1)
        self.cycles += SPEC["LOOP_FLUSH_OVERHEAD"] + wait \
            + self.kernel.execute(flush, (0, 0, 0, 0), self._cfg(cfg), now=self.cycles + 1 + wait)
        self.pend = False
        return self._write_back(cfg)

    def _kernel(self, op: str, args: tuple[int, int, int, int], cfg: dict[str, int], wait: int = 0,
                now: int | None = None) -> int:
        """One kernel command of the insertion: its start cycle, `wait` cycles for the kernel and the
        kernel's cycles; `now` the working cycle before the start (the sweep checks its pending adds)."""
        start = None if now is None else now + 1 + wait
        return 1 + wait + self.kernel.execute(SPEC[op] << SPEC["CMD_OP_LSB"], args, self._cfg(cfg), now=start)

    def _insert(self, cfg: dict[str, int], start: int) -> int:
        """NeuPy's insertion in the fabric's fixed point, after an update that is the lambda-th: if fewer
        than max_nodes nodes live, a sweep without search or decay applies the pending moves and kills
        and gives the largest-error node; its largest-error
        neighbour (ties: the lower slot); errors of both times `split` (Q1.16, floored), the new node
        at the floored midpoint with error 0 in the lowest free slot (else slot n_cur), the edge split.
        The update's decay stays pending for the next sweep, as in NeuPy. `start` is the working cycle
        it begins in. Returns the cycles."""
        kern = self.kernel
        cycles = SPEC["LOOP_INS_CHECK"]
        if self.n_cur - len(self.free) >= cfg["max_nodes"]:
            self.outcomes["cap"] += 1
            return cycles + SPEC["LOOP_INS_END"]
        cycles += self._kernel("OP_SWEEP", (0, 0, 0, 0), cfg, self._wait(start + cycles + 1), now=start + cycles)
        if not kern.res_max >> SPEC["RES_FOUND_BIT"]:
            self.outcomes["none"] += 1
            return cycles + SPEC["LOOP_INS_END"]
        top = kern.res_max & (self.n_max - 1)
        cycles += 1 + self.seq.command(READ, node_a=top)
        valid, nb, _ = self.seq.adj.res
        best = None
        for j in range(self.deg):
            if valid[j]:
                cycles += SPEC["LOOP_INS_NB"] + self._kernel("OP_READ", (int(nb[j]), 0, 0, 0), cfg)
                cand = (kern.res_err, int(nb[j]), kern.res_x, kern.res_y)
                if best is None or cand[0] > best[0] or (cand[0] == best[0] and cand[1] < best[1]):
                    best = cand
        cycles += 1  # the row's end
        if best is None:
            self.outcomes["lonely"] += 1
            return cycles + SPEC["LOOP_INS_END"]
        cycles += self._kernel("OP_READ", (top, 0, 0, 0), cfg)
        t_err, t_x, t_y = kern.res_err, kern.res_x, kern.res_y
        m_err, mate, m_x, m_y = best
        # the lowest free slot: FREE_WORD bits a scan step, up to the word of slot n_cur - 1
        fw = min(SPEC["LOOP_FREE_WORD"], self.n_max)
        last_word = (self.n_cur - 1) // fw
        new = min(self.free) if self.free else self.n_cur
        cycles += SPEC["LOOP_SCAN_CYCLES"] * ((new // fw if self.free else last_word) + 1)
        cycles += SPEC["LOOP_ENC_CYCLES"] if self.free else 0
        cycles += SPEC["LOOP_INS_MUL"]
        frac, valid_bit = SPEC["RATE_FRAC_BITS"], 1 << SPEC["ARG0_VALID_BIT"]
        split = cfg["split"]
        cycles += self._kernel("OP_WRITE", (top | valid_bit, t_x, t_y, (t_err * split) >> frac), cfg)
        cycles += self._kernel("OP_WRITE", (mate | valid_bit, m_x, m_y, (m_err * split) >> frac), cfg)
        cycles += self._kernel("OP_WRITE", (new | valid_bit, (t_x + m_x) >> 1, (t_y + m_y) >> 1, 0), cfg)
        cycles += 1 + self.seq.command(SPLIT, node_a=top, node_b=mate, node_c=new)
        self.outcomes["reuse" if new in self.free else "new"] += 1
        self.free.discard(new)
        if new == self.n_cur:
            self.n_cur += 1
        self.inserted[-1] = new
        return cycles + 1 + SPEC["LOOP_INS_END"]

    def _write_back(self, cfg: dict[str, int]) -> list[int]:
        """The node and edge tables and the tail, pipelined as gng_loop_core does it: each slot's kernel
        READ starts with the previous slot's first word, each row's adjacency READ (past the idle
        sequencer) with the previous row taken (ADJ_READ_CYCLES after its READ at the earliest), row 0's
        with the last slot's first word.
        Times are working cycles (`t0` the first READ's start), so TREADY pauses change none of them."""
        out = []
        n = self.n_cur
        kern = self.kernel
        for slot in range(n):
            kern.execute(SPEC["OP_READ"] << SPEC["CMD_OP_LSB"], (slot, 0, 0, 0), self._cfg(cfg))
            out += [(kern.res_valid << SPEC["LOOP_NODE_VALID_BIT"]) | kern.res_x, kern.res_y, kern.res_err]
        words, period = SPEC["LOOP_NODE_WORDS"], SPEC["ADJ_READ_CYCLES"]
        t0 = self.cycles + SPEC["LOOP_NODE_OVERHEAD"]  # slot 0's result, a slot's time later its first word
        issue = t0 + words * n - 1   # row 0's READ: with the last slot's first word
        t = t0 + words * (n + 1)     # the rows' first cycle: the last slot's words out
        edges = 0
        for row in range(n):
            self.seq.adj.execute(READ, row, 0, 0)  # straight to the adjacency, ADJ_READ_CYCLES
            cap = max(t, issue + period)  # row taken, the next row's READ started
            issue = cap
            valid, nb, age = self.seq.adj.res
            row_edges = [j for j in range(self.deg) if valid[j] and nb[j] > row]
            out += [edge_word(row, int(nb[j]), int(age[j])) for j in row_edges]
            edges += len(row_edges)
            t = cap + 1 + SPEC["LOOP_EDGE_CYCLES"] * len(row_edges)  # the cycle its last word is taken
        dsum = (self.kernel.dsum - self.dsum_base) % (1 << SPEC["DSUM_BITS"])
        out += [self.n_upd & SPEC["WORD_MASK"], dsum & SPEC["WORD_MASK"], dsum >> SPEC["WORD_BITS"], kern.gain,
                END_WORD | edges]
        # the tail's first word loaded in cycle t, each next as the last is taken
        self.cycles = t + 1 + SPEC["LOOP_STAT_WORDS"] + SPEC["LOOP_END_CYCLES"]
        self.in_epoch = False
        return out
