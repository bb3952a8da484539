"""`discmahn-soc bench fleet`: many robots on the built-in warehouse, seen, driven and coordinated
by the cameras, judged by the simulator's truth.

For each fleet size: the cameras map their first frames (robots erased), with waypoint graphs
for the D-A* routes (`TrafficOptions.route_epochs`); robots start at seeded drop stations and are handed random pick-and-drop
tasks (`robots.tasks.Dispatcher`) for `--seconds` of simulated time (the simulation runs faster
than real time, so a simulated hour is not waited for), then get `--drain` seconds to finish what
they hold. Reported per size: tasks done in the window and per simulated hour, the mean task
time over the robot's free-flow time on its own paths (alone, same dynamics), collisions and
obstacle touches (the truth's bodies), deadlocks detected and broken, tasks never finished,
camera-to-camera messages per task and the localisation error p95. The baseline of the same run
is the single robot: at 16 robots the issue asks for at least 0.7 x 16 times its rate.
"""
from __future__ import annotations

import argparse
import json
import time

from discmahn.config import MappingOptions, RobotOptions, TrafficOptions, check_seed
from discmahn.console import print_table
from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.layout import builtin_layout
from discmahn.robots.command import route_options
from discmahn.robots.fleet import Fleet
from discmahn.robots.tasks import Dispatcher, random_starts, reachable, stations
from discmahn.world import World

GOAL_SCALING, GOAL_SIZE = 0.7, 16  # tasks per hour at 16 robots >= 0.7 x 16 x one robot's


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("fleet", help="issue 9: robots on the built-in warehouse, tasks per hour, collisions, "
                                            "deadlocks, localisation")
    p.add_argument("--robots", default="1,4,8,16,32", help="fleet sizes, comma-separated")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated seconds of tasks per fleet size")
    p.add_argument("--drain", type=float, default=90.0, help="simulated seconds to finish the tasks held")
    p.add_argument("--seed", type=int, default=MappingOptions().seed)
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.set_defaults(func=run)


def sizes(text: str, limit: int) -> list[int]:
    """The fleet sizes of a comma-separated list, each 1..limit."""
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"--robots must be comma-separated integers, got {text!r}") from None
    bad = [k for k in out if not 1 <= k <= limit]
    if bad:
        raise InputError(f"--robots: {bad[0]} is not between 1 and {limit} (the marker dictionary's size)")
    return out


def fleet_run(k: int, seconds: float, drain: float, seed: int, robot: RobotOptions = RobotOptions(),
              traffic: TrafficOptions = TrafficOptions()) -> dict:
    """One fleet size on the built-in warehouse: the summary of its run, and its wall time."""
    free = warehouse(seed=seed)
    layout = builtin_layout()
    world = World(free, [], seed)
    picks, drops = stations(free, layout, robot, traffic)
    began = time.perf_counter()
    fleet = Fleet(world, layout, random_starts(drops, k, robot, traffic, seed), robot, traffic,
                  route=route_options(traffic, seed))
    fleet.dispatcher = Dispatcher(reachable(picks, fleet.roadmap), reachable(drops, fleet.roadmap), robot, traffic,
                                  seed)
    fleet.run(seconds, drain)
    out = fleet.summary(seconds)
    out["wall_s"] = round(time.perf_counter() - began, 1)
    out["wall_per_simulated_s"] = round(out["wall_s"] / max(fleet.t, 1e-9), 3)
    return out


def run(args: argparse.Namespace) -> int:
    check_seed(args.seed)
    robot = RobotOptions()
    from discmahn.robots.body import dictionary_size

    ks = sizes(args.robots, dictionary_size(robot.dictionary))
    for name in ("seconds", "drain"):
        value = getattr(args, name)
        if not (value == value and 0 < value < 1e6) and not (name == "drain" and value == 0):
            raise InputError(f"--{name} must be a number > 0, got {value}")
    runs = [fleet_run(k, args.seconds, args.drain, args.seed, robot) for k in ks]
    scaling = scaling_of(runs)
    if args.json:
        print(json.dumps({"runs": runs, "scaling": scaling}, indent=1))
        return 0
    print_table("bench fleet (built-in warehouse, simulated time)",
                ["robots", "tasks", "tasks/h", "task/free-flow", "collisions", "touches", "deadlocks", "unfinished",
                 "msgs/task", "loc p95 px", "loc p95 deg", "wall/sim s"],
                [[r["robots"], r["tasks_done"], r["tasks_per_hour"], r["mean_task_ratio"], r["collisions"],
                  r["obstacle_touches"], r["deadlocks_detected"], r["unfinished"], r["messages_per_task"],
                  r["loc_err_p95_px"], r["loc_err_p95_deg"], r["wall_per_simulated_s"]] for r in runs], width=160)
    for k, ratio in scaling.items():
        print(f"{k} robots: {ratio} x ({k} x the single robot's tasks per hour); goal at {GOAL_SIZE}: >= {GOAL_SCALING}")
    return 0


def scaling_of(runs: list[dict]) -> dict[str, float]:
    """Tasks per hour of each fleet over its size times the single robot's (same run)."""
    one = next((r["tasks_per_hour"] for r in runs if r["robots"] == 1), None)
    if not one:
        return {}
    return {str(r["robots"]): round(r["tasks_per_hour"] / (r["robots"] * one), 3) for r in runs if r["robots"] > 1}
