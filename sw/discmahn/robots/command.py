"""`discmahn-soc simulate --builtin --robots K`: the fleet on the built-in warehouse, as a video and a log.

Robots start at seeded drop stations and are handed `--tasks` random pick-and-drop tasks in all
(or, with `--robots-file`, the robots and tasks the file names). The run ends when every task
has ended (done, or reported impossible) or at `--seconds`. It writes `robots.mp4` (the cameras'
occupancy, each camera's view, each robot's body where the truth has it, the owning camera's
estimate, the path it may drive now, the nodes it holds in the next seconds and its D-A* route)
and `log.json` (tasks, plans, hand-overs, deadlocks, the summary) into a fresh folder.

With `--events`, people, forklifts and pallets come and go as scripted; every camera then reads
its whole frame each frame and reports what changed as blocked (`watch`): the robots wait for
it and plan around what stays.

A robots file (TOML):

    [[robot]]
    marker = 3              # its ArUco id (and the robot's name)
    at = [120.0, 35.0]      # global px
    heading = 0.0           # radians, optional

    [[task]]
    robot = 3
    pick = [900.0, 455.0]
    drop = [300.0, 1300.0]
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cv2
import numpy as np

from discmahn.colours import camera_colour
from discmahn.config import (
    LiveOptions,
    MappingOptions,
    RobotOptions,
    TrafficOptions,
    read_toml,
    typed,
)
from discmahn.console import progress_bar
from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.layout import builtin_layout
from discmahn.outputs import check_out_folder, fresh_folder
from discmahn.robots.body import Pose
from discmahn.robots.fleet import Fleet, Task
from discmahn.robots.tasks import Dispatcher, random_starts, reachable, stations
from discmahn.world import World, load_events

VIDEO_SCALE = 0.5
HOLD_STEPS = 30  # the reservations drawn: the next 3 s of each plan


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The robot options of `simulate`."""
    p.add_argument("--robots", type=int, help="this many robots, seen and driven by the cameras")
    p.add_argument("--tasks", type=int, help="random pick-and-drop tasks in all (default: 2 per robot)")
    p.add_argument("--robots-file", type=Path, help="a TOML file of [[robot]] and [[task]] tables instead")


def run(args: argparse.Namespace) -> int:
    check_out_folder(args.out)
    if args.frames is not None:
        raise InputError("--robots runs on the simulated warehouse, not on --frames")
    if args.robots is not None and args.robots_file is not None:
        raise InputError("give --robots or --robots-file, not both")
    robot, traffic = RobotOptions(), TrafficOptions()
    live = LiveOptions(fps=args.fps, persist_s=args.persist)  # checked here, before the world is built
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        raise InputError(f"--seconds must be a number > 0, got {args.seconds}")
    layout = builtin_layout()
    starts, tasks = load_robots(args.robots_file) if args.robots_file is not None else (None, None)
    if starts is None and args.robots < 1:
        raise InputError(f"--robots must be at least 1, got {args.robots}")
    if args.tasks is not None and args.tasks < 0:
        raise InputError(f"--tasks must be >= 0, got {args.tasks}")
    events = load_events(args.events, layout.map_size) if args.events is not None else []
    free = warehouse(seed=args.seed)
    world = World(free, events, args.seed)
    picks, drops = stations(free, layout, robot, traffic)
    if starts is None:
        starts = random_starts(drops, args.robots, robot, traffic, args.seed)
    fleet = Fleet(world, layout, starts, robot, traffic, fps=args.fps, route=route_options(traffic, args.seed))
    if events:
        fleet.watch_obstacles(live)
    if tasks is None:
        n = 2 * len(starts) if args.tasks is None else args.tasks
        dispatcher = Dispatcher(reachable(picks, fleet.roadmap), reachable(drops, fleet.roadmap), robot, traffic,
                                args.seed)
        taken = []
        for k in range(n):
            m = sorted(starts)[k % len(starts)]
            tid, pick, drop = dispatcher.next(m, taken)
            taken += [pick, drop]
            fleet.assign(Task(tid, m, pick, drop))
    else:
        for task in tasks:
            fleet.assign(task)
    seconds = args.seconds or 600.0
    with fresh_folder(args.out) as tmp:
        summary = simulate(fleet, seconds, tmp, progress=not args.quiet)
    print(f"{summary['tasks_done']} tasks done, {summary['impossible']} impossible, {summary['unfinished']} unfinished, "
          f"{summary['collisions']} collisions, {summary['obstacle_touches']} obstacle touches, "
          f"{summary['hit_by_movers']} hits by movers, {summary['deadlocks_detected']} deadlocks in {summary['simulated_s']} s; "
          f"wrote {args.out / 'robots.mp4'} and {args.out / 'log.json'}")
    return 0


def route_options(traffic: TrafficOptions, seed: int) -> MappingOptions | None:
    """The mapping the D-A* routes go over (None: no routes, legs planned on the whole roadmap)."""
    return MappingOptions(epochs=traffic.route_epochs, seed=seed) if traffic.route_epochs else None


def simulate(fleet: Fleet, seconds: float, out: Path, progress: bool) -> dict:
    """Run until every task has ended or `seconds`; the video and the log into `out`."""
    w, h = fleet.layout.map_size
    size = (int(w * VIDEO_SCALE), int(h * VIDEO_SCALE))
    video = cv2.VideoWriter(str(out / "robots.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fleet.fps, size)
    if not video.isOpened():
        raise InputError("OpenCV cannot write an MP4 video (mp4v) here")
    backdrop = background(fleet)
    try:
        with progress_bar(progress) as bar:
            task = bar.add_task("frames", total=int(seconds * fleet.fps)) if bar else None
            while fleet.busy() and fleet.t < seconds:
                fleet.step()
                video.write(cv2.resize(draw(fleet, backdrop), size, interpolation=cv2.INTER_AREA))
                if bar:
                    bar.update(task, advance=1)
    finally:
        video.release()
    summary = fleet.summary(max(fleet.t, 1e-9))
    (out / "log.json").write_text(json.dumps({
        "fps": fleet.fps, "summary": summary, "tasks": [t.log() for t in fleet.done] +
        [t.log() for s in fleet.robots.values() for t in s.tasks], "events": fleet.events}, indent=1, default=float) + "\n")
    return summary


def background(fleet: Fleet) -> np.ndarray:
    """The cameras' occupancy and their views' borders (BGR, full size)."""
    image = np.where(fleet.free[..., None], np.uint8(235), np.uint8(70)).repeat(3, axis=2)
    for cam in fleet.layout.cameras:
        x0, y0, cw, ch = cam.rect
        cv2.rectangle(image, (x0, y0), (x0 + cw - 1, y0 + ch - 1), _bgr(camera_colour(cam.id)), 2)
    return image


def draw(fleet: Fleet, backdrop: np.ndarray) -> np.ndarray:
    """One video frame: reservations (dots), routes (thin), cleared stretches (thick), bodies
    (truth, circles) and the owners' estimates (crosses in the owning camera's colour)."""
    image = backdrop.copy()
    pts = fleet.roadmap.points
    for m, state in fleet.robots.items():
        colour = _bgr(camera_colour(m + 3))
        if len(state.route) > 1:
            cv2.polylines(image, [np.rint(state.route).astype(np.int32)], False, (200, 200, 200), 1, cv2.LINE_AA)
        plan = fleet.traffic.plans.get(m)
        if plan is not None:
            p = fleet.traffic.progress[m]
            start = plan.visits[p].start
            held = {plan.steps[k][0] for k in range(max(0, start - plan.visits[0].start),
                                                      min(len(plan.steps), start - plan.visits[0].start + HOLD_STEPS))}
            for n in held:
                cv2.circle(image, (int(pts[n][0]), int(pts[n][1])), 2, colour, -1)
        if len(state.path) > 1:
            cv2.polylines(image, [np.rint(state.path).astype(np.int32)], False, colour, 3, cv2.LINE_AA)
        mo = state.agv.motion
        centre = (round(mo.x), round(mo.y))
        cv2.circle(image, centre, int(fleet.opts.radius_px), colour, 2, cv2.LINE_AA)
        tip = (round(mo.x + fleet.opts.radius_px * math.cos(mo.heading)),
               round(mo.y + fleet.opts.radius_px * math.sin(mo.heading)))
        cv2.line(image, centre, tip, colour, 2, cv2.LINE_AA)
        s = fleet.estimates.get(m)
        if s is not None:
            c = _bgr(camera_colour(s.camera))
            x, y = round(s.pose.x), round(s.pose.y)
            cv2.drawMarker(image, (x, y), c, cv2.MARKER_CROSS, 12, 2)
    cv2.putText(image, f"t = {fleet.t:5.1f} s  done {sum(t.done is not None for t in fleet.done)}",
                (30, image.shape[0] - 30), cv2.FONT_HERSHEY_SIMPLEX, 1.4, (20, 20, 20), 3)
    return image


def _bgr(rgb) -> tuple[int, int, int]:
    r, g, b = rgb
    return int(b * 255), int(g * 255), int(r * 255)


def load_robots(path: Path) -> tuple[dict[int, Pose], list[Task]]:
    """The robots and tasks of a robots file, every field checked (one-line InputError)."""
    doc = read_toml(path, "robots")
    unknown = sorted(set(doc) - {"robot", "task"})
    if unknown:
        raise InputError(f"{path}: unknown top-level fields {unknown} (a robots file has [[robot]] and [[task]] tables)")
    robots = doc.get("robot", [])
    if not isinstance(robots, list) or not robots:
        raise InputError(f"{path}: no [[robot]] tables")
    starts: dict[int, Pose] = {}
    for k, table in enumerate(robots):
        where = f"{path}: robot {k + 1}"
        _fields(table, {"marker", "at", "heading"}, where)
        marker = typed(table, "marker", int, where=where)
        x, y = _point(table, "at", where)
        if marker in starts:
            raise InputError(f"{where}: marker {marker} is already another robot's (markers name the robots)")
        starts[marker] = Pose(x, y, float(typed(table, "heading", float, 0.0, where)))
    tasks = []
    for k, table in enumerate(doc.get("task", [])):
        where = f"{path}: task {k + 1}"
        _fields(table, {"robot", "pick", "drop"}, where)
        marker = typed(table, "robot", int, where=where)
        if marker not in starts:
            raise InputError(f"{where}: robot {marker} is not in the file")
        tasks.append(Task(k, marker, _point(table, "pick", where), _point(table, "drop", where)))
    return starts, tasks


def _fields(table: object, allowed: set[str], where: str) -> None:
    if not isinstance(table, dict):
        raise InputError(f"{where}: not a table")
    extra = sorted(set(table) - allowed)
    if extra:
        raise InputError(f"{where}: unknown field '{extra[0]}' (allowed: {', '.join(sorted(allowed))})")


def _point(table: dict, key: str, where: str) -> tuple[float, float]:
    value = typed(table, key, list, where=where)
    if len(value) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                  for v in value):
        raise InputError(f"{where}: field '{key}' must be [x, y] (two numbers), got {value!r}")
    return float(value[0]), float(value[1])
