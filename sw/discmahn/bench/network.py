"""`bench network`: many robots asking a camera network at once, one process per camera.

Part 1 runs the layout (default: the built-in 3x3) as real processes over Zenoh on loopback and
fires `--requests` plan requests from `--clients` concurrent clients, then each distinct query
once from a single client (latency without queueing). Every answer is checked
against the in-process planner on the same graphs: a lost answer (timeout or error) or a wrong
one (another path or request count) is counted, and both should be 0. The in-process planner's
time for the same queries is the baseline of the same run.
Part 2 repeats the single-client run with one camera hung (SIGSTOP) and then with one camera
under a flood of `--flood` plan requests sent without waiting, timing the queries whose healthy
path avoids that camera beside the same queries on the healthy network, and the slowest answer
(a rerouted path or an error) to a query that needed it.
Part 3 simulates 10x10 and 20x20 parent grids in one process through the same link interface,
counting messages and bytes per path.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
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
from discmahn.network.manage import (
    ROBOT_TIMEOUT_S, network_down, network_up, observer, plan_request, read_pids, run_dir,
)
from discmahn.network.messages import ROBOT, encode_request
from discmahn.network.transport import ZenohLink, rpc_key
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
    p.add_argument("--flood", type=int, default=3000, help="plan requests sent without waiting to one camera")
    p.add_argument("--sim-grids", default="10,20", help="parent grids for the in-process simulation")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def reference(dep: Deployment, n: int, seed: int, planner: str) -> tuple[list, list, float, list]:
    """Solvable queries with their in-process answers, the in-process seconds per query, and the
    cameras each answer's path crosses."""
    views = {c.id: dep.own_view(c.id) for c in dep.layout.cameras}
    graphs, _, _ = build_camera_graphs(views, dep.layout, dep.mapping)
    planners = Planners.from_cameras(graphs)
    free = compose(views, dep.layout)
    ys, xs = np.nonzero(free)
    rng = np.random.default_rng(seed)
    queries, answers, cameras, spent = [], [], [], 0.0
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
        cameras.append(set(path.cameras))
    return queries, answers, spent / n, cameras


def hammer(dep: Deployment, queries: list, answers: list, total: int, clients: int, planner: str,
           bar) -> dict:
    """`total` plan requests from `clients` threads; latencies, lost and wrong answers."""
    parent = dep.parent()
    sessions = [observer(dep) for _ in range(SESSIONS)]
    for _, peers in sessions:
        peers.wait_for(lambda alive: len(alive) == len(dep.layout.cameras), 10.0)
    latencies: list[float] = []
    lost = wrong = 0
    lost_by_kind: dict[str, int] = {}
    requests_per_path: list[int] = []
    lock = threading.Lock()
    task = bar.add_task(f"{total} requests", total=total) if bar else None

    def client(k: int) -> None:
        nonlocal lost, wrong
        session, peers = sessions[k % SESSIONS]
        link = ZenohLink(session, dep.site, asker=ROBOT, timeout=dep.timeout_s, peers=peers, patience=ROBOT_TIMEOUT_S)
        for i in range(k, total, clients):
            start, goal = queries[i % len(queries)]
            asked = asking_camera(parent, start, goal)
            t0 = time.perf_counter()
            try:
                reply = link.request(asked, "plan", {"start": list(start), "goal": list(goal), "planner": planner})
                ok = (reply["path"], reply["requests"]) == answers[i % len(queries)]
                bad = 0
            except DiscmahnError as exc:
                ok, bad = False, 1
                with lock:
                    lost_by_kind[exc.kind] = lost_by_kind.get(exc.kind, 0) + 1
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
            "lost_by_kind": dict(sorted(lost_by_kind.items())),
            "requests_per_path": round(float(np.mean(requests_per_path)), 2) if requests_per_path else None}


def faults(dep: Deployment, folder: Path, queries: list, cameras: list, planner: str, flood: int) -> dict:
    """p50/p99 of the queries that avoid one camera, healthy, with it hung and with it flooded, and
    the slowest answer to a query that needed it while hung. The camera is the one fewest healthy
    paths cross (so most queries are "others"), the asking cameras' suspicion starts clean."""
    victim = min(sorted({c.id for c in dep.layout.cameras}), key=lambda c: sum(c in cams for cams in cameras))
    others = [q for q, cams in zip(queries, cameras) if victim not in cams and asking_camera(dep.parent(), *q) != victim]
    needing = [q for q, cams in zip(queries, cameras) if victim in cams][:5]
    session, peers = observer(dep)
    try:
        peers.wait_for(lambda alive: len(alive) == len(dep.layout.cameras), 10.0)
        healthy = _timed(session, peers, dep, others, planner)
        pid = read_pids(folder)[victim]
        os.kill(pid, signal.SIGSTOP)
        try:
            hung_needing = _timed(session, peers, dep, needing, planner)
            hung = _timed(session, peers, dep, others, planner)
        finally:
            os.kill(pid, signal.SIGCONT)
        peers.wait_for(lambda alive: victim in alive, 10.0)
        flooded = _flooded(session, peers, dep, victim, others, planner, flood, (needing + others)[0])
    finally:
        peers.close()
        session.close()
    row = {"camera": victim, "other_queries": len(others), "needing_queries": len(needing),
           "needing_max_ms": round(max(hung_needing, default=0.0) * 1000, 1)}
    for name, times in (("healthy", healthy), ("hung", hung), ("flooded", flooded)):
        row[f"{name}_p50_ms"] = round(float(np.percentile(times, 50)) * 1000, 2)
        row[f"{name}_p99_ms"] = round(float(np.percentile(times, 99)) * 1000, 2)
    return row


def _timed(session, peers, dep: Deployment, queries: list, planner: str) -> list[float]:
    """Seconds per query, asked as a robot asks, one after another; an error answer counts with
    its time (it is an answer)."""
    out = []
    for start, goal in queries:
        t0 = time.perf_counter()
        try:
            plan_request(session, dep, peers, start, goal, planner)
        except DiscmahnError:
            pass
        out.append(time.perf_counter() - t0)
    return out


def _flooded(session, peers, dep: Deployment, victim: int, others: list, planner: str, flood: int,
             query: tuple) -> list[float]:
    """The other queries while `flood` requests to plan `query` are sent to `victim` without waiting."""
    (start, goal) = query
    message = encode_request("plan", ROBOT, {"start": list(start), "goal": list(goal), "planner": planner}, 10.0)
    pending = [session.get(rpc_key(dep.site, victim, ROBOT), payload=message, timeout=10.0) for _ in range(flood)]
    times = _timed(session, peers, dep, others, planner)
    for handler in pending:  # drain, so the next run starts on an idle camera
        for _ in handler:
            pass
    return times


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
    already = set(read_pids(folder))
    with progress_bar(not args.json) as bar:
        queries, answers, inproc_s, cameras = reference(dep, args.queries, args.seed, args.planner)
        network_up(dep, folder)
        try:
            live = hammer(dep, queries, answers, args.requests, args.clients, args.planner, bar)
            alone = hammer(dep, queries, answers, len(queries), 1, args.planner, bar)
            fault = faults(dep, folder, queries, cameras, args.planner, args.flood)
        finally:
            if not already:
                network_down(dep, folder)
    for figures in (live, alone):
        figures["in_process_ms_per_query"] = round(inproc_s * 1000, 3)
        figures["p50_vs_in_process"] = round(figures["p50_ms"] / (inproc_s * 1000), 2)
        # against one in-process planner answering the same queries back to back
        figures["throughput_vs_in_process"] = round(figures["throughput_per_s"] * inproc_s, 3)
    grids = [int(g) for g in args.sim_grids.split(",") if g]
    doc = {"planner": args.planner, "live": live, "single_client": alone, "faults": fault,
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
    if live["lost_by_kind"]:
        print("lost by error kind: " + ", ".join(f"{k} {n}" for k, n in live["lost_by_kind"].items()))
    print_table(f"1 client, the {fault['other_queries']} queries avoiding camera {fault['camera']}",
                ["", "healthy", f"camera {fault['camera']} hung (SIGSTOP)", f"camera {fault['camera']} flooded "
                 f"({args.flood} plans)"],
                [[f"p{q} ms", fault[f"healthy_p{q}_ms"], fault[f"hung_p{q}_ms"], fault[f"flooded_p{q}_ms"]]
                 for q in (50, 99)])
    print(f"slowest answer to the {fault['needing_queries']} queries needing the hung camera: "
          f"{fault['needing_max_ms']} ms")
    print_table("simulated layouts in one process (connectivity 0.5)", ["grid", "planner", "paths",
                "messages/path", "bytes/path"],
                [[r["grid"], r["planner"], r["paths"], r["messages_per_path"], r["bytes_per_path"]]
                 for r in doc["simulated"]])
    return 0
