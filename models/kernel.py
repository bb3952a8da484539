"""Bit-accurate Numba model of hw/rtl/gng_kernel.v: the same memory contents, results and cycle counts.

The RTL is the definition; this module restates it node by node (the RTL's lane and row order does not
matter because every key is unique: ties in distance go to the lower node index).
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
DSUM_MASK = (1 << SPEC["DSUM_BITS"]) - 1
RES_FOUND = 1 << SPEC["RES_FOUND_BIT"]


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
          prev_x, prev_y, rate_win, rate_neigh, decay, do_decay, smp_x, smp_y):
    """One sweep over slots 0..n_slots-1: apply marks, the previous winner's move, decay; search; arg-max.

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
        elif do_decay:
            err = ((err * decay) >> RFRAC) & ERR_MAX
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


class KernelModel:
    """State of one gng_kernel instance (memories and registers) and its four commands."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"]):
        if lanes < 1 or lanes & (lanes - 1) or n_max % lanes or n_max & (n_max - 1):
            raise ValueError(f"lanes {lanes} and n_max {n_max} must be powers of two, lanes <= n_max")
        self.lanes, self.n_max, self.rows = lanes, n_max, n_max // lanes
        self.tree_levels = lanes.bit_length() - 1  # one pipeline cycle per level of the lane tree
        self.x = np.zeros(n_max, np.int64)
        self.y = np.zeros(n_max, np.int64)
        self.e = np.zeros(n_max, np.int64)
        self.v = np.zeros(n_max, np.int64)
        self.list_idx = np.zeros(SPEC["LIST_MAX"], np.int64)
        self.list_kill = np.zeros(SPEC["LIST_MAX"], np.int64)
        self.reset()

    def reset(self) -> None:
        """Synchronous reset: every register, not the node memories (they are block RAM)."""
        self.list_len = 0
        self.win_pend, self.win_idx = False, 0
        self.prev_x = self.prev_y = 0
        self.cycles = 0
        self.result_cycles = 0
        self.res_win = self.res_max = self.res_maxerr = self.dsum = 0
        self.res_x = self.res_y = self.res_err = self.res_valid = 0

    def push_marks(self, word: int, kill: bool) -> bool:
        """Append up to MARKS_PER_WORD entries; False if the list overflowed (extra entries dropped)."""
        count = (word >> SPEC["MARK_COUNT_LSB"]) & 3
        bits = SPEC["MARK_ENTRY_BITS"]
        for p in range(min(count, SPEC["MARKS_PER_WORD"])):
            if self.list_len + p < SPEC["LIST_MAX"]:
                self.list_idx[self.list_len + p] = (word >> (p * bits)) & ((1 << bits) - 1)
                self.list_kill[self.list_len + p] = int(kill)
        total = self.list_len + count
        self.list_len = min(total, SPEC["LIST_MAX"])
        return total <= SPEC["LIST_MAX"]

    def sweep_rows(self, n_active: int) -> int:
        """Rows a sweep covers: ceil(clamp(n_active, 1, N_MAX) / LANES)."""
        n = min(max(n_active, 1), self.n_max)
        return (n + self.lanes - 1) // self.lanes

    def execute(self, cmd: int, args: tuple[int, int, int, int], cfg: dict[str, int]) -> int:
        """Run one command word; return its cycle count, start to done (also kept in self.cycles).
        `result_cycles` is then start to the result strobe (`res_ready`): for a search sweep the cycle
        its RES_WIN is there, before the square root and the winner's error add that it keeps busy
        for; for any other command its done."""
        op = (cmd >> SPEC["CMD_OP_LSB"]) & ((1 << SPEC["CMD_OP_BITS"]) - 1)
        if op == SPEC["OP_SWEEP"]:
            cycles = self._sweep(cmd, cfg)
        elif op in (SPEC["OP_WRITE"], SPEC["OP_READ"]):
            self._node(op, args)
            cycles = SPEC["NODE_OP_CYCLES"]
        elif op == SPEC["OP_CLEAR"]:
            self._clear()
            cycles = self.rows + SPEC["CLEAR_OVERHEAD"]
        else:
            cycles = SPEC["NOP_CYCLES"]
        self.cycles = cycles
        if op != SPEC["OP_SWEEP"]:
            self.result_cycles = cycles
        return cycles

    def _sweep(self, cmd: int, cfg: dict[str, int]) -> int:
        smask = SPEC["SAMPLE_MAX"]
        smp_x = (cmd >> SPEC["CMD_X_LSB"]) & smask
        smp_y = (cmd >> SPEC["CMD_Y_LSB"]) & smask
        search = bool(cmd >> SPEC["CMD_SEARCH_BIT"] & 1)
        rows = self.sweep_rows(cfg["n_active"])
        found2, win, sec, wd2, mfound, midx, merr = sweep(
            self.x, self.y, self.e, self.v, rows * self.lanes, self.list_idx, self.list_kill,
            self.list_len, self.win_pend, self.win_idx, self.prev_x, self.prev_y,
            cfg["rate_win"], cfg["rate_neigh"], cfg["decay"], bool(cmd >> SPEC["CMD_DECAY_BIT"] & 1),
            smp_x, smp_y)
        self.res_max = (RES_FOUND | midx) if mfound else 0
        self.res_maxerr = merr if mfound else 0
        self.list_len = 0
        self.win_pend = False
        cycles = rows + SPEC["SWEEP_PIPE"] + self.tree_levels + SPEC["SWEEP_OVERHEAD"]
        self.result_cycles = cycles
        if not search:
            return cycles
        self.result_cycles = rows + SPEC["SWEEP_PIPE"] + self.tree_levels + SPEC["SEARCH_RESULT_OVERHEAD"]
        if not found2:
            self.res_win = 0
            return cycles
        skip = wd2 < cfg["min_dist2"]
        self.res_win = RES_FOUND | (sec << SPEC["RES_SECOND_LSB"]) | (int(skip) << SPEC["RES_SKIP_BIT"]) | win
        root = isqrt(wd2)
        self.dsum = (self.dsum + root) & DSUM_MASK
        if not skip:  # the winner's error now; its move in the next sweep, with the neighbours'
            self.e[win] = min(self.e[win] + root, ERR_MAX)
            self.win_pend, self.win_idx = True, win
            self.prev_x, self.prev_y = smp_x, smp_y
        return cycles + SPEC["SQRT_CYCLES"] + SPEC["SEARCH_EXTRA"]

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
        self.win_pend = False
        self.dsum = 0
        self.prev_x = self.prev_y = 0
