"""`discmahn-soc bench dastar`: section 4.2's simulation, D-A* normalised to greedy (Tables 3 to 5).

Per cell (parent grid x child-edge probability) it plans the same random start-goal pairs with
greedy, D-A*, the cached variant and the flat optimum, all in one run, and reports ratios:
lengths as the mean of per-query ratios (graph costs), requests and runtime as ratios of means.
Queries that greedy cannot solve are left out of the ratios to greedy (they are counted).
Times are wall-clock per query through the in-process link, JSON (de)serialisation of every
message included; each cell plans one untimed warm-up query first.

The paper's Tables 3-5 are printed beside ours, and two other readings of how it counted:
- requests: ours counts the messages the asking camera sends to other cameras (one `crossing`
  request returns the costs to all of a camera's exits). Reading "all" also counts the asking
  camera answering itself; reading "points" counts one request per transition point costed (as
  if Algorithm 1 asked a neighbour once per point, and the goal camera once per point), greedy
  one per hop as before.
- runtime: ours is computation only (the in-process link). Reading "+latency" adds a round trip
  per request (`--latency-ms`, default the ~1 ms per Zenoh round trip that `bench network`
  measures), as a query over a real network would pay, to both planners.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field

import numpy as np

from discmahn.console import print_table, progress_bar
from discmahn.errors import InputError, PlanningError
from discmahn.paper import dastar_value
from discmahn.planning.planners import PLANNERS, Planners
from discmahn.simgraph import random_queries, synthetic_cameras

# the `point_costs` and `crossing` replies list one entry per transition point they cost
_POINTS_IN_REPLY = {"crossing": lambda r: len(r["exits"]), "point_costs": lambda r: len(r["costs"])}


@dataclass
class Tally:
    """Per planner: graph costs, requests and seconds of each query (None when it failed)."""

    costs: list[float | None] = field(default_factory=list)
    requests: list[int] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    calls: list[int] = field(default_factory=list)  # every request, the asker's own included
    points: list[int] = field(default_factory=list)  # one per transition point costed


class CallCounter:
    """Wraps each camera's handler to count what the readings of the paper's request count need."""

    def __init__(self, handlers: dict) -> None:
        self.calls = self.points = 0
        for cid, handler in list(handlers.items()):
            handlers[cid] = self._wrap(handler)

    def _wrap(self, handler):
        def counted(kind: str, payload: dict) -> dict:
            reply = handler(kind, payload)
            self.calls += 1
            self.points += _POINTS_IN_REPLY[kind](reply) if kind in _POINTS_IN_REPLY else 1
            return reply
        return counted

    def take(self) -> tuple[int, int]:
        out = (self.calls, self.points)
        self.calls = self.points = 0
        return out


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("dastar", help="section 4.2: D-A* vs greedy vs the optimum on simulated hierarchies")
    p.add_argument("--grids", default="5,10,20,50", help="parent grid sizes, comma separated")
    p.add_argument("--connectivity", default="0.25,0.5,0.75", help="child edge probabilities")
    p.add_argument("--pairs", type=int, default=100, help="start-goal pairs per cell")
    p.add_argument("--children", default="15-20", help="children per parent, MIN-MAX")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--latency-ms", type=float, default=1.0,
                   help="round trip per request for the '+latency' runtime reading")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of tables")
    p.set_defaults(func=run)


def _parse_list(text: str, kind: type, what: str) -> list:
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"--{what} takes a comma-separated list, not {text!r}") from None
    if not values:
        raise InputError(f"--{what} is empty")
    return values


def _parse_children(text: str) -> tuple[int, int]:
    try:
        lo, hi = (int(v) for v in text.split("-"))
    except ValueError:
        raise InputError(f"--children takes MIN-MAX, not {text!r}") from None
    if not 1 <= lo <= hi:
        raise InputError(f"--children {text}: need 1 <= MIN <= MAX")
    return lo, hi


def run_cell(grid: int, connectivity: float, pairs: int, children: tuple[int, int], seed: int,
             advance=lambda: None, latency_ms: float = 1.0) -> dict:
    """One table cell: every planner on the same pairs, and the ratios the tables print."""
    cams = synthetic_cameras(grid, connectivity, seed=seed, children=children)
    planners = Planners.from_cameras(cams)
    counter = CallCounter(planners.network.handlers)
    tallies = {name: Tally() for name in PLANNERS}
    queries = random_queries(cams, pairs + 1, seed=seed + 1)
    warm = queries.pop()
    for name in PLANNERS:  # warm-up, not timed: the first call loads compiled code
        planners.plan(name, *warm)
    counter.take()
    for start, goal in queries:
        for name in PLANNERS:
            t0 = time.perf_counter()
            try:
                path = planners.plan(name, start, goal)
            except PlanningError:
                path = None
            tallies[name].seconds.append(time.perf_counter() - t0)
            tallies[name].costs.append(None if path is None else path.cost)
            tallies[name].requests.append(0 if path is None else path.requests)
            calls, points = counter.take()
            tallies[name].calls.append(calls)
            tallies[name].points.append(points)
        advance()
    return _summary(grid, connectivity, pairs, tallies, latency_ms / 1e3)


def _summary(grid: int, connectivity: float, pairs: int, t: dict[str, Tally], latency_s: float) -> dict:
    def ratio(a: str, b: str) -> float | None:
        both = [(x, y) for x, y in zip(t[a].costs, t[b].costs) if x is not None and y is not None and y > 0]
        return float(np.mean([x / y for x, y in both])) if both else None

    def mean_ratio(a: list[float], b: list[float]) -> float | None:
        return float(np.mean(a) / np.mean(b)) if np.mean(b) > 0 else None

    g_ok = [i for i, c in enumerate(t["greedy"].costs) if c is not None]

    def pick(name: str, attr: str) -> list[float]:
        return [getattr(t[name], attr)[i] for i in g_ok]

    return {
        "grid": grid, "connectivity": connectivity, "pairs": pairs,
        "solved": {name: sum(c is not None for c in t[name].costs) / pairs for name in PLANNERS},
        "length_vs_greedy": ratio("dastar", "greedy"),
        "requests_vs_greedy": mean_ratio(pick("dastar", "requests"), pick("greedy", "requests")) if g_ok else None,
        "runtime_vs_greedy": mean_ratio(pick("dastar", "seconds"), pick("greedy", "seconds")) if g_ok else None,
        "requests_vs_greedy_all": mean_ratio(pick("dastar", "calls"), pick("greedy", "calls")) if g_ok else None,
        "requests_vs_greedy_points": mean_ratio(pick("dastar", "points"), pick("greedy", "points")) if g_ok else None,
        "runtime_vs_greedy_latency": mean_ratio(
            [s + latency_s * r for s, r in zip(pick("dastar", "seconds"), pick("dastar", "requests"))],
            [s + latency_s * r for s, r in zip(pick("greedy", "seconds"), pick("greedy", "requests"))]) if g_ok else None,
        "dastar_ms": float(np.mean(t["dastar"].seconds) * 1e3),
        "greedy_ms": float(np.mean(t["greedy"].seconds) * 1e3),
        "cached_ms": float(np.mean(t["cached"].seconds) * 1e3),
        "flat_ms": float(np.mean(t["flat"].seconds) * 1e3),
        "requests": {name: float(np.mean(t[name].requests)) for name in PLANNERS},
        "dastar_vs_flat": ratio("dastar", "flat"),
        "cached_vs_flat": ratio("cached", "flat"),
        "greedy_vs_flat": ratio("greedy", "flat"),
    }


def run(args: argparse.Namespace) -> int:
    grids = _parse_list(args.grids, int, "grids")
    conns = _parse_list(args.connectivity, float, "connectivity")
    if any(g < 2 for g in grids) or any(not 0 <= c <= 1 for c in conns) or args.pairs < 1:
        raise InputError("grids must be >= 2, connectivity in [0, 1] and --pairs >= 1")
    children = _parse_children(args.children)
    cells = []
    with progress_bar(not args.json) as bar:
        task = bar.add_task("D-A* simulation", total=len(grids) * len(conns) * args.pairs) if bar else None
        for gi, grid in enumerate(grids):
            for ci, conn in enumerate(conns):
                if bar:
                    bar.update(task, description=f"grid {grid}x{grid}, p={conn}")
                cells.append(run_cell(grid, conn, args.pairs, children, args.seed + 1000 * gi + 10 * ci,
                                      (lambda: bar.advance(task)) if bar else (lambda: None), args.latency_ms))
    if args.json:
        print(json.dumps({"cells": cells}))
    else:
        _print_tables(cells)
    return 0


def _fmt(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _paper(table: int, grid: int, conn: float) -> str:
    v = dastar_value(table, grid, conn)
    return "-" if v is None else f"{v:.3f}"


# per table: the key of our reading, then the other readings' keys and column names
_READINGS = {
    3: ("length_vs_greedy", ()),
    4: ("requests_vs_greedy", (("requests_vs_greedy_all", "all"), ("requests_vs_greedy_points", "points"))),
    5: ("runtime_vs_greedy", (("runtime_vs_greedy_latency", "+latency"),)),
}


def _print_tables(cells: list[dict]) -> None:
    def cell(c: dict) -> list[str]:
        return [f"{c['grid']}x{c['grid']}", f"{c['connectivity']:g}"]

    for number, title in ((3, "path length"), (4, "requests"), (5, "runtime")):
        key, others = _READINGS[number]
        print_table(f"Table {number}: D-A* {title} normalised to greedy",
                    ["grid", "p", "ours", *(label for _, label in others), "paper"],
                    [cell(c) + [_fmt(c[key]), *(_fmt(c[k]) for k, _ in others),
                                _paper(number, c["grid"], c["connectivity"])] for c in cells],
                    caption="paper: the paper's value (- where it has no such cell)")
    print_table("Graph cost against the flat optimum (mean per-query ratio)",
                ["grid", "p", "greedy", "D-A*", "cached", "greedy solved"],
                [cell(c) + [_fmt(c["greedy_vs_flat"]), _fmt(c["dastar_vs_flat"]), _fmt(c["cached_vs_flat"], 4),
                            _fmt(c["solved"]["greedy"], 2)] for c in cells])
    print_table("Milliseconds and requests per query",
                ["grid", "p", "ms greedy", "ms D-A*", "ms cached", "ms flat", "req greedy", "req D-A*", "req cached"],
                [cell(c) + [_fmt(c["greedy_ms"], 2), _fmt(c["dastar_ms"], 2), _fmt(c["cached_ms"], 2),
                            _fmt(c["flat_ms"], 2), *(_fmt(c["requests"][k], 1) for k in ("greedy", "dastar", "cached"))]
                 for c in cells])
