"""`discmahn-soc bench mapf`: Moving AI scenarios as multi-agent benchmarks on the camera grid.

The map is drawn at `--cell-px` pixels a cell and split into a camera grid; agents 1..n of a
scenario file start together, each a robot 0.8 of a cell across (two never pass side by side in
a one-cell aisle), each with one trip to its goal. The cameras' traffic rules run as in the hall
(reservations per camera, their order, the robots' pure pursuit and physics); robots so small
carry no marker, so the cameras' estimate is the simulator's pose (`fleet.TruthPoses`: bench
fleet measures the localisation). Reported per scenario file and n: the share of agents that
arrive within `--seconds`, the sum of their travel times over the sum of each agent's own
optimal time (the robot alone on its shortest roadmap path, with its dynamics: a lower bound),
the same over the scenario's optimal lengths at top speed, the makespan, and wall time per
simulated second.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from discmahn import cliargs
from discmahn.bench.scenarios import load_scenarios
from discmahn.config import CameraGrid, RobotOptions, TrafficOptions
from discmahn.console import print_table
from discmahn.errors import InputError
from discmahn.layout import grid_layout
from discmahn.occupancy import load_movingai
from discmahn.robots.body import Pose
from discmahn.robots.fleet import Fleet, Floor, Task, TruthPoses, free_flow_time
from discmahn.robots.roadmap import Roadmap

BODY_CELLS = 0.8  # a robot is this much of a cell across
GOAL_ARRIVED, GOAL_SOC, GOAL_AGENTS = 1.0, 1.3, 50


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("mapf", help="issue 9: Moving AI scenarios, n agents at once on the camera grid")
    p.add_argument("--movingai", type=Path, required=True, help="a Moving AI .map file")
    p.add_argument("--scen", type=Path, nargs="+", required=True, help="its scenario files")
    p.add_argument("--cell-px", type=int, default=40, help="pixels per cell (a robot is 0.8 of a cell across)")
    p.add_argument("--agents", default="10,25,50,100", help="agent counts, comma-separated")
    grid = CameraGrid()
    p.add_argument("--grid", type=cliargs.grid, default=(grid.rows, grid.cols), help="RxC cameras")
    p.add_argument("--seconds", type=float, default=600.0, help="simulated seconds before the rest count as failed")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=run)


def options(cell_px: int) -> tuple[RobotOptions, TrafficOptions]:
    """The robot and the lattice for a cell size: the body 0.8 of a cell, one node a cell, cells
    side by side not in conflict (2 radii plus the margin is just under a cell)."""
    if cell_px < 24:
        raise InputError(f"--cell-px must be at least 24 (a robot {BODY_CELLS} of a cell across needs room to "
                         f"steer), got {cell_px}")
    radius = BODY_CELLS * cell_px / 2.0
    robot = replace(RobotOptions(), radius_px=radius, dictionary="DICT_4X4_1000")
    traffic = replace(TrafficOptions(), grid_px=cell_px, node_margin_px=0.5,
                      conflict_margin_px=(1.0 - BODY_CELLS) * cell_px * 0.99)
    return robot, traffic


def counts(text: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--agents must be comma-separated integers, got {text!r}") from None
    if any(n < 1 for n in out):
        raise InputError(f"--agents must all be at least 1, got {text!r}")
    return out


def run_mapf(free: np.ndarray, grid: tuple[int, int], scenarios: list, n: int, cell_px: int, seconds: float) -> dict:
    """The first n agents of a scenario list at once: success, cost ratios, makespan, wall time."""
    if n > len(scenarios):
        raise InputError(f"--agents {n}: the scenario file has only {len(scenarios)} agents")
    robot, traffic = options(cell_px)
    h, w = free.shape
    layout = grid_layout((w, h), grid[0], grid[1])
    centre = lambda c: (c[0] * cell_px + (cell_px - 1) / 2.0, c[1] * cell_px + (cell_px - 1) / 2.0)  # noqa: E731
    agents = scenarios[:n]
    starts = {m: Pose(*centre(a.start), 0.0) for m, a in enumerate(agents)}
    began = time.perf_counter()
    fleet = Fleet(Floor(free), layout, starts, robot, traffic, occupancy=free, localiser=TruthPoses(layout),
                  lattice_offset=(cell_px - 1) / 2.0)  # a node in the middle of each cell
    for m, a in enumerate(agents):
        fleet.assign(Task(m, m, centre(a.goal), centre(a.goal)))
    while fleet.busy() and fleet.t < seconds:
        fleet.step()
    wall = time.perf_counter() - began
    arrived = [t for t in fleet.done if t.done is not None]
    alone = [own_time(fleet.roadmap, centre(a.start), centre(a.goal), robot, fleet.dt) for a in agents]
    travel = {t.robot: t.done - t.assigned for t in arrived}
    s = fleet.summary(max(fleet.t, 1e-9))
    return {
        "agents": n, "success": round(len(arrived) / n, 4),
        "soc_ratio": round(sum(travel.values()) / sum(alone[m] for m in travel), 3) if travel else None,
        "soc_ratio_geometric": round(sum(travel.values()) / sum(agents[m].optimal * cell_px / robot.max_speed_px_s
                                                             for m in travel), 3) if travel else None,
        "makespan_s": round(max(travel.values()), 2) if travel else None,
        "collisions": s["collisions"], "obstacle_touches": s["obstacle_touches"],
        "deadlocks_detected": s["deadlocks_detected"], "simulated_s": s["simulated_s"],
        "wall_per_simulated_s": round(wall / max(fleet.t, 1e-9), 3),
    }


def own_time(roadmap: Roadmap, start: tuple[float, float], goal: tuple[float, float], robot: RobotOptions,
             dt: float) -> float:
    """The robot alone on its shortest roadmap path from start to goal, at its own dynamics."""
    s, g = roadmap.nearest(*start), roadmap.nearest(*goal)
    dist = roadmap.distances(g)
    path, n = [s], s
    while n != g:
        n = min(roadmap.neighbours[n], key=lambda e: dist[e[0]] + e[1])[0]
        path.append(n)
    return free_flow_time([roadmap.points[v] for v in path], robot, dt, 5.0)


def run(args: argparse.Namespace) -> int:
    ns = counts(args.agents)
    if not (args.seconds == args.seconds and args.seconds > 0):
        raise InputError(f"--seconds must be a number > 0, got {args.seconds}")
    options(args.cell_px)
    free = load_movingai(args.movingai, args.cell_px)
    cells = (free.shape[1] // args.cell_px, free.shape[0] // args.cell_px)
    runs = []
    for scen in args.scen:
        scenarios = load_scenarios(scen, cells)
        for n in ns:
            runs.append({"scen": scen.name, **run_mapf(free, args.grid, scenarios, n, args.cell_px, args.seconds)})
    if args.json:
        print(json.dumps({"runs": runs}, indent=1))
        return 0
    print_table(f"bench mapf ({args.movingai.name}, {args.cell_px} px a cell, robots {BODY_CELLS} of a cell across)",
                ["scenario", "agents", "arrived", "SoC / own optimum", "SoC / scenario optimum", "makespan s",
                 "collisions", "touches", "deadlocks", "wall / sim s"],
                [[r["scen"], r["agents"], r["success"], r["soc_ratio"], r["soc_ratio_geometric"], r["makespan_s"],
                  r["collisions"], r["obstacle_touches"], r["deadlocks_detected"], r["wall_per_simulated_s"]]
                 for r in runs], width=160)
    print(f"goals at {GOAL_AGENTS} agents: all arrive ({GOAL_ARRIVED:.0%}), SoC within {GOAL_SOC}x the lower bound")
    return 0
