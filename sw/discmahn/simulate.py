"""`discmahn-soc simulate`: the built-in warehouse as a sequence of frames, the cameras keeping the map live.

The world (`world.World`, its events from a TOML file) renders every camera's frame at `--fps`;
the cameras (`livemap.LiveMap`) see only those frames. A robot drives a D-A* path between two
corners of the hall and is given a new path from where it is whenever a change of the map crosses
the rest of its way. The run writes `simulation.mp4` (the planning occupancy, every camera's graph,
the transition points, the transient obstacles and the robot with its path; `--video gif`:
`simulation.gif`), `frame.png` (the frame after the first change of the map) and `log.json`
(every update, every replanning), into a fresh folder swapped in whole. A `--frames` source that
stalls ends the run: what came before is written, then the one-line error.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from discmahn.colours import camera_colour
from discmahn.config import CameraGrid, LiveOptions, MappingOptions, RobotOptions
from discmahn.console import progress_bar
from discmahn.envgen import warehouse
from discmahn.errors import InputError, PlanningError
from discmahn.frames import Frame, StalledSource, file_frames, simulated_frames, stall_guard
from discmahn.graphfile import planning_occupancy
from discmahn.layout import builtin_layout
from discmahn.lineofsight import segment_clear
from discmahn.livemap import LiveMap
from discmahn.outputs import check_out_folder, fresh_folder
from discmahn.planning.versioned import VersionedPlanners
from discmahn.robots import command as robots
from discmahn.video import FORMATS, VideoOut
from discmahn.world import World, load_events

CORNER_PX = 30  # the robot patrols between points this far inside the hall's corners
VIDEO_SCALE = 0.5  # the video is drawn at half the hall's resolution


def register(sub: argparse._SubParsersAction) -> None:
    live, opts = LiveOptions(), MappingOptions()
    p = sub.add_parser("simulate", help="the built-in warehouse frame by frame, scripted events, the map kept live")
    p.add_argument("--builtin", action="store_true", required=True, help="the built-in warehouse (seeded)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--events", type=Path, help="a TOML file of scripted events (see examples/events-*.toml)")
    src.add_argument("--frames", type=Path, help="a folder of whole-hall images (sorted by name) or a video file")
    p.add_argument("--fps", type=float, default=live.fps, help="frames per second")
    p.add_argument("--seconds", type=float, help="how long to run (default: until the last event has settled)")
    p.add_argument("--persist", type=float, default=live.persist_s, help="seconds a change must stay to join the map")
    p.add_argument("--epochs", type=int, default=opts.epochs, help="GNG epochs of the first mapping")
    p.add_argument("--seed", type=int, default=opts.seed)
    p.add_argument("--video", choices=FORMATS, default="mp4", help="the video's format (simulation.mp4 or .gif)")
    p.add_argument("--stall", type=float, default=live.stall_s,
                   help="with --frames: seconds without a frame after which the source has stalled")
    p.add_argument("--out", type=Path, default=Path("out/simulate"))
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    robots.add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.robots is not None or args.robots_file is not None:
        return robots.run(args)
    if args.events is None and args.frames is None:
        raise InputError("simulate needs --events, --frames or --robots")
    live = LiveOptions(fps=args.fps, persist_s=args.persist, stall_s=args.stall)
    opts = MappingOptions(epochs=args.epochs, seed=args.seed)
    check_out_folder(args.out)
    grid = CameraGrid()
    layout = builtin_layout(grid.rows, grid.cols, grid.view, grid.overlap)
    if args.seconds is not None and not (np.isfinite(args.seconds) and args.seconds > 0):
        raise InputError(f"--seconds must be a number > 0, got {args.seconds}")
    if args.events is not None:
        events = load_events(args.events, layout.map_size)
        seconds = args.seconds or settled_by(events, live)
        world = World(warehouse(grid.rows, grid.cols, grid.view, grid.overlap, seed=args.seed), events, args.seed)
        frames = simulated_frames(world, layout, live.fps, seconds)
        total = int(round(seconds * live.fps)) + 1
    else:
        frames = stall_guard(file_frames(args.frames, layout, live.fps), live.stall_s)
        total = None
    with fresh_folder(args.out) as tmp:
        summary = simulate(frames, layout, opts, live, tmp, total, progress=not args.quiet, video=args.video)
    print(f"{summary['frames']} frames, {summary['static_updates']} map updates, {summary['replans']} replans; "
          f"wrote {args.out / f'simulation.{args.video}'}, {args.out / 'frame.png'} and {args.out / 'log.json'}")
    if summary["stalled"]:  # what came before is written; the error says why the run ended early
        raise InputError(summary["stalled"])
    return 0


def settled_by(events: list, live: LiveOptions) -> float:
    """When the last event has happened and had time to join the map, plus a second to watch."""
    ends = [max(e.at, e.until or 0.0) for e in events]
    for e in events:
        if e.moving:
            legs = sum(float(np.hypot(bx - ax, by - ay)) for (ax, ay), (bx, by) in zip(e.path, e.path[1:]))
            ends.append(e.at + legs / e.speed)
    return max(ends) + live.persist_s + 1.0


def simulate(frames, layout, opts: MappingOptions, live: LiveOptions, out: Path, total: int | None,
             progress: bool, video: str = "mp4") -> dict:
    """Run the cameras over the frames; write the video, a still and the log into `out`. A source
    that stalls ends the run with the maps as they were (`summary["stalled"]` says so)."""
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise InputError("the frame source holds no frame")
    livemap = LiveMap(layout, first, opts, live, progress=progress)
    w, h = layout.map_size
    robot = Robot((float(CORNER_PX), float(CORNER_PX)), (float(w - CORNER_PX), float(h - CORNER_PX)))
    size = (int(w * VIDEO_SCALE), int(h * VIDEO_SCALE))
    movie = VideoOut(out / f"simulation.{video}", live.fps, size, video)
    log: list[dict] = []
    still = None
    count = 1
    stalled = None
    try:
        robot.replan(livemap, first.t, log)
        layer = graph_layer(livemap)
        movie.write(cv2.resize(draw_frame(layer, livemap, robot, first), size, interpolation=cv2.INTER_AREA))
        with progress_bar(progress) as bar:
            task = bar.add_task("frames", total=total) if bar else None
            for frame in _until_stalled(frames, log):
                updates = livemap.step(frame)
                _warn(updates)
                log.extend(updates)
                statics = [u for u in updates if u["kind"] == "static"]
                if statics:
                    layer = graph_layer(livemap)
                    if not len(robot.path) or robot.crosses([u["rect"] for u in statics]):
                        robot.replan(livemap, frame.t, log)
                robot.drive(1.0 / live.fps, livemap, frame.t, log)
                picture = draw_frame(layer, livemap, robot, frame)
                movie.write(cv2.resize(picture, size, interpolation=cv2.INTER_AREA))
                if statics and still is None:
                    still = picture
                count += 1
                if bar:
                    bar.update(task, advance=1)
        stalled = next((e["problem"] for e in log if e["kind"] == "stalled"), None)
    finally:
        movie.close()
        livemap.close()
    cv2.imwrite(str(out / "frame.png"), still if still is not None else draw_frame(layer, livemap, robot, first))
    summary = {"frames": count, "static_updates": sum(e["kind"] == "static" for e in log),
               "replans": sum(e["kind"] == "replan" for e in log), "versions": livemap.versions, "stalled": stalled}
    (out / "log.json").write_text(json.dumps({"fps": live.fps, "persist_s": live.persist_s, "summary": summary,
                                              "updates": log}, indent=1) + "\n")
    return summary


def _until_stalled(frames, log: list[dict]):
    """The frames, until the source stalls (logged; the cameras keep the maps they have)."""
    try:
        yield from frames
    except StalledSource as exc:
        log.append({"kind": "stalled", "problem": str(exc)})


def _warn(updates: list[dict]) -> None:
    """Frames the cameras could not use are one line each on stderr; the run goes on."""
    for u in updates:
        if u["kind"] in ("skipped", "blank"):
            print(f"discmahn-soc: warning: {u['problem']}", file=sys.stderr)


class Robot:
    """A point robot that drives its path and patrols between two points."""

    def __init__(self, start: tuple[float, float], goal: tuple[float, float]) -> None:
        self.at = np.array(start)
        self.goal = np.array(goal)
        self.home = np.array(start)
        self.path = np.zeros((0, 2))
        self.planners = VersionedPlanners()

    def replan(self, livemap: LiveMap, t: float, log: list[dict]) -> None:
        """A new D-A* path from where the robot is (logged with the time it took)."""
        began = time.perf_counter()
        free = planning_occupancy(livemap.graphs, livemap.free.shape)
        try:
            path = self.planners.plan(livemap.graphs, livemap.versions, tuple(self.at), tuple(self.goal))
            self.path = path.waypoints(free)
            length = float(np.hypot(*np.diff(self.path, axis=0).T).sum())
        except PlanningError as exc:
            self.path = np.zeros((0, 2))
            log.append({"t": round(t, 4), "kind": "no_path", "problem": str(exc)})
            return
        log.append({"t": round(t, 4), "kind": "replan", "from": self.at.round(1).tolist(), "length": round(length, 1),
                    "ms": round((time.perf_counter() - began) * 1000, 3), "versions": livemap.versions})

    def crosses(self, rects: list[list[int]]) -> bool:
        """True when the rest of the path meets one of the changed rectangles."""
        pts = np.vstack([self.at[None], self.path]) if len(self.path) else self.at[None]
        for x, y, w, h in rects:
            mask = np.ones((h + 2, w + 2), dtype=bool)
            mask[1:-1, 1:-1] = False
            origin = np.array([x - 1, y - 1], dtype=float)
            for a, b in zip(pts, pts[1:]):
                if _meets_box(a, b, (x, y, w, h)) and not segment_clear(mask, *(a - origin), *(b - origin)):
                    return True
        return False

    def drive(self, dt: float, livemap: LiveMap, t: float, log: list[dict]) -> None:
        """Move along the path for dt seconds; at the goal, turn round and plan the way back."""
        step = RobotOptions().max_speed_px_s * dt  # the fleet's drive limit (config.RobotOptions)
        while step > 0 and len(self.path):
            d = self.path[0] - self.at
            dist = float(np.hypot(*d))
            if dist <= step:
                self.at = self.path[0].copy()
                self.path = self.path[1:]
                step -= dist
            else:
                self.at = self.at + d / dist * step
                step = 0
        if not len(self.path) and np.hypot(*(self.at - self.goal)) < 1.0:
            self.goal, self.home = self.home, self.goal
            self.replan(livemap, t, log)


def _meets_box(a: np.ndarray, b: np.ndarray, rect: tuple[int, int, int, int]) -> bool:
    x, y, w, h = rect
    return min(a[0], b[0]) <= x + w and max(a[0], b[0]) >= x - 1 and min(a[1], b[1]) <= y + h and max(a[1], b[1]) >= y - 1


def _bgr(cam_id: int) -> tuple[int, int, int]:
    r, g, b = camera_colour(cam_id)
    return int(b * 255), int(g * 255), int(r * 255)


def graph_layer(livemap: LiveMap) -> np.ndarray:
    """The planning occupancy with every camera's graph and the transition points (BGR, full size)."""
    free = planning_occupancy(livemap.graphs, livemap.free.shape)
    image = np.where(free[..., None], np.uint8(235), np.uint8(70)).repeat(3, axis=2)
    for g in livemap.graphs:
        colour = _bgr(g.id)
        x0, y0, w, h = g.subview
        cv2.rectangle(image, (x0, y0), (x0 + w - 1, y0 + h - 1), colour, 2)
        if len(g.edges):
            lines = np.rint(g.waypoints[g.edges]).astype(np.int32)
            cv2.polylines(image, list(lines), False, colour, 1, cv2.LINE_AA)
        for x, y in np.rint(g.waypoints).astype(int):
            cv2.circle(image, (int(x), int(y)), 2, colour, -1)
        cv2.putText(image, f"{g.id} v{livemap.cameras[g.id].version}", (x0 + 12, y0 + 40),
                    cv2.FONT_HERSHEY_SIMPLEX, 1.2, colour, 3)
    for ts in livemap.transitions.values():
        for t in ts:
            cv2.circle(image, (int(round(t.point[0])), int(round(t.point[1]))), 7, (0, 90, 255), -1)
    return image


def draw_frame(layer: np.ndarray, livemap: LiveMap, robot: Robot, frame: Frame) -> np.ndarray:
    """One video frame: the graph layer, transient obstacles (red), the robot (green) and its path (blue)."""
    image = layer.copy()
    for x, y, w, h in livemap.transient():
        cv2.rectangle(image, (x, y), (x + w - 1, y + h - 1), (0, 0, 230), -1)
    if len(robot.path):
        pts = np.rint(np.vstack([robot.at[None], robot.path])).astype(np.int32)
        cv2.polylines(image, [pts], False, (200, 60, 0), 6, cv2.LINE_AA)
    cv2.circle(image, (int(robot.at[0]), int(robot.at[1])), 14, (0, 170, 0), -1)
    cv2.putText(image, f"t = {frame.t:5.1f} s", (30, image.shape[0] - 30), cv2.FONT_HERSHEY_SIMPLEX, 1.6,
                (20, 20, 20), 4)
    return image
