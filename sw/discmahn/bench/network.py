"""`bench network`: many robots asking a camera network at once, one process per camera.

Part 1 runs the layout (default: the built-in 3x3) as real processes over Zenoh on loopback and
fires `--requests` plan requests from `--clients` concurrent clients, then each distinct query
once from a single client (latency without queueing). Every answer is checked
against the in-process planner on the same graphs: a lost answer (timeout or error) or a wrong
one (another path or request count) is counted, and both should be 0. The in-process planner's
time for the same queries is the baseline of the same run.
Part 2 simulates 10x10 and 20x20 parent grids in one process through the same link interface,
counting messages and bytes per path.
"""
from __future__ import annotations

import argparse
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from discmahn.console import print_table, progress_bar
from discmahn.errors import DiscmahnError
from discmahn.mapping import build_camera_graphs
from discmahn.sources import compose
from discmahn.network.deploy import Deployment, load_deployment
from discmahn.network.manage import network_down, network_up, observer, read_pids, run_dir, pid_alive
from discmahn.network.transport import ZenohLink
from discmahn.paths import REPO_ROOT
from discmahn.planning.planners import DECENTRALISED, Planners
from discmahn.planning.query import asking_camera
from discmahn.simgraph import random_queries, synthetic_cameras

SESSIONS = 4  # client sessions the concurrent clients share


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("network", help="throughput and latency of plan requests to camera processes")
    p.add_argument("--layout", type=Path, default=REPO_ROOT / "examples" / "builtin-3x3.toml")
    p.add_argument("--requests", type=int, default=10_000)
    p.add_argument("--clients", type=int, default=32)
    p.add_argument("--queries", type=int, default=200, help="distinct start-goal pairs, asked in turn")
    p.add_argument("--planner", choices=DECENTRALISED, default="dastar")
    p.add_argument("--sim-grids", default="10,20", help="parent grids for the in-process simulation")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def reference(dep: Deployment, n: int, seed: int, planner: str) -> tuple[list, list, float]:
    """Solvable queries with their in-process answers, and the in-process seconds per query."""
    views = {c.id: dep.own_view(c.id) for c in dep.layout.cameras}
    graphs, _, _ = build_camera_graphs(views, dep.layout, dep.mapping)
    planners = Planners.from_cameras(graphs)
    free = compose(views, dep.layout)
    ys, xs = np.nonzero(free)
    rng = np.random.default_rng(seed)
    queries, answers, spent = [], [], 0.0
    while len(queries) < n:
        a, b = rng.choice(len(xs), size=2)
        q = ((float(xs[a]), float(ys[a])), (float(xs[b]), float(ys[b])))
        t0 = time.perf_counter()
        try:
            path = planners.plan(planner, *q)
        except DiscmahnError:
            continue
        spent += time.perf_counter() - t0
        queries.append(q)
        answers.append((path.points.tolist(), path.requests))
    return queries, answers, spent / n


def hammer(dep: Deployment, queries: list, answers: list, total: int, clients: int, planner: str,
           bar) -> dict:
    """`total` plan requests from `clients` threads; latencies, lost and wrong answers."""
    parent = dep.parent()
    sessions = [observer(dep) for _ in range(SESSIONS)]
    for _, peers in sessions:
        peers.wait_for(lambda alive: len(alive) == len(dep.layout.cameras), 10.0)
    latencies: list[float] = []
    lost = wrong = 0
    requests_per_path: list[int] = []
    lock = threading.Lock()
    task = bar.add_task(f"{total} requests", total=total) if bar else None

    def client(k: int) -> None:
        nonlocal lost, wrong
        session, peers = sessions[k % SESSIONS]
        link = ZenohLink(session, dep.site, asker=-1, timeout=10.0, peers=peers)
        for i in range(k, total, clients):
            start, goal = queries[i % len(queries)]
            asked = asking_camera(parent, start, goal)
            t0 = time.perf_counter()
            try:
                reply = link.request(asked, "plan", {"start": list(start), "goal": list(goal), "planner": planner})
                ok = (reply["path"], reply["requests"]) == answers[i % len(queries)]
                bad = 0
            except DiscmahnError:
                ok, bad = False, 1
            dt = time.perf_counter() - t0
            with lock:
                latencies.append(dt)
                lost += bad
                wrong += (not ok) and not bad
                if ok:
                    requests_per_path.append(reply["requests"])
            if bar:
                bar.advance(task)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=clients) as pool:
        list(pool.map(client, range(clients)))
    wall = time.perf_counter() - t0
    for session, peers in sessions:
        peers.close()
        session.close()
    lat = np.array(latencies) * 1000
    return {"requests": total, "clients": clients, "seconds": round(wall, 3),
            "throughput_per_s": round(total / wall, 1), "p50_ms": round(float(np.percentile(lat, 50)), 2),
            "p99_ms": round(float(np.percentile(lat, 99)), 2), "lost": lost, "wrong": wrong,
            "requests_per_path": round(float(np.mean(requests_per_path)), 2) if requests_per_path else None}


def simulate(grids: list[int], planner_names: list[str], seed: int, pairs: int = 50) -> list[dict]:
    """Messages and bytes per path on synthetic parent grids, through the in-process link."""
    rows = []
    for grid in grids:
        cams = synthetic_cameras(grid, 0.5, seed=seed)
        planners = Planners.from_cameras(cams)
        for name in planner_names:
            msgs, sizes = [], []
            for start, goal in random_queries(cams, pairs, seed=seed + 1):
                try:
                    path = planners.plan(name, start, goal)
                except DiscmahnError:
                    continue
                msgs.append(path.requests)
                sizes.append(path.bytes)
            rows.append({"grid": grid, "planner": name, "paths": len(msgs),
                         "messages_per_path": round(float(np.mean(msgs)), 1),
                         "bytes_per_path": round(float(np.mean(sizes)), 0)})
    return rows


def run(args: argparse.Namespace) -> int:
    dep = load_deployment(args.layout)
    folder = run_dir(dep, None)
    already = {c for c, p in read_pids(folder).items() if pid_alive(p)}
    with progress_bar(not args.json) as bar:
        queries, answers, inproc_s = reference(dep, args.queries, args.seed, args.planner)
        network_up(dep, folder)
        try:
            live = hammer(dep, queries, answers, args.requests, args.clients, args.planner, bar)
            alone = hammer(dep, queries, answers, len(queries), 1, args.planner, bar)
        finally:
            if not already:
                network_down(dep, folder)
    for figures in (live, alone):
        figures["in_process_ms_per_query"] = round(inproc_s * 1000, 3)
        figures["p50_vs_in_process"] = round(figures["p50_ms"] / (inproc_s * 1000), 2)
        # against one in-process planner answering the same queries back to back
        figures["throughput_vs_in_process"] = round(figures["throughput_per_s"] * inproc_s, 3)
    grids = [int(g) for g in args.sim_grids.split(",") if g]
    doc = {"planner": args.planner, "live": live, "single_client": alone,
           "simulated": simulate(grids, list(DECENTRALISED), args.seed)}
    if args.json:
        print(json.dumps(doc))
        return 0
    metrics = [("requests", "requests"), ("requests per second", "throughput_per_s"), ("p50 ms", "p50_ms"),
               ("p99 ms", "p99_ms"), ("camera requests per path", "requests_per_path"), ("lost", "lost"),
               ("wrong", "wrong"), ("in-process ms per query", "in_process_ms_per_query"),
               ("p50 / in-process", "p50_vs_in_process"), ("req/s vs one in-process planner", "throughput_vs_in_process")]
    print_table(f"{args.planner} plan requests to {len(dep.layout.cameras)} camera processes",
                ["", f"{args.clients} clients", "1 client"],
                [[label, live[key], alone[key]] for label, key in metrics])
    print_table("simulated layouts in one process (connectivity 0.5)", ["grid", "planner", "paths",
                "messages/path", "bytes/path"],
                [[r["grid"], r["planner"], r["paths"], r["messages_per_path"], r["bytes_per_path"]]
                 for r in doc["simulated"]])
    return 0
