"""Bit-accurate Numba model of hw/rtl/gng_kernel.v: the same memory contents, results and cycle counts.

The RTL is the definition; this module restates it node by node (the RTL's lane and row order does not
matter because every key is unique: ties in distance go to the lower node index).

Errors are stored against a lazy global gain (hw/gng_spec.toml GAIN_*): a node holds e' = E * H, H in
[1, 4) (Q2.30), so NeuPy's decay of every error, E *= decay, is H *= 1 / decay, one product a sweep
instead of one a node. A decay sweep that finds H >= 2 at its start halves H and shifts every e' right by
one (renormalisation, at most one a sweep: H < 2 * INV_DECAY < 4 afterwards); the product follows. The
arg-max and insertion's split compare and scale e' (one H for all); the driver decodes E = e' / H.
A search's winner error add (E += floor(sqrt(dist2))) is e' += floor(root * H), H of its search sweep
(after that sweep's decay step, before the next: NeuPy adds before it decays). It is not a
read-modify-write after the search: it is a pending add, applied by a later sweep's stage C when that
sweep reads the winner's row: the first non-search sweep after the search (insertion, flush), else the
second search sweep after it. Its frame is that of its search; every renormalisation since (the applying
sweep's included, nr of them, at most 2) shifts it as it shifts e', so the sweep stores
(e' >> s) + (value >> nr), saturating, s the sweep's own shift. At most two adds are pending.
A search sweep may run before all marks of the previous sample are known (gng_loop_core's early start):
kills pushed as `late` go to a second list the sweep does not apply. Its result waits until `hold` ends
(the sequencer's update finished); if its winner or second is a late kill the result is void and a
replay pass searches again applying only the late kills (no moves, no decay, no adds: the first pass
applied those); otherwise the late kills stay in the list for the next sweep. Exact: a late-killed node
has no edges, so it is never moved nor a neighbour; if it is neither winner nor second, removing it
changes neither, and the search sweep's arg-max is not used.
A search sweep started from the last search's release (gng_loop_core's auto start) has its first row read
with that release (row0_go: the release is its finish's, two rows) or a cycle before it (pre_go: the
release known a cycle ahead, three rows at least), its lanes one or two cycles shorter; pre_go's row 0 is
read before the winner is final, so a pending winner in row 0 is not masked and counts as a late move in
the stale check.
"""
from __future__ import annotations

import numba
import numpy as np

from discmahn_models.spec import SPEC

COORD_MASK = SPEC["COORD_MAX"]
ERR_MAX = SPEC["ERR_MAX"]
FRAC = SPEC["COORD_FRAC_BITS"]
SFRAC = SPEC["SEARCH_FRAC_BITS"]
SSHIFT = SPEC["SEARCH_SHIFT"]
RFRAC = SPEC["RATE_FRAC_BITS"]
GFRAC = SPEC["GAIN_FRAC_BITS"]
GAIN_ONE = SPEC["GAIN_ONE"]
DSUM_MASK = (1 << SPEC["DSUM_BITS"]) - 1
RES_FOUND = 1 << SPEC["RES_FOUND_BIT"]
FIXUP_MAX = SPEC["DEG_MAX"] + 1  # the nodes a sweep moves: the winner's neighbours and the winner
FIXUP_RW = SPEC["FIXUP_PIPE"] - 2  # the fix-up unit's stages from its read to its write (gng_kernel's U_RW,
#   which it checks against FIXUP_PIPE)


def tree_levels(lanes: int) -> int:
    """The lane tree's pipeline cycles, one a level: four-way leaves (SWEEP_LEAF_LANES) under a binary
    tree from 2 * SWEEP_LEAF_LANES lanes on, else binary with one level at least (gng_kernel pads L = 1
    with a neutral leaf, so the running merge always has the root's registered children)."""
    log2 = lanes.bit_length() - 1
    leaf = SPEC["SWEEP_LEAF_LANES"]
    return log2 - (leaf.bit_length() - 1) + 1 if lanes >= 2 * leaf else max(1, log2)


@numba.njit(cache=True)
def isqrt(value: int) -> int:
    """floor(sqrt(value)) for value < 2**53, as the RTL's restoring square root computes it."""
    root = int(np.sqrt(np.float64(value)))
    while root * root > value:
        root -= 1
    while (root + 1) * (root + 1) <= value:
        root += 1
    return root


@numba.njit(cache=True)
def move_toward(coord: int, target: int, rate: int) -> int:
    """coord + round_half_up((target - coord) * rate / 2**16), wrapped to the coordinate width."""
    delta = ((target - coord) * rate + (1 << (RFRAC - 1))) >> RFRAC
    return (coord + delta) & COORD_MASK


@numba.njit(cache=True)
def sweep(x, y, e, v, n_slots, list_idx, list_kill, list_len, win_pend, win_idx,
          prev_x, prev_y, rate_win, rate_neigh, shift, smp_x, smp_y, add_idx, add_val, n_add):
    """One sweep over slots 0..n_slots-1: apply marks, the previous winner's move, the renormalising shift
    of every error (`shift`), the pending error adds (after the shift, saturating; a kill wins); search;
    arg-max.

    Returns (found2, winner, second, winner_dist2, max_found, max_index, max_error).
    """
    best1 = -1
    best2 = -1
    d1 = 0
    d2 = 0
    max_i = -1
    max_e = 0
    px = prev_x << FRAC
    py = prev_y << FRAC
    sx = smp_x << SFRAC
    sy = smp_y << SFRAC
    for n in range(n_slots):
        is_n = False
        is_k = False
        for k in range(list_len):
            if list_idx[k] == n:
                if list_kill[k]:
                    is_k = True
                else:
                    is_n = True
        is_w = win_pend and n == win_idx
        if is_w or is_n:
            rate = rate_win if is_w else rate_neigh
            x[n] = move_toward(x[n], px, rate)
            y[n] = move_toward(y[n], py, rate)
        err = e[n]
        if is_k:
            err = 0
            v[n] = 0
        else:
            if shift:
                err >>= 1
            for a in range(n_add):
                if add_idx[a] == n:
                    err = min(err + add_val[a], ERR_MAX)
        e[n] = err
        if v[n] == 0:
            continue
        # the search runs on Q12.5: the node floored to 1/32 px, so each square is one 18x18 product;
        # the sum shifted back to dist2's Q25.16
        dx = sx - (x[n] >> SSHIFT)
        dy = sy - (y[n] >> SSHIFT)
        dist = (dx * dx + dy * dy) << (2 * SSHIFT)
        if best1 < 0 or dist < d1:
            best2, d2 = best1, d1
            best1, d1 = n, dist
        elif best2 < 0 or dist < d2:
            best2, d2 = n, dist
        if max_i < 0 or err > max_e:
            max_i, max_e = n, err
    return best2 >= 0, best1, best2, d1, max_i >= 0, max_i, max_e


@numba.njit(cache=True)
def lanes_pair(x, y, v, n_slots, skip, n_skip, smp_x, smp_y):
    """The lanes' own nearest two (an early sweep's, before the fix-up unit's merge) over the memories as
    they are before the sweep moves anything: every valid node but the `skip` ones (the nodes the lanes
    mask, the pending winner, and the nodes the sweep's list kills). Returns (first, second), -1 for none."""
    best1 = -1
    best2 = -1
    d1 = 0
    d2 = 0
    sx = smp_x << SFRAC
    sy = smp_y << SFRAC
    for n in range(n_slots):
        if v[n] == 0:
            continue
        masked = False
        for k in range(n_skip):
            if skip[k] == n:
                masked = True
        if masked:
            continue
        dx = sx - (x[n] >> SSHIFT)
        dy = sy - (y[n] >> SSHIFT)
        dist = dx * dx + dy * dy
        if best1 < 0 or dist < d1:
            best2, d2 = best1, d1
            best1, d1 = n, dist
        elif best2 < 0 or dist < d2:
            best2, d2 = n, dist
    return best1, best2


class KernelModel:
    """State of one gng_kernel instance (memories and registers) and its four commands."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"]):
        if lanes < 1 or lanes & (lanes - 1) or n_max % lanes or n_max & (n_max - 1):
            raise ValueError(f"lanes {lanes} and n_max {n_max} must be powers of two, lanes <= n_max")
        self.lanes, self.n_max, self.rows = lanes, n_max, n_max // lanes
        self.tree_levels = tree_levels(lanes)
        self.x = np.zeros(n_max, np.int64)
        self.y = np.zeros(n_max, np.int64)
        self.e = np.zeros(n_max, np.int64)
        self.v = np.zeros(n_max, np.int64)
        self.list_idx = np.zeros(SPEC["LIST_MAX"], np.int64)
        self.list_kill = np.zeros(SPEC["LIST_MAX"], np.int64)
        self.late: list[int] = []
        # the benches' coverage of the fix-up unit (kept across resets): sweeps whose length the unit set,
        # sweeps moving FIXUP_MAX nodes, sweeps with the pending winner and moved nodes in lanes 0 and
        # L - 1 all in one row, first-pass results whose winner or second the sweep moved; early sweeps
        # replayed for a stale late move in the lanes' pair, and those whose unit set the length (the
        # replay's first row read a few cycles after the unit's last write-back)
        self.fixup_cover = {"bound": 0, "full": 0, "crowded": 0, "moved_won": 0, "moved_second": 0,
                            "stale": 0, "stale_close": 0}
        # results that waited for the hold (the last update, the root unit) beyond the check: count, cycles
        self.held = [0, 0]
        # search sweeps whose first row was read in the release's cycle (row0_go), of them with the
        # pending winner in row 0 (masked from that read on) and applying an add there; those whose row 0
        # was read a cycle before the release (pre_go), of them with the pending winner in row 0
        # (unmasked), and with it in the lanes' pair (stale: replayed)
        self.row0_cover = dict.fromkeys(("row0", "row0_winner", "row0_add", "pre", "pre_winner", "pre_stale"), 0)
        self.reset()

    def reset(self) -> None:
        """Synchronous reset: every register, not the node memories (they are block RAM)."""
        self.list_len = 0
        self.late = []
        self.late_moves: list[int] = []  # an early sweep's moves, pushed while it runs (the unit's alone)
        self.win_pend, self.win_idx = False, 0
        self.prev_x = self.prev_y = 0
        self.cycles = 0
        self.result_cycles = 0
        self.replayed = False
        # how the last search's result was released: at the hold's end, at its finish, or at a finish
        # known a cycle before (row0_go takes a finish's, pre_go one known ahead)
        self.release = "hold"
        self.res_win = self.res_max = self.res_maxerr = self.dsum = 0
        self.res_x = self.res_y = self.res_err = self.res_valid = 0
        self.gain = GAIN_ONE  # H, Q2.30
        # the benches' coverage of the renormalisation boundary: renormalising sweeps since reset, pending
        # adds applied by one, and applied adds by their renormalisations since their search (0, 1, 2)
        self.shifts = 0
        self.applied_on_shift = 0
        self.applied_by_nr = [0, 0, 0]
        # pending error adds, oldest first: [node, floor(root * H), renormalisations so far, seen by a
        # search start, the working cycle its value is ready (None: no clock kept)]
        self.adds: list[list] = []
        self.sqrt_free = 0  # the cycle the square root takes a value again (when a clock is kept)

    def push_marks(self, word: int, kill: bool, late: bool = False) -> bool:
        """Append up to MARKS_PER_WORD entries; False if the list overflowed (extra entries dropped).
        A late kill goes to the late list (gng_loop_core's early start), which never overflows: the loop
        checks 2 (DEG + 1) <= LIST_MAX at elaboration, and so does this model."""
        count = (word >> SPEC["MARK_COUNT_LSB"]) & 3
        bits = SPEC["MARK_ENTRY_BITS"]
        entries = [(word >> (p * bits)) & ((1 << bits) - 1) for p in range(min(count, SPEC["MARKS_PER_WORD"]))]
        if late:
            if kill:
                self.late += entries
                assert len(self.late) <= SPEC["LIST_MAX"], "late list overflow"
            else:
                self.late_moves += entries
            return True
        for p, slot in enumerate(entries):
            if self.list_len + p < SPEC["LIST_MAX"]:
                self.list_idx[self.list_len + p] = slot
                self.list_kill[self.list_len + p] = int(kill)
        total = self.list_len + count
        self.list_len = min(total, SPEC["LIST_MAX"])
        return total <= SPEC["LIST_MAX"]

    def moved_nodes(self) -> list[int]:
        """The nodes the next sweep moves, in the fix-up unit's order: the list's moves, then the pending
        winner. At most FIXUP_MAX = DEG_MAX + 1 (the winner's row and the winner), distinct and none of
        them killed by the same sweep (a node with edges is never isolated): the unit moves each once and
        keys it with its valid bit, which the sweep's kills then cannot change."""
        moves = [int(self.list_idx[k]) for k in range(self.list_len) if not self.list_kill[k]] + self.late_moves
        kills = {int(self.list_idx[k]) for k in range(self.list_len) if self.list_kill[k]}
        assert len(moves) <= FIXUP_MAX - 1, "more moves than DEG_MAX"
        nodes = moves + ([self.win_idx] if self.win_pend else [])
        assert len(set(nodes)) == len(nodes) and not kills & set(nodes), (nodes, kills)
        return nodes

    def _cover_fixup(self, moved: list[int], winner: int | None, bound: bool) -> None:
        cover, lanes = self.fixup_cover, self.lanes
        cover["bound"] += int(bound)
        cover["full"] += int(len(moved) == FIXUP_MAX)
        if winner is not None:
            row = [n % lanes for n in moved if n // lanes == winner // lanes]
            cover["crowded"] += int(lanes > 2 and 0 in row and lanes - 1 in row and len(row) >= 3)

    def sweep_rows(self, n_active: int) -> int:
        """Rows a sweep covers: ceil(clamp(n_active, 1, N_MAX) / LANES)."""
        n = min(max(n_active, 1), self.n_max)
        return (n + self.lanes - 1) // self.lanes

    def execute(self, cmd: int, args: tuple[int, int, int, int], cfg: dict[str, int],
                now: int | None = None, hold_until: int = 0, auto: bool = False, early: bool = False) -> int:
        """Run one command word; return its cycles, start to done. `cycles` is then the kernel's busy time
        (for a search on while its root unit runs: the root, its dsum add and its add's value),
        `result_cycles` start to the result strobe (`res_ready`; for any command but a search its done).
        `now` is the working cycle of the start (gng_loop_core keeps one; it checks that every pending
        add a sweep applies is ready by then), `hold_until` the first cycle of the command (its start is
        1) in which `hold` is low; `auto`: a search sweep started from the last search's release (auto_ok),
        whose first row is read early (row0_go, pre_go: see the module's docstring); `early`: an early
        start (gng_loop_core's `sw_early`, late marks pushed for it if any: the fix-up unit's gate, the
        stale check of its late moves and of a winner read unmasked)."""
        op = (cmd >> SPEC["CMD_OP_LSB"]) & ((1 << SPEC["CMD_OP_BITS"]) - 1)
        if op == SPEC["OP_SWEEP"]:
            return self._sweep(cmd, cfg, now, hold_until, auto, early)
        if op in (SPEC["OP_WRITE"], SPEC["OP_READ"]):
            self._node(op, args)
            cycles = SPEC["NODE_OP_CYCLES"]
        elif op == SPEC["OP_CLEAR"]:
            self._clear()
            cycles = self.rows + SPEC["CLEAR_OVERHEAD"]
        else:
            cycles = SPEC["NOP_CYCLES"]
        self.cycles = self.result_cycles = cycles
        return cycles

    def decay_step(self, inv_decay: int) -> bool:
        """A decay sweep's gain step: halve H if it is 2 or more (the sweep then shifts every error), then
        H = floor(H * INV_DECAY), INV_DECAY in [1, 2) (Q2.30). Returns whether the sweep shifts."""
        assert GAIN_ONE <= inv_decay < 2 * GAIN_ONE and GAIN_ONE <= self.gain < 4 * GAIN_ONE, (inv_decay, self.gain)
        shift = self.gain >= 2 * GAIN_ONE
        self.gain = ((self.gain >> int(shift)) * inv_decay) >> GFRAC
        self.shifts += int(shift)
        return shift

    def _pass(self, rows: int, list_idx, list_kill, list_len: int, win_pend: bool, shift: bool,
              adds: list[tuple[int, int]], cfg: dict[str, int], smp_x: int, smp_y: int) -> tuple:
        add_idx = np.array([a for a, _ in adds] + [-1], np.int64)
        add_val = np.array([v for _, v in adds] + [0], np.int64)
        return sweep(self.x, self.y, self.e, self.v, rows * self.lanes, list_idx, list_kill, list_len,
                     win_pend, self.win_idx, self.prev_x, self.prev_y, cfg["rate_win"], cfg["rate_neigh"],
                     shift, smp_x, smp_y, add_idx, add_val, len(adds))

    def _sweep(self, cmd: int, cfg: dict[str, int], now: int | None, hold_until: int, auto: bool,
               early: bool) -> int:
        smask = SPEC["SAMPLE_MAX"]
        smp_x = (cmd >> SPEC["CMD_X_LSB"]) & smask
        smp_y = (cmd >> SPEC["CMD_Y_LSB"]) & smask
        search = bool(cmd >> SPEC["CMD_SEARCH_BIT"] & 1)
        do_decay = bool(cmd >> SPEC["CMD_DECAY_BIT"] & 1)
        rows = self.sweep_rows(cfg["n_active"])
        shift = self.decay_step(cfg["inv_decay"]) if do_decay else False
        # the pending adds this pass applies: all for a plain sweep, those a search start has seen for a
        # search; every pending add counts the pass's renormalisation
        applied = [a for a in self.adds if not search or a[3]]
        for a in self.adds:
            a[2] += int(shift)
            assert a[2] <= 2, "a pending add older than two renormalisations"
            a[3] = True
        # an applied add whose values are not ready yet holds the start (S_RWAIT: counted by the loop,
        # not by the kernel's own count)
        rwait = 0 if now is None else max([0] + [a[4] - now for a in applied])
        # an auto start's row 0 read with the release (row0_go: two rows) or a cycle before it (pre_go:
        # the release known a cycle ahead, the adds in by then, three rows at least)
        pre = auto and self.release == "ahead" and rows >= 3 and (now is None or all(a[4] < now for a in applied))
        row0 = auto and self.release != "hold" and rwait == 0 and rows == 2
        if now is not None:
            now, hold_until = now + rwait, hold_until - rwait
        self.adds = [a for a in self.adds if all(a is not b for b in applied)]
        self.applied_on_shift += len(applied) if shift else 0
        for a in applied:
            self.applied_by_nr[a[2]] += 1
        moved = self.moved_nodes()
        winner = self.win_idx if self.win_pend else None
        winner_row0 = winner is not None and winner < self.lanes
        late_moves, self.late_moves = self.late_moves, []
        lanes_hit = False
        # pre_go reads row 0 before the winner is final: a pending winner there is not masked (w0)
        w0 = pre and winner_row0
        if early and (late_moves or w0):  # the lanes read the late moves' old positions: stale in their pair?
            stale = late_moves + ([winner] if w0 else [])
            skip = [int(self.list_idx[k]) for k in range(self.list_len)] + ([winner] if winner is not None and not w0 else [])
            pair = lanes_pair(self.x, self.y, self.v, rows * self.lanes, np.array(skip + [-1], np.int64),
                              len(skip), smp_x, smp_y)
            lanes_hit = any(n >= 0 and n in stale for n in pair)
            self.row0_cover["pre_stale"] += int(w0 and winner in pair)
        # the list's marks and the late moves (the fix-up unit's alone) applied alike: the same moves
        lidx = np.concatenate((self.list_idx[:self.list_len], np.array(late_moves, np.int64)))
        lkill = np.concatenate((self.list_kill[:self.list_len], np.zeros(len(late_moves), np.int64)))
        found2, win, sec, wd2, mfound, midx, merr = self._pass(
            rows, lidx, lkill, len(lidx), self.win_pend, shift,
            [(a[0], a[1] >> a[2]) for a in applied], cfg, smp_x, smp_y)
        if search and found2:
            self.fixup_cover["moved_won"] += int(win in moved)
            self.fixup_cover["moved_second"] += int(sec in moved)
        self.res_max = (RES_FOUND | midx) if mfound else 0
        self.res_maxerr = merr if mfound else 0
        self.list_len = 0
        self.win_pend = False
        # the lanes' rows and tree, or the fix-up unit's serial pipeline (one moved node a cycle) if later,
        # which starts with the sweep's start, while S_RWAIT holds the rows back
        # (an early sweep's unit starts at its gate, counted from its first row)
        lanes = rows + SPEC["SWEEP_PIPE"] + self.tree_levels
        cover = self.row0_cover
        cover["row0"] += int(row0)
        cover["row0_winner"] += int(row0 and winner_row0)
        cover["row0_add"] += int(row0 and any(a[0] < self.lanes for a in applied))
        cover["pre"] += int(pre)
        cover["pre_winner"] += int(w0)
        first = lanes - (2 if pre else int(row0))  # the first pass's rows sooner (a replay's are not)
        if early:
            fixup = max(rows - 1 - FIXUP_RW, SPEC["FIXUP_EARLY_GATE"]) + len(moved) + SPEC["FIXUP_PIPE"] if moved else 0
        else:
            fixup = len(moved) + SPEC["FIXUP_PIPE"] - rwait if moved else 0
        pipe = max(first, fixup)
        self._cover_fixup(moved, winner, fixup > first)
        self.fixup_cover["stale"] += int(lanes_hit)
        self.fixup_cover["stale_close"] += int(lanes_hit and fixup >= first)
        self.replayed = False
        if not search:
            self.cycles = self.result_cycles = pipe + SPEC["SWEEP_OVERHEAD"] + rwait
            return self.result_cycles
        result = pipe + SPEC["SEARCH_RESULT_OVERHEAD"]
        # the result waits (S_HOLD) for the hold, for the late kills' check, and for the root unit to be
        # free (the last root and its add's values, when a clock is kept)
        if now is not None:
            hold_until = max(hold_until, self.sqrt_free - now + 1)
        # released at the finish (not the hold's end), and known a cycle ahead (a replay's finish, or
        # nothing holding it a cycle before), unless it waits for the hold and is not replayed
        self.release = "ahead" if hold_until <= result - 1 or (early and lanes_hit) else "finish"
        if early and lanes_hit and not (self.late or hold_until > result):  # replayed at the finish
            self.replayed = True
            found2, win, sec, wd2, _, _, _ = self._pass(
                rows, self.list_idx, self.list_kill, 0, False, False, [], cfg, smp_x, smp_y)
            result += lanes + SPEC["REPLAY_OVERHEAD"]
        elif self.late or hold_until > result:
            waited = max(0, hold_until - result - SPEC["HOLD_MIN_CYCLES"])
            self.held[0] += int(waited > 0)
            self.held[1] += waited
            result = max(result + SPEC["HOLD_MIN_CYCLES"], hold_until)
            late = self.late
            self.late = []
            self.list_idx[:len(late)] = late
            self.list_kill[:len(late)] = 1
            self.list_len = len(late)
            self.release = "hold"
            if lanes_hit or found2 and (win in late or sec in late):  # void: the replay pass, the late kills only
                self.replayed = True
                found2, win, sec, wd2, _, _, _ = self._pass(
                    rows, self.list_idx, self.list_kill, self.list_len, False, False, [], cfg, smp_x, smp_y)
                self.list_len = 0
                self.release = "ahead"  # the replay's own finish
                result += lanes + SPEC["REPLAY_OVERHEAD"]  # no moves
        self.result_cycles = result + rwait
        # the kernel's count runs on while the root unit does (the MMIO host waits for both)
        self.cycles = self.result_cycles + (SPEC["SQRT_CYCLES"] + SPEC["ADD_READY_CYCLES"] - 1 if found2 else 1)
        if not found2:
            self.res_win = 0
            return result + rwait + 1
        skip = wd2 < cfg["min_dist2"]
        self.res_win = RES_FOUND | (sec << SPEC["RES_SECOND_LSB"]) | (int(skip) << SPEC["RES_SKIP_BIT"]) | win
        # the root in the background, from the result on: the distance sum, and the winner's pending add
        root = isqrt(wd2)
        self.dsum = (self.dsum + root) & DSUM_MASK
        at = None if now is None else now + result - 1
        ready = None if at is None else at + SPEC["SQRT_CYCLES"] + SPEC["ADD_READY_CYCLES"]
        if ready is not None:
            self.sqrt_free = ready
        if not skip:  # the winner's move in the next sweep, with the neighbours'; its error add later
            self.adds.append([win, (root * self.gain) >> GFRAC, 0, False, ready])
            assert len(self.adds) <= 2, "more than two pending adds"
            self.win_pend, self.win_idx = True, win
            self.prev_x, self.prev_y = smp_x, smp_y
        return result + rwait + 1

    def _node(self, op: int, args: tuple[int, int, int, int]) -> None:
        idx = args[0] & (self.n_max - 1)
        if op == SPEC["OP_WRITE"]:
            self.x[idx] = args[1] & COORD_MASK
            self.y[idx] = args[2] & COORD_MASK
            self.e[idx] = args[3] & ERR_MAX
            self.v[idx] = (args[0] >> SPEC["ARG0_VALID_BIT"]) & 1
        else:
            self.res_x, self.res_y = int(self.x[idx]), int(self.y[idx])
            self.res_err, self.res_valid = int(self.e[idx]), int(self.v[idx])

    def _clear(self) -> None:
        for mem in (self.x, self.y, self.e, self.v):
            mem[:] = 0
        self.list_len = 0
        self.late = []
        self.late_moves = []
        self.adds = []
        self.win_pend = False
        self.gain = GAIN_ONE
        self.dsum = 0
        self.prev_x = self.prev_y = 0
