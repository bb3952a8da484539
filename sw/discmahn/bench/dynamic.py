"""`discmahn-soc bench dynamic`: how fast a camera's graph follows a change of the warehouse.

Scripted events of different sizes and places on the built-in warehouse (a view's middle, a
border, the corner where four cameras meet, an aisle closed completely, several at once, one
undone a frame later, a box removed, 5 % of a view), each rendered and seen by the cameras
frame by frame. For every frame that changed a graph: the time from the frame to the new, valid
graph (detection, segmentation of the changed tiles, repair, transition agreement) and, in the same
run, a full rebuild of every camera concerned (its whole view segmented, GNG from scratch) on the
same occupancy; the graph is checked, and D-A* paths over seeded start/goal pairs are compared with
those on the rebuilt graphs.

Cameras run in parallel on their own hardware, so an event's time is its slowest camera's
(detection + segmentation + repair) plus the transition agreement (the pairs' transitions_between,
then the slowest camera's attaching of its new points: each camera attaches its own, as in the
networked camera; `transition_serial_ms` is the agreement done camera after camera, as this one
process does it); a rebuild's is its slowest camera's. So OpenCV runs on one thread here, as one
camera's core would (on this shared 2-core machine its worker threads also wait for each other:
labelling a 640x480 view took 19 ms with
them and 5 ms without). The persistence wait (`persist_s`) is set to 0 here: it is a wait, not work.
Times are wall-clock; `cpu_ms` is the same update in CPU time of this process (what an idle core
would take: on a shared machine the wall time also holds the waits for the other processes).
A robot's new path is timed as the first query after the change (the changed cameras' planning
agents built anew, one D-A* query); `robot_ms` adds it to the frame-to-graph time.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import cv2
import numpy as np

from discmahn.bench.scenarios import random_pairs
from discmahn.config import LiveOptions, MappingOptions
from discmahn.console import print_table, progress_bar
from discmahn.envgen import warehouse
from discmahn.errors import PlanningError
from discmahn.frames import Frame, simulated_frames
from discmahn.graphfile import planning_occupancy
from discmahn.layout import Layout, builtin_layout
from discmahn.lineofsight import segment_clear
from discmahn.livemap import LiveMap
from discmahn.mapping import build_camera_graph
from discmahn.occupancy import segment_view
from discmahn.planning.planners import Planners
from discmahn.planning.versioned import VersionedPlanners
from discmahn.repair import FreeAreas
from discmahn.waypoints import CameraGraph, point_free
from discmahn.world import Event, World

GAP_S = 0.5  # between two scripted events
GOAL_MS, GOAL_SPEEDUP, GOAL_AREA = 50.0, 20.0, 0.05  # the goals: p95, ratio, for changes up to 5 %
GOAL_ROBOT_MS = 100.0  # the goal: a robot whose path is affected has its new path this soon after the frame

# (label, events at 0 s) on the built-in warehouse of seed 0, in global pixels
BUILTIN_EVENTS = [
    ("pallet, view middle", [Event("pallet", 0.0, rect=(900, 665, 24, 24))]),
    ("pallet, 1 % of a view", [Event("pallet", 0.0, rect=(700, 745, 64, 48))]),
    ("aisle closed completely", [Event("close", 0.0, rect=(1000, 650, 24, 62))]),
    ("pallet on a border", [Event("pallet", 0.0, rect=(1236, 745, 32, 32))]),
    ("pallet where four cameras meet", [Event("pallet", 0.0, rect=(614, 452, 32, 32))]),
    ("5 % of a view", [Event("pallet", 0.0, rect=(700, 1130, 160, 94))]),
    ("three at once", [Event("pallet", 0.0, rect=(150, 100, 30, 30)), Event("pallet", 0.0, rect=(1500, 100, 30, 30)),
                       Event("pallet", 0.0, rect=(1600, 1130, 40, 40))]),
    ("box removed", [Event("remove", 0.0, rect=(944, 1218, 32, 32))]),
    ("pallet undone a frame later", [Event("pallet", 0.0, until=0.1, rect=(400, 665, 30, 30))]),
]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("dynamic", help="issue 8: a change of the warehouse to a valid graph, vs a rebuild")
    p.add_argument("--pairs", type=int, default=100, help="seeded start/goal pairs per event for the path ratio")
    p.add_argument("--epochs", type=int, default=MappingOptions().epochs, help="GNG epochs (first mapping, rebuild)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON document instead of tables")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cv2.setNumThreads(1)
    layout = builtin_layout()
    hall = warehouse(seed=args.seed)
    opts = MappingOptions(epochs=args.epochs, seed=args.seed)
    result = run_bench(hall, layout, BUILTIN_EVENTS, opts, LiveOptions(persist_s=0.0), args.pairs, args.seed,
                       progress=not args.json)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        report(result)
    return 0


def schedule(scripted: list[tuple[str, list[Event]]]) -> tuple[list[Event], list[tuple[float, str]]]:
    """The scripted groups one after the other, GAP_S apart from 0.5 s: the events and (time, label)."""
    events, labels = [], []
    for k, (label, group) in enumerate(scripted):
        t = 0.5 + k * GAP_S
        labels.append((t, label))
        events += [replace(e, at=e.at + t, until=None if e.until is None else e.until + t) for e in group]
    return events, labels


def run_bench(hall: np.ndarray, layout: Layout, scripted: list[tuple[str, list[Event]]], opts: MappingOptions,
              live: LiveOptions, pairs: int, seed: int, progress: bool = False) -> dict:
    """Every scripted event seen by the cameras, timed, checked and compared with a rebuild."""
    events, labels = schedule(scripted)
    world = World(hall, events, seed)
    seconds = labels[-1][0] + GAP_S
    frames = simulated_frames(world, layout, live.fps, seconds)
    livemap = LiveMap(layout, next(frames), opts, live, progress=progress)
    robots = VersionedPlanners()
    robots.plan(livemap.graphs, livemap.versions, *random_pairs(livemap.free, 1, seed)[0])
    rows = []
    try:
        with progress_bar(progress) as bar:
            task = bar.add_task("frames", total=int(round(seconds * live.fps))) if bar else None
            for frame in frames:
                log = livemap.step(frame)
                statics = [e for e in log if e["kind"] == "static"]
                if statics:
                    rows.append(measure(livemap, robots, frame, statics, _label(labels, frame.t), layout, opts, pairs, seed))
                if bar:
                    bar.update(task, advance=1)
    finally:
        livemap.close()
    return {"events": rows, "summary": summarise(rows, layout)}


def _label(labels: list[tuple[float, str]], t: float) -> str:
    current = [(at, name) for at, name in labels if at <= t + 1e-9]
    at, name = current[-1]
    return name if t - at < 1e-6 else f"{name} (undone)" if "undone" in name else f"{name} (settling)"


def measure(livemap: LiveMap, robots: VersionedPlanners, frame: Frame, statics: list[dict], kind: str,
            layout: Layout, opts: MappingOptions, pairs: int, seed: int) -> dict:
    """One frame's update: its times, a rebuild of the cameras concerned, validity and paths."""
    cams = sorted({c for e in statics for c in e["cameras"]})
    per_cam = [e["detect_ms"] + e["segment_ms"] + e["repair_ms"] for e in statics]
    transition_ms = statics[0]["transition_ms"]
    cpu_ms = max(e["cpu_ms"] for e in statics) + statics[0]["transition_cpu_ms"]
    rebuilt, rebuild_ms, rebuild_cpu_ms = rebuild(livemap, frame, cams, layout, opts)
    graphs = livemap.graphs
    ratio, missing, replan_ms = compare_paths(robots, livemap, [rebuilt.get(g.id, g) for g in graphs], pairs, seed)
    return {
        "kind": kind, "frame": frame.index, "cameras": cams, "area_px": int(sum(e["area_px"] for e in statics)),
        "view_fraction": round(max(e["area_px"] / (layout.camera(e["camera"]).rect[2] *
                                                  layout.camera(e["camera"]).rect[3]) for e in statics), 5),
        "detection_ms": round(max(e["detect_ms"] for e in statics), 3),
        "segmentation_ms": round(max(e["segment_ms"] for e in statics), 3),
        "repair_ms": round(max(e["repair_ms"] for e in statics), 3),
        "transition_ms": round(transition_ms, 3),
        "transition_serial_ms": round(statics[0]["transition_serial_ms"], 3),
        "total_ms": round(max(per_cam) + transition_ms, 3),
        "cpu_ms": round(cpu_ms, 3), "rebuild_cpu_ms": round(rebuild_cpu_ms, 3),
        "cpu_speedup": round(rebuild_cpu_ms / max(1e-6, cpu_ms), 1),
        "rebuild_ms": round(rebuild_ms, 3),
        "speedup": round(rebuild_ms / max(1e-6, max(per_cam) + transition_ms), 1),
        "waypoints_changed": int(sum(e["waypoints_removed"] + e["waypoints_added"] for e in statics)),
        "transitions_changed": statics[0]["transitions_changed"],
        "valid": valid(livemap),
        "path_ratio": ratio, "paths_missing": missing, "replan_ms": round(replan_ms, 3),
        "robot_ms": round(max(per_cam) + transition_ms + replan_ms, 3),
    }


def rebuild(livemap: LiveMap, frame: Frame, cams: list[int], layout: Layout,
            opts: MappingOptions) -> tuple[dict[int, CameraGraph], float, float]:
    """Each camera concerned mapped again from scratch (its whole frame segmented, GNG from the
    start) on the occupancy the live map holds; the slowest camera's time, wall and CPU."""
    graphs, slowest, slowest_cpu = {}, 0.0, 0.0
    for cid in cams:
        cam = livemap.cameras[cid]
        started, cpu = time.perf_counter(), time.process_time()
        segment_view(frame.views[cid])
        mine = [t for pair, ts in livemap.transitions.items() if cid in pair for t in ts]
        graphs[cid], _ = build_camera_graph(cid, cam.view, layout, mine, opts, livemap.backend,
                                            safe_local=cam.graph.free)
        slowest = max(slowest, (time.perf_counter() - started) * 1000)
        slowest_cpu = max(slowest_cpu, (time.process_time() - cpu) * 1000)
    return graphs, slowest, slowest_cpu


def valid(livemap: LiveMap) -> bool:
    """The issue's checks on every camera: waypoints free, edges clear (the exact walk), every
    free area of min_component_px one graph piece, transition points attached to waypoints they
    see, and both neighbours holding the same points."""
    graphs = {g.id: g for g in livemap.graphs}
    for g in graphs.values():
        local = g.waypoints - np.array(g.subview[:2], dtype=np.float64)
        if not all(point_free(g.free, x, y) for x, y in local):
            return False
        if not all(segment_clear(g.free, *local[i], *local[j]) for i, j in g.edges):
            return False
        if not FreeAreas(g.free, livemap.opts.min_component_px).one_piece_each(local, g.edges):
            return False
        for tp in g.transition_points:
            tx, ty = tp.point[0] - g.subview[0], tp.point[1] - g.subview[1]
            if point_free(g.free, tx, ty) and not tp.attached:
                return False
            if not all(segment_clear(g.free, tx, ty, *local[i]) for i in tp.attached):
                return False
    for a, b in livemap.transitions:
        mine = [(tp.key, tp.point) for tp in graphs[a].transition_points if tp.neighbour == b]
        theirs = [(tp.key, tp.point) for tp in graphs[b].transition_points if tp.neighbour == a]
        if mine != theirs:
            return False
    return True


def compare_paths(robots: VersionedPlanners, livemap: LiveMap, rebuilt: list[CameraGraph], pairs: int,
                  seed: int) -> tuple[float | None, int, float]:
    """Summed D-A* path length on the live graphs over that on the rebuilt ones (pairs both solve),
    how many pairs the live graphs miss that the rebuilt ones solve, and how long a robot waits for
    its new path after the change (the changed cameras' agents rebuilt, one query)."""
    graphs = livemap.graphs
    free = planning_occupancy(graphs, _shape(graphs))
    reference = Planners.from_cameras(rebuilt)
    ours = theirs = 0.0
    missing = 0
    replan_ms = None
    for start, goal in random_pairs(free, pairs, seed):
        began = time.perf_counter()
        try:
            mine = robots.plan(graphs, livemap.versions, start, goal).length(free)
        except PlanningError:
            mine = None
        if replan_ms is None:
            replan_ms = (time.perf_counter() - began) * 1000
        try:
            other = reference.plan("dastar", start, goal).length(free)
        except PlanningError:
            continue
        if mine is None:
            missing += 1
            continue
        ours += mine
        theirs += other
    return (round(ours / theirs, 4) if theirs else None), missing, replan_ms or 0.0


def _shape(graphs: list[CameraGraph]) -> tuple[int, int]:
    return (max(g.subview[1] + g.subview[3] for g in graphs), max(g.subview[0] + g.subview[2] for g in graphs))


def summarise(rows: list[dict], layout: Layout) -> dict:
    """Percentiles over every update, the goals on the changes up to 5 % of a view, what dominates."""
    if not rows:
        return {"p50_ms": None, "p95_ms": None, "rebuild_p50_ms": None}
    total = np.array([r["total_ms"] for r in rows])
    rebuild_ms = np.array([r["rebuild_ms"] for r in rows])
    small = [r for r in rows if r["view_fraction"] <= GOAL_AREA]
    p95_small = float(np.percentile([r["total_ms"] for r in small], 95)) if small else None
    ratio_small = float(np.median([r["speedup"] for r in small])) if small else None
    parts = {k: float(np.mean([r[k] for r in rows])) for k in ("detection_ms", "segmentation_ms", "repair_ms",
                                                                 "transition_ms")}
    ratios = [r["path_ratio"] for r in rows if r["path_ratio"] is not None]
    return {
        "p50_ms": round(float(np.percentile(total, 50)), 3), "p95_ms": round(float(np.percentile(total, 95)), 3),
        "rebuild_p50_ms": round(float(np.percentile(rebuild_ms, 50)), 3),
        "speedup_p50": round(float(np.percentile(rebuild_ms, 50) / max(1e-6, np.percentile(total, 50))), 1),
        "p95_ms_up_to_5pct": None if p95_small is None else round(p95_small, 3),
        "p95_cpu_ms_up_to_5pct": None if not small else round(float(np.percentile([r["cpu_ms"] for r in small], 95)), 3),
        "cpu_speedup_median_up_to_5pct": None if not small else round(float(np.median([r["cpu_speedup"] for r in small])), 1),
        "speedup_median_up_to_5pct": None if ratio_small is None else round(ratio_small, 1),
        "goal_p95_met": p95_small is not None and p95_small <= GOAL_MS,
        "goal_speedup_met": ratio_small is not None and ratio_small >= GOAL_SPEEDUP,
        "mean_ms": {k: round(v, 3) for k, v in parts.items()},
        "dominant": max(parts, key=parts.get),
        "all_valid": all(r["valid"] for r in rows),
        "path_ratio_worst": None if not ratios else max(ratios, key=lambda r: abs(r - 1.0)),
        "paths_missing": int(sum(r["paths_missing"] for r in rows)),
        "replan_p95_ms": round(float(np.percentile([r["replan_ms"] for r in rows], 95)), 3),
        "robot_p95_ms": round(float(np.percentile([r["robot_ms"] for r in rows], 95)), 3),
        "goal_robot_met": bool(np.percentile([r["robot_ms"] for r in rows], 95) <= GOAL_ROBOT_MS),
    }


def report(result: dict) -> None:
    header = ["event", "cams", "area px", "detect ms", "segment ms", "repair ms", "transit ms", "total ms", "cpu ms",
              "rebuild ms", "x faster", "wp changed", "valid", "path ratio", "replan ms", "robot ms"]
    rows = [[r["kind"], ",".join(map(str, r["cameras"])), r["area_px"], r["detection_ms"], r["segmentation_ms"],
             r["repair_ms"], r["transition_ms"], r["total_ms"], r["cpu_ms"], r["rebuild_ms"], r["speedup"],
             r["waypoints_changed"],
             r["valid"], r["path_ratio"], r["replan_ms"], r["robot_ms"]] for r in result["events"]]
    print_table("bench dynamic: a change of the warehouse to a valid graph, against a full rebuild", header, rows)
    s = result["summary"]
    print(json.dumps(s, indent=1))
