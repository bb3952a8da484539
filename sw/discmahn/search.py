"""The one best-first search the project runs, in two sizes.

`Frontier` is the heap discipline every search shares: lowest priority first, ties in the order
pushed, so every run repeats exactly. `best_first` is the whole loop over a graph whose
neighbours are known (Dijkstra and A* inside one camera's graph, the rejoin check of the waypoint
graph). D-A* and the cached planner drive a `Frontier` themselves, because settling one of their
nodes is a request to a camera and they close whole camera parts at once. Measured against the
hand-written loops they replaced (3000-node graphs, 300 queries): no slower. (The benchmark's
pixel-grid Dijkstra, compiled by Numba, keeps a heap of its own.)
"""
from __future__ import annotations

import heapq
import itertools
import math
from typing import Callable, Generic, Hashable, Iterable, TypeVar

T = TypeVar("T")


class Frontier(Generic[T]):
    """A priority queue: `pop` returns the item of lowest priority, the earliest pushed of equals."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, T]] = []
        self._order = itertools.count()

    def push(self, priority: float, item: T) -> None:
        heapq.heappush(self._heap, (priority, next(self._order), item))

    def pop(self) -> tuple[float, T]:
        priority, _, item = heapq.heappop(self._heap)
        return priority, item

    def __bool__(self) -> bool:
        return bool(self._heap)


def best_first(neighbours: Callable[[Hashable], Iterable[tuple[Hashable, float]]], source: Hashable,
               priority: Callable[[Hashable, float], float], stop: Callable[[Hashable], bool],
               limit: float = math.inf) -> tuple[dict, dict, set]:
    """Settle nodes in order of `priority(node, cost so far)` until `stop(node)` holds for a
    settled node, none is left, or the next priority exceeds `limit`. Returns costs, predecessors
    and the settled set. Dijkstra's priority is the cost; A*'s adds a consistent heuristic, so a
    node is settled once, with its final cost, either way, and priorities never decrease (which
    is what makes `limit` safe)."""
    dist = {source: 0.0}
    pred: dict = {}
    done: set = set()
    frontier: Frontier = Frontier()
    frontier.push(priority(source, 0.0), source)
    while frontier:
        f, u = frontier.pop()
        if f > limit:
            break
        if u in done:
            continue
        done.add(u)
        if stop(u):
            break
        du = dist[u]
        for v, w in neighbours(u):
            nd = du + w
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                pred[v] = u
                frontier.push(priority(v, nd), v)
    return dist, pred, done
