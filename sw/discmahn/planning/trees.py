"""Shortest-path trees inside one camera's graph, compiled: what a camera's planning agent holds.

A camera answers most requests from the trees rooted at its transition points; as a Python
`search.best_first` loop they took about 15 ms each, a second or more for a camera with 60
points, and an agent is rebuilt whenever its camera's map changes (issue 8: a robot's new path
within 100 ms of the frame). Here Dijkstra runs compiled over the graph in CSR form, with
`best_first`'s discipline (lowest cost first, ties in the order pushed, neighbours in adjacency
order), so a run repeats exactly and its costs are the sums along the tree's edges.
"""
from __future__ import annotations

import heapq

import numpy as np
from numba import njit

from discmahn.hierarchy import Adjacency


class Csr:
    """A graph as three arrays: node u's neighbours are indices[indptr[u]:indptr[u+1]], at weights
    likewise (a ChildGraph's own arrays, or an adjacency list's)."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray) -> None:
        self.n = len(indptr) - 1
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.indices = np.ascontiguousarray(indices, dtype=np.int64)
        self.weights = np.ascontiguousarray(weights, dtype=np.float64)

    @classmethod
    def from_adjacency(cls, adjacency: Adjacency) -> "Csr":
        indptr = np.zeros(len(adjacency) + 1, dtype=np.int64)
        indptr[1:] = np.cumsum([len(row) for row in adjacency])
        arcs = np.array([pair for row in adjacency for pair in row], dtype=np.float64).reshape(-1, 2)
        return cls(indptr, arcs[:, 0].astype(np.int64), arcs[:, 1])

    def trees(self, sources: np.ndarray | list[int],
              allowed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Costs (inf: unreachable) and predecessors (-1: none) from each source: (len(sources), n) each;
        only through `allowed` nodes when given (a robot's corridor), the sources always."""
        ok = np.ones(self.n, dtype=np.bool_) if allowed is None else np.asarray(allowed, dtype=np.bool_)
        return _dijkstra_rows(self.indptr, self.indices, self.weights, np.asarray(sources, dtype=np.int64),
                              self.n, ok)


@njit(cache=True)
def _dijkstra_rows(indptr: np.ndarray, indices: np.ndarray, weights: np.ndarray, sources: np.ndarray,
                   n: int, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dist = np.full((len(sources), n), np.inf)
    pred = np.full((len(sources), n), -1, dtype=np.int64)
    for s in range(len(sources)):
        d, p = dist[s], pred[s]
        done = np.zeros(n, dtype=np.bool_)
        d[sources[s]] = 0.0
        heap = [(0.0, 0, sources[s])]
        order = 1
        while len(heap) > 0:
            _, _, u = heapq.heappop(heap)
            if done[u]:
                continue
            done[u] = True
            du = d[u]
            for k in range(indptr[u], indptr[u + 1]):
                v = indices[k]
                if not allowed[v]:
                    continue
                nd = du + weights[k]
                if nd < d[v]:
                    d[v] = nd
                    p[v] = u
                    heapq.heappush(heap, (nd, order, v))
                    order += 1
    return dist, pred
