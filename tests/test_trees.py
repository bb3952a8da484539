"""The compiled shortest-path trees a camera's planning agent keeps (planning/trees.py)."""
from __future__ import annotations

import math

import networkx as nx
import numpy as np

from discmahn.planning.trees import Csr


def random_graph(n: int, m: int, seed: int) -> tuple[list[list[tuple[int, float]]], nx.Graph]:
    """A random geometric-weighted graph (several components likely) as an adjacency list and for networkx."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, size=(n, 2)).tolist()
    adjacency: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for i, j in rng.integers(n, size=(m, 2)).tolist():
        if i == j or g.has_edge(i, j):
            continue
        w = math.dist(pts[i], pts[j])
        adjacency[i].append((j, w))
        adjacency[j].append((i, w))
        g.add_edge(i, j, weight=w)
    return adjacency, g


def test_trees_match_networkx_costs_and_their_predecessors_walk_back_along_edges():
    adjacency, g = random_graph(300, 420, seed=3)
    sources = [0, 7, 150, 299]
    dist, pred = Csr.from_adjacency(adjacency).trees(sources)
    for row, s in enumerate(sources):
        want = nx.single_source_dijkstra_path_length(g, s)
        reached = set(np.nonzero(np.isfinite(dist[row]))[0].tolist())
        assert reached == set(want)
        for v, cost in want.items():
            assert math.isclose(dist[row, v], cost, rel_tol=1e-12, abs_tol=1e-9)
            if v != s:  # the predecessor is a neighbour on a shortest path
                u = int(pred[row, v])
                assert math.isclose(dist[row, u] + g[u][v]["weight"], dist[row, v], rel_tol=1e-12)
        assert (pred[row][np.isinf(dist[row])] == -1).all()


def test_a_graph_without_edges_or_sources():
    dist, pred = Csr.from_adjacency([[], []]).trees([1])
    assert dist.tolist() == [[math.inf, 0.0]] and pred.tolist() == [[-1, -1]]
    assert Csr.from_adjacency([[], []]).trees([])[0].shape == (0, 2)
