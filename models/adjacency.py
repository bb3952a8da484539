"""Numba model of hw/rtl/gng_adjacency.v: the on-chip adjacency (rows of DEG_MAX {valid, neighbour, age}
entries, each edge in both endpoints' rows), its UPDATE / SPLIT / READ / CLEAR commands, results and cycle
counts.

It is written from the edge rules (see the RTL's header), not from the RTL's structure.
"""
from __future__ import annotations

import numba
import numpy as np

from discmahn_models.spec import SPEC

AGE_TOP = (1 << SPEC["AGE_BITS"]) - 1
NONE, SET, REMOVE, INSERT = 0, 1, 2, 3


@numba.njit(cache=True)
def _oldest(ages):
    """Entry with the largest age, the lowest one among equals."""
    best = 0
    for j in range(1, len(ages)):
        if ages[j] > ages[best]:
            best = j
    return best


@numba.njit(cache=True)
def update(valid, nb, age, a, b, max_age, iso, iso_node):
    """UPDATE(a, b, max_age) on the tables valid/nb/age [N_MAX, DEG]; iso/iso_node [DEG + 2] get, per task,
    whether its node lost its last edge. The tables are changed in place; returns the tasks the RTL
    issues (a's valid entries, and b's row unless (a, b) existed) and whether the last one (the edge b's
    full row dropped) runs too: the update's cycle count follows from them.

    The cpu GNG's order (sw/discmahn/gng/cpu.py, NeuPy's): (a, b) set to age 0, then each edge of a
    removed if its age >= max_age, else aged by one; so (a, b) ends at age 1, or is gone under
    max_age = 0 (and b, left without edges, is reported like any other isolated node)."""
    deg = valid.shape[1]
    iso[:] = 0
    iso_node[:] = 0
    old_v = valid[a].copy()
    old_n = nb[a].copy()
    g1 = np.zeros(deg, np.int64)
    found = False
    for j in range(deg):
        if old_v[j] and old_n[j] == b:
            g1[j] = 1
            found = True
        else:
            g1[j] = min(age[a, j] + 1, AGE_TOP)
    keep = np.zeros(deg, np.bool_)
    for j in range(deg):
        keep[j] = old_v[j] and g1[j] <= max_age
    free = -1
    for j in range(deg):
        if not keep[j]:
            free = j
            break
    drop = -1
    link = not found and max_age > 0
    if link and free < 0:
        drop = _oldest(g1)
    for j in range(deg):
        valid[a, j] = 1 if keep[j] else 0
        nb[a, j] = old_n[j] if keep[j] else 0
        age[a, j] = g1[j] if keep[j] else 0
    if link:
        slot = free if free >= 0 else drop
        valid[a, slot], nb[a, slot], age[a, slot] = 1, b, 1
    # the tasks, in the RTL's order
    for j in range(deg):
        if not old_v[j]:
            continue
        n = old_n[j]
        removed = not keep[j] or j == drop
        for i in range(deg):
            if valid[n, i] and nb[n, i] == a:
                if removed:
                    valid[n, i] = 0
                else:
                    age[n, i] = g1[j]
        if removed and valid[n].sum() == 0:
            iso[j], iso_node[j] = 1, n
    if not found and not link and valid[b].sum() == 0:
        iso[deg], iso_node[deg] = 1, b
    if link:
        slot = -1
        for i in range(deg):
            if not valid[b, i]:
                slot = i
                break
        dropped = -1
        if slot < 0:
            slot = _oldest(age[b])
            dropped = nb[b, slot]
        valid[b, slot], nb[b, slot], age[b, slot] = 1, a, 1
        if dropped >= 0:
            for i in range(deg):
                if valid[dropped, i] and nb[dropped, i] == b:
                    valid[dropped, i] = 0
            if valid[dropped].sum() == 0:
                iso[deg + 1], iso_node[deg + 1] = 1, dropped
        return int(old_v.sum()) + int(not found), dropped >= 0
    return int(old_v.sum()) + int(not found), False


@numba.njit(cache=True)
def split(valid, nb, age, a, b, c):
    """SPLIT(a, b, c), an insertion's edge split: (a, b) becomes (a, c) and (b, c), both at age 0, each
    in the entry the old edge held (so no degree changes); row c is entries 0 and 1, {a, 0}, {b, 0}."""
    for n, other in ((a, b), (b, a)):
        for j in range(valid.shape[1]):
            if valid[n, j] and nb[n, j] == other:
                nb[n, j], age[n, j] = c, 0
    valid[c, :], nb[c, :], age[c, :] = 0, 0, 0
    valid[c, 0], nb[c, 0] = 1, a
    valid[c, 1], nb[c, 1] = 1, b


class AdjacencyModel:
    """State of one gng_adjacency instance and its commands; results as the RTL's outputs."""

    def __init__(self, n_max: int = SPEC["N_MAX"], deg: int = SPEC["DEG_MAX"]):
        if n_max < 4 or n_max & (n_max - 1) or not 2 <= deg <= 16:
            raise ValueError(f"n_max {n_max} must be a power of two >= 4 and deg {deg} in 2..16")
        self.n_max, self.deg = n_max, deg
        self.valid = np.zeros((n_max, deg), np.int64)
        self.nb = np.zeros((n_max, deg), np.int64)
        self.age = np.zeros((n_max, deg), np.int64)
        self.iso = np.zeros(deg + 2, np.int64)
        self.iso_node = np.zeros(deg + 2, np.int64)
        self.reset()

    def reset(self) -> None:
        """Registers cleared, rows kept (block RAM)."""
        self.res = (np.zeros(self.deg, np.int64),) * 3
        self.iso[:] = 0
        self.iso_node[:] = 0
        self.cycles = 0

    def execute(self, op: int, a: int, b: int, max_age: int, c: int = 0) -> int:
        """One command; returns its cycle count, start to done (also kept in self.cycles)."""
        a &= self.n_max - 1
        b &= self.n_max - 1
        c &= self.n_max - 1
        if op == SPEC["ADJ_OP_UPDATE"]:
            if a == b:
                raise ValueError("UPDATE needs two different nodes")
            tasks, last = update(self.valid, self.nb, self.age, a, b, max_age & AGE_TOP, self.iso, self.iso_node)
            cycles = SPEC["ADJ_TASK_CYCLES"] * tasks + SPEC["ADJ_UPDATE_OVERHEAD"] + SPEC["ADJ_DROP_CYCLES"] * last
            self.res = (self.valid[a].copy(), self.nb[a].copy(), self.age[a].copy())
        elif op == SPEC["ADJ_OP_SPLIT"]:
            if len({a, b, c}) < 3:
                raise ValueError("SPLIT needs three different nodes")
            split(self.valid, self.nb, self.age, a, b, c)
            cycles = SPEC["ADJ_SPLIT_CYCLES"]
        elif op == SPEC["ADJ_OP_READ"]:
            self.res = (self.valid[a].copy(), self.nb[a].copy(), self.age[a].copy())
            cycles = SPEC["ADJ_READ_CYCLES"]
        elif op == SPEC["ADJ_OP_CLEAR"]:
            for t in (self.valid, self.nb, self.age):
                t[:] = 0
            cycles = self.n_max + 2
        else:
            cycles = SPEC["NOP_CYCLES"]
        self.cycles = cycles
        return cycles

    def edges(self) -> set[tuple[int, int, int]]:
        """Every edge (a < b, age) as both rows hold it; raises if the two copies disagree."""
        seen: dict[tuple[int, int], int] = {}
        for n in range(self.n_max):
            for j in range(self.deg):
                if self.valid[n, j]:
                    key = (min(n, int(self.nb[n, j])), max(n, int(self.nb[n, j])))
                    if key in seen and seen[key] != self.age[n, j]:
                        raise AssertionError(f"edge {key}: ages {seen[key]} and {self.age[n, j]}")
                    seen[key] = int(self.age[n, j])
        return {(k[0], k[1], v) for k, v in seen.items()}
