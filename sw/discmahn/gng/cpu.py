"""The float GNG backend: NeuPy's GrowingNeuralGas update rule, compiled with Numba.

One `train_epoch` call runs NeuPy's `one_training_update` over the samples in the order given.
Where this departs from NeuPy, and why:
- Nearest-two search uses a uniform grid over the samples' bounding box (rings of cells, stopping
  once no unvisited cell can hold a closer node) instead of NeuPy's brute-force argsort: the same
  two nodes, in O(1) per sample instead of O(nodes). Ties go to the lower node index (NeuPy's
  argsort is not stable, so its tie order is unspecified).
- Errors decay lazily: a global scale absorbs `error_decay_rate` each sample and is folded back into
  the stored errors before it underflows. Same values up to float rounding, O(1) instead of O(nodes).
- `min_distance_for_update` is compared with the distance; NeuPy squares the threshold and then
  compares it with the unsquared distance (a bug; the default 0.0 makes both agree).
- A largest-error node without neighbours skips the insertion, where NeuPy would raise. It
  happens when every edge of that node has aged out, e.g. with n_start_nodes=3 and a node
  inserted every update (the new node's edges go to its parents, whose other edges age away).
- Arithmetic is float64 where NeuPy computes in float32: positions agree within 5e-5 px over 20
  epochs on the paper subview, but a near-tie between two nodes' distances can resolve the other
  way, after which the graphs differ.
- Start nodes are distinct samples (the estimator draws them without replacement).
Node order is NeuPy's: creation order, removed nodes dropped, new nodes appended.

Speed: every array a helper receives costs Numba an atomic reference-count increment and
decrement, even when inlined. In the per-neighbour loop these took 60 % of the time, so the grid
geometry travels as a tuple of scalars and the cell check happens in the loop itself.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from discmahn.gng.params import GngParams, GngState

MAX_DEGREE = 64  # edges per node; GNG in 2-D keeps about 6, a dense burst stays far below this
_RENORMALISE_BELOW = 1e-200  # fold the lazy decay scale back into the errors below this


class CpuBackend:
    """Float64 GNG on the CPU; the reference every other backend is compared against."""

    name = "cpu"

    def train_epoch(self, state: GngState, samples: np.ndarray, params: GngParams) -> tuple[GngState, float]:
        samples = np.ascontiguousarray(samples, dtype=np.float64)
        k = len(state.weights)
        cap = max(2 * params.max_nodes, k + 2)
        w = np.zeros((cap, 2))
        err = np.zeros(cap)
        alive = np.zeros(cap, dtype=np.bool_)
        # adjacency rows are read only below deg[i], so they need no initial value
        nbr = np.empty((cap, MAX_DEGREE), dtype=np.int32)
        eid = np.empty((cap, MAX_DEGREE), dtype=np.int32)  # edge id of each adjacency slot
        ecap = cap * MAX_DEGREE // 8
        eage = np.zeros(ecap, dtype=np.int32)  # one age per edge, shared by both ends
        efree = np.arange(ecap - 1, -1, -1, dtype=np.int32)  # stack of unused edge ids
        etop = np.array([ecap], dtype=np.int64)
        deg = np.zeros(cap, dtype=np.int32)
        w[:k] = state.weights
        err[:k] = state.errors
        alive[:k] = True
        _load_edges(nbr, eid, eage, efree, etop, deg, np.ascontiguousarray(state.edges, dtype=np.int64))
        lo, hi = _extent(samples, w[:k])
        counters = np.array([k, state.n_updates], dtype=np.int64)
        total = _train(
            samples, w, err, alive, nbr, eid, eage, efree, etop, deg, counters, lo, hi,
            params.step, params.neighbour_step, params.max_edge_age, params.max_nodes,
            params.n_iter_before_neuron_added, params.after_split_error_decay_rate,
            params.error_decay_rate, params.min_distance_for_update,
        )
        return (_export(w, err, alive, nbr, eid, eage, deg, int(counters[0]), int(counters[1])),
                total / len(samples))

    def close(self) -> None:
        """Nothing to release."""


def _export(w, err, alive, nbr, eid, eage, deg, used: int, n_updates: int) -> GngState:
    """Compact live nodes (keeping their order) into a GngState."""
    live = np.flatnonzero(alive[:used])
    edges = _edge_list(alive, nbr, eid, eage, deg, used)
    return GngState(w[live].copy(), err[live].copy(), edges, n_updates)


@njit(cache=True)
def _load_edges(nbr, eid, eage, efree, etop, deg, edges):
    for e in range(edges.shape[0]):
        _add_edge(nbr, eid, eage, efree, etop, deg, edges[e, 0], edges[e, 1], edges[e, 2])


@njit(cache=True)
def _edge_list(alive, nbr, eid, eage, deg, used):
    """(E, 3) rows (i, j, age), i < j, in compacted indices, sorted."""
    remap = np.cumsum(alive[:used]) - 1
    n = 0
    for i in range(used):
        for d in range(deg[i]):
            if i < nbr[i, d]:
                n += 1
    out = np.empty((n, 3), dtype=np.int64)
    k = 0
    for i in range(used):
        for d in range(deg[i]):
            if i < nbr[i, d]:
                out[k, 0] = remap[i]
                out[k, 1] = remap[nbr[i, d]]
                out[k, 2] = eage[eid[i, d]]
                k += 1
    # rows are grouped by i already; order each group by j (one sort key: i * n + j)
    return out[np.argsort(out[:, 0] * (used + 1) + out[:, 1], kind="mergesort")]


@njit(cache=True)
def _extent(samples, w):
    """Bounding box of samples and nodes, one pixel of margin (axis-0 reductions are slow in NumPy)."""
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    for pts in (samples, w):
        for i in range(pts.shape[0]):
            for a in range(2):
                lo[a] = min(lo[a], pts[i, a])
                hi[a] = max(hi[a], pts[i, a])
    return lo - 1.0, hi + 1.0


@njit(cache=True, inline="always")
def _add_edge(nbr, eid, eage, efree, etop, deg, i, j, a):
    """Join i and j with age a, or reset the age of their edge to a."""
    for d in range(deg[i]):
        if nbr[i, d] == j:
            eage[eid[i, d]] = a
            return
    if deg[i] >= nbr.shape[1] or deg[j] >= nbr.shape[1] or etop[0] == 0:
        raise ValueError("GNG node degree exceeds MAX_DEGREE")
    etop[0] -= 1
    e = efree[etop[0]]
    eage[e] = a
    nbr[i, deg[i]] = j
    eid[i, deg[i]] = e
    deg[i] += 1
    nbr[j, deg[j]] = i
    eid[j, deg[j]] = e
    deg[j] += 1


@njit(cache=True, inline="always")
def _drop_half_edge(nbr, eid, deg, i, j):
    """Remove j from i's adjacency (swapping the last entry into its slot); returns the edge id."""
    for d in range(deg[i]):
        if nbr[i, d] == j:
            e = eid[i, d]
            last = deg[i] - 1
            nbr[i, d] = nbr[i, last]
            eid[i, d] = eid[i, last]
            deg[i] = last
            return e
    return -1


@njit(cache=True, inline="always")
def _drop_edge(nbr, eid, efree, etop, deg, i, j):
    e = _drop_half_edge(nbr, eid, deg, i, j)
    _drop_half_edge(nbr, eid, deg, j, i)
    efree[etop[0]] = e
    etop[0] += 1


@njit(cache=True, inline="always")
def _cell_xy(x, y, geo):
    """Grid column and row of a point; the one rule for nodes and samples alike.

    `geo` = (x0, y0, cell, 1 / cell, columns, rows): scalars only, so the hot loop passes no arrays
    to helpers (each array passed costs an atomic reference count increment and decrement)."""
    x0, y0, _, inv, gw, gh = geo
    cx = min(max(int((x - x0) * inv), 0), gw - 1)
    cy = min(max(int((y - y0) * inv), 0), gh - 1)
    return cx, cy


@njit(cache=True, inline="always")
def _cell_of(x, y, geo):
    cx, cy = _cell_xy(x, y, geo)
    columns = geo[4]
    return cy * columns + cx


@njit(cache=True, inline="always")
def _grid_insert(node, c, head, nxt, prv, where):
    where[node] = c
    prv[node] = -1
    nxt[node] = head[c]
    if head[c] >= 0:
        prv[head[c]] = node
    head[c] = node


@njit(cache=True, inline="always")
def _grid_remove(node, head, nxt, prv, where):
    c = where[node]
    if prv[node] >= 0:
        nxt[prv[node]] = nxt[node]
    else:
        head[c] = nxt[node]
    if nxt[node] >= 0:
        prv[nxt[node]] = prv[node]
    where[node] = -1


@njit(cache=True, inline="always")
def _grid_relink(node, c, head, nxt, prv, where):
    """Move a node to cell c; callers check `c != where[node]` first, which is nearly always false."""
    _grid_remove(node, head, nxt, prv, where)
    _grid_insert(node, c, head, nxt, prv, where)


@njit(cache=True, inline="always")
def _better(d, i, bd, bi):
    """Strict order on (distance, index): lower distance first, then lower index."""
    return d < bd or (d == bd and i < bi)


@njit(cache=True, inline="always")
def _nearest_two(x, y, w, geo, head, nxt):
    """The two nodes nearest to (x, y), by squared distance then index, from the grid."""
    b1, b2 = -1, -1
    d1, d2 = np.inf, np.inf
    x0, y0, cell, _, gw, gh = geo
    cx, cy = _cell_xy(x, y, geo)
    # distance from the sample to the edge of its own cell bounds every unvisited ring
    ex = min(x - (x0 + cx * cell), x0 + (cx + 1) * cell - x)
    ey = min(y - (y0 + cy * cell), y0 + (cy + 1) * cell - y)
    edge = max(0.0, min(ex, ey))
    rmax = max(gw, gh)
    for r in range(rmax + 1):
        for gy in range(cy - r, cy + r + 1):
            if gy < 0 or gy >= gh:
                continue
            on_row_edge = gy == cy - r or gy == cy + r
            step = 1 if on_row_edge else 2 * r
            gx = cx - r
            while gx <= cx + r:
                if 0 <= gx < gw:
                    n = head[gy * gw + gx]
                    while n >= 0:
                        dx = w[n, 0] - x
                        dy = w[n, 1] - y
                        d = dx * dx + dy * dy
                        if _better(d, n, d1, b1):
                            d2, b2 = d1, b1
                            d1, b1 = d, n
                        elif _better(d, n, d2, b2):
                            d2, b2 = d, n
                        n = nxt[n]
                gx += step
        bound = (r * cell + edge) * (1.0 - 1e-12)  # a hair inside, for rounding at cell edges
        if b2 >= 0 and d2 < bound * bound:
            break
    return b1, b2, d1


@njit(cache=True)
def _compact(w, err, alive, nbr, eid, deg, used):
    """Close the gaps left by removed nodes, keeping creation order; returns the new count."""
    remap = np.full(used, -1, dtype=np.int64)
    k = 0
    for i in range(used):
        if alive[i]:
            remap[i] = k
            k += 1
    for i in range(used):
        if alive[i]:
            t = remap[i]
            w[t] = w[i]
            err[t] = err[i]
            deg[t] = deg[i]
            for d in range(deg[i]):
                nbr[t, d] = remap[nbr[i, d]]
                eid[t, d] = eid[i, d]
    alive[:] = False
    alive[:k] = True
    deg[k:] = 0
    return k


@njit(cache=True)
def _rebuild_grid(w, alive, used, geo, head, nxt, prv, where):
    head[:] = -1
    where[:] = -1
    for i in range(used):
        if alive[i]:
            _grid_insert(i, _cell_of(w[i, 0], w[i, 1], geo), head, nxt, prv, where)


@njit(cache=True)
def _grid_for(lo, hi, n):
    """Grid geometry (see _cell_xy) for about one node per cell: rings stay small at every size."""
    cell = max(1.0, math.sqrt((hi[0] - lo[0]) * (hi[1] - lo[1]) / max(n, 1)))
    return lo[0], lo[1], cell, 1.0 / cell, int((hi[0] - lo[0]) / cell) + 2, int((hi[1] - lo[1]) / cell) + 2


@njit(cache=True, error_model="numpy")  # no zero-division checks in the hot loop: 7% faster
def _train(samples, w, err, alive, nbr, eid, eage, efree, etop, deg, counters, lo, hi,
           step, neighbour_step, max_edge_age, max_nodes, n_iter_before_neuron_added,
           after_split_error_decay_rate, error_decay_rate, min_distance_for_update):
    cap = w.shape[0]
    used = counters[0]
    n_updates = counters[1]
    n_alive = 0
    for i in range(used):
        if alive[i]:
            n_alive += 1
    # the grid is rebuilt finer each time the node count doubles
    _, _, _, _, fw, fh = _grid_for(lo, hi, max_nodes)  # the finest grid this run can need
    head = np.full(fw * fh, -1, dtype=np.int64)
    geo = _grid_for(lo, hi, n_alive)
    built_for = n_alive
    nxt = np.full(cap, -1, dtype=np.int64)
    prv = np.full(cap, -1, dtype=np.int64)
    where = np.full(cap, -1, dtype=np.int64)
    _rebuild_grid(w, alive, used, geo, head, nxt, prv, where)
    scale = 1.0  # true error = err * scale
    total = 0.0
    for s in range(samples.shape[0]):
        x = samples[s, 0]
        y = samples[s, 1]
        b1, b2, d1 = _nearest_two(x, y, w, geo, head, nxt)
        dist = math.sqrt(d1)
        total += dist
        if dist < min_distance_for_update:
            continue  # NeuPy skips the rest of the update, error decay included
        n_updates += 1
        err[b1] += dist / scale
        w[b1, 0] += step * (x - w[b1, 0])
        w[b1, 1] += step * (y - w[b1, 1])
        c = _cell_of(w[b1, 0], w[b1, 1], geo)
        if c != where[b1]:
            _grid_relink(b1, c, head, nxt, prv, where)
        _add_edge(nbr, eid, eage, efree, etop, deg, b1, b2, 0)
        d = 0
        while d < deg[b1]:
            to = nbr[b1, d]
            e = eid[b1, d]
            if eage[e] >= max_edge_age:
                _drop_edge(nbr, eid, efree, etop, deg, b1, to)  # swaps the last edge into slot d
                if deg[to] == 0:
                    alive[to] = False
                    n_alive -= 1
                    _grid_remove(to, head, nxt, prv, where)
                continue
            eage[e] += 1
            w[to, 0] += neighbour_step * (x - w[to, 0])
            w[to, 1] += neighbour_step * (y - w[to, 1])
            c = _cell_of(w[to, 0], w[to, 1], geo)
            if c != where[to]:
                _grid_relink(to, c, head, nxt, prv, where)
            d += 1
        if n_updates % n_iter_before_neuron_added == 0 and n_alive < max_nodes:
            if used == cap:
                used = _compact(w, err, alive, nbr, eid, deg, used)
                _rebuild_grid(w, alive, used, geo, head, nxt, prv, where)
            top = -1
            for i in range(used):
                if alive[i] and (top < 0 or err[i] > err[top]):
                    top = i
            mate = -1
            for d in range(deg[top]):
                j = nbr[top, d]
                if mate < 0 or err[j] > err[mate] or (err[j] == err[mate] and j < mate):
                    mate = j
            if mate >= 0:
                err[top] *= after_split_error_decay_rate
                err[mate] *= after_split_error_decay_rate
                new = used
                used += 1
                alive[new] = True
                n_alive += 1
                if n_alive >= 2 * built_for:
                    geo = _grid_for(lo, hi, n_alive)
                    built_for = n_alive
                    _rebuild_grid(w, alive, used - 1, geo, head, nxt, prv, where)
                w[new, 0] = 0.5 * (w[top, 0] + w[mate, 0])
                w[new, 1] = 0.5 * (w[top, 1] + w[mate, 1])
                err[new] = 0.0
                deg[new] = 0
                _grid_insert(new, _cell_of(w[new, 0], w[new, 1], geo), head, nxt, prv, where)
                _drop_edge(nbr, eid, efree, etop, deg, top, mate)
                _add_edge(nbr, eid, eage, efree, etop, deg, top, new, 0)
                _add_edge(nbr, eid, eage, efree, etop, deg, mate, new, 0)
        scale *= error_decay_rate
        if scale < _RENORMALISE_BELOW:
            for i in range(used):
                err[i] *= scale
            scale = 1.0
    for i in range(used):
        err[i] *= scale
    counters[0] = used
    counters[1] = n_updates
    return total
