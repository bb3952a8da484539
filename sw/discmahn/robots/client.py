"""`discmahn-soc robot` and `discmahn-soc observe`: a robot process, and the judge, on a networked site.

`robot --layout L --at X,Y --to X,Y [--watch]` asks the cameras for a path (network.manage), once
or again whenever their maps change.

`robot --layout L --id M --at X,Y --follow X,Y [X,Y ...]` is one robot: it simulates its own
body (`drive.Agv`) in real time, puts its true pose on its `body` key every frame (the stand-in for the
photons the cameras see) and the next place of `--follow` on its `goal` key, and drives by pure
pursuit on what its owning camera puts on its `command` key: the pose the camera estimated from
its frame (moved on by the robot's odometry since the frame was taken) and the stretch it may
drive. Hearing nothing for `failsafe_s` it stops. It ends when the cameras report every place of
`--follow` reached (exit 0), or after `--seconds` (exit 1). Two robot processes with one `--id`: the
cameras hear the marker's body from two processes, log it, and say so in their commands; each
stops with a one-line error (exit 2).

`observe --layout L --robots N` is the simulator's judge: it hears every robot's `body` and the
hall's truth, and reports (JSON) whether two bodies overlapped, whether a body touched an
obstacle (its radius included) and which robots did not finish, never asking the cameras.

Importing this module (the `cli` does) also composes `net.TrafficService` into the `camera`
command, so `network up` starts cameras that see and order the robots.
"""
from __future__ import annotations

import argparse
import bisect
import json
import math
import os
import socket
import threading
import time

import msgspec
import numpy as np

from discmahn import cliargs
from discmahn.config import RobotOptions
from discmahn.errors import InputError
from discmahn.network import manage
from discmahn.planning.planners import DECENTRALISED
from discmahn.robots.body import Pose, dictionary_size
from discmahn.robots.drive import Agv, wrap
from discmahn.robots.net import (
    FPS,
    Body,
    Command,
    Goal,
    TrafficService,
    _decode,
    robot_key,
)

JUDGE_STEP_S = 0.02  # the judge compares the bodies this often (between frames: interpolated)
LINGER_S = 0.5  # a robot done keeps putting its body this long, so every camera and the judge hear it
HISTORY_S = 2.0  # the robot keeps its odometry this long, for estimates that arrive late
DRIVE_SECONDS = 120.0  # a driven robot gives up after this long


def register(sub: argparse._SubParsersAction) -> None:
    from discmahn.network import camera

    if TrafficService not in camera.EXTENSIONS:
        camera.EXTENSIONS.append(TrafficService)
    p = sub.add_parser("robot", help="a robot on a networked site: ask the cameras for a path (--to), "
                                     "or drive as AGV --id where they send it (--follow)")
    p.add_argument("--layout", required=True)
    p.add_argument("--at", type=cliargs.point, required=True, help="X,Y in global pixels: where it is (starts)")
    p.add_argument("--to", type=cliargs.point, help="X,Y in global pixels: the goal of one path query")
    p.add_argument("--planner", choices=DECENTRALISED, default="dastar", help="with --to")
    p.add_argument("--json", action="store_true", help="with --to")
    p.add_argument("--watch", action="store_true",
                   help="with --to: keep listening to the cameras' map updates and print each new path as a JSON "
                        "line (until interrupted)")
    p.add_argument("--id", type=int, help="drive: the robot's ArUco marker id (with --follow)")
    p.add_argument("--follow", type=cliargs.point, nargs="+", help="drive: X,Y places to go to in turn")
    p.add_argument("--heading", type=float, help="drive: radians (default 0)")
    p.add_argument("--seconds", type=float, help=f"drive: give up after this long (default {DRIVE_SECONDS:g})")
    p.add_argument("--judge", help="drive: the endpoint `observe --listen` listens on: its body goes there too")
    p.set_defaults(func=run_robot)
    o = sub.add_parser("observe", help="judge the robots of a networked site by their true bodies")
    o.add_argument("--layout", required=True)
    o.add_argument("--robots", type=int, required=True, help="how many robots to wait for")
    o.add_argument("--seconds", type=float, default=120.0, help="stop after this long")
    o.add_argument("--listen", required=True, help="tcp/127.0.0.1:PORT (or tls/...) the robots' `--judge` dial")
    o.set_defaults(func=run_observe)


def robot_session(dep, listen: list[str] = (), connect: list[str] = ()):
    """A robot client's session (the site's robot certificate on a TLS site) that dials every
    camera and `connect`, and listens on `listen`: peers forward nothing for one another, so the
    judge listens and every robot dials it, as every robot dials every camera."""
    from discmahn.network.security import access_control, robot_name, with_map_updates
    from discmahn.network.transport import open_session

    listen, others = list(listen), dep.endpoints() + list(connect)
    if dep.security is None:
        return open_session(listen, others, dep.allow_remote)
    identity = dep.security.identity(None)
    identity.check_common_name(robot_name(dep.site))
    ids = [c.id for c in dep.layout.cameras]
    return open_session(listen, others, dep.allow_remote, identity.tls_config(),
                        with_map_updates(access_control(dep.site, ids), dep.site, ids))  # the site's rules, as deploy's


def _seconds(value: float) -> float:
    if not (math.isfinite(value) and 0 < value <= 24 * 3600):
        raise InputError(f"--seconds must be a number > 0, got {value}")
    return value


class Latest:
    """The newest sample of a key, from Zenoh's callback thread."""

    def __init__(self, kind: type) -> None:
        self.kind, self.value, self.lock = kind, None, threading.Lock()

    def __call__(self, sample) -> None:
        value = _decode(sample.payload.to_bytes(), self.kind)
        if value is not None:
            with self.lock:
                self.value = value

    def get(self):
        with self.lock:
            return self.value


def run_robot(args: argparse.Namespace) -> int:
    """One path query (`--to`, network.manage) or one driven AGV (`--id --follow`), never a mix."""
    drive = {"--id": args.id, "--follow": args.follow, "--heading": args.heading, "--seconds": args.seconds,
             "--judge": args.judge}
    if args.id is None and args.follow is None:
        if args.to is None:
            raise InputError("robot needs --to X,Y (a path query) or --id M --follow X,Y ... (drive)")
        given = [flag for flag, value in drive.items() if value is not None]
        if given:
            raise InputError(f"robot {' '.join(given)} drives an AGV: give --id and --follow, not --to")
        return manage.run_robot(args)
    if args.id is None or args.follow is None:
        raise InputError("robot drives with both --id M and --follow X,Y [X,Y ...]")
    if args.to is not None or args.watch:
        raise InputError("robot --id drives where --follow says: --to and --watch are for path queries")
    args.heading = 0.0 if args.heading is None else args.heading
    args.seconds = DRIVE_SECONDS if args.seconds is None else args.seconds
    return run_agv(args)


def run_agv(args: argparse.Namespace) -> int:
    from discmahn.network.deploy import load_deployment
    from discmahn.robots.localise import Ownership

    opts = RobotOptions()
    seconds = _seconds(args.seconds)
    dep = load_deployment(args.layout)
    size = dictionary_size(opts.dictionary)
    if not 0 <= args.id < size:
        raise InputError(f"robot marker {args.id} is not in {opts.dictionary} (ids 0..{size - 1})")
    own = Ownership(dep.layout)
    for what, (x, y) in [("starts", args.at)] + [("goes", p) for p in args.follow]:
        if own.owner(x, y) is None:
            raise InputError(f"robot {args.id} {what} at ({x:g}, {y:g}), outside every camera's view")
    site, m = dep.site, args.id
    agv = Agv(m, Pose(args.at[0], args.at[1], wrap(args.heading)), opts)
    session = robot_session(dep, connect=[args.judge] if args.judge else [])
    origin = f"{socket.gethostname()}:{os.getpid()}"
    heard = Latest(Command)
    sub = session.declare_subscriber(robot_key(site, m, "command"), heard)
    dt = 1.0 / FPS
    history: list[tuple[float, Pose]] = []  # (wall time, odometry pose)
    reached, used, done_at, stops = 0, None, None, 0
    errors: list[tuple[float, float]] = []  # the cameras' estimates against this body's truth: px, degrees
    owners: list[int] = []  # the cameras it heard from, in turn (hand-overs)
    began = time.monotonic()
    next_at = began
    try:
        while True:
            now = time.monotonic()
            t = now - began
            cmd = heard.get()
            if cmd is not None and cmd.clash:
                raise InputError(f"robot {m}: another robot process puts a body with marker {m} (the cameras hear "
                                 "both); give each robot its own --id")
            if cmd is not None and cmd.stamp != used:
                used = cmd.stamp
                reached = max(reached, cmd.reached)
                _compare(cmd, history, errors)
                if not owners or owners[-1] != cmd.camera:
                    owners.append(cmd.camera)
                agv.hear(t, _moved_on(Pose(*cmd.pose), cmd.stamp, history, agv.motion.pose),
                         np.array(cmd.path, dtype=np.float64).reshape(-1, 2), dt)
            else:
                agv.coast(t, dt)
            agv.step(t, dt)
            stops += agv.stopped_by_failsafe
            stamp = time.time()
            history.append((stamp, agv.motion.pose))
            while history and history[0][0] < stamp - HISTORY_S:
                history.pop(0)
            done = reached >= len(args.follow)
            mo = agv.motion
            session.put(robot_key(site, m, "body"), msgspec.json.encode(
                Body(m, mo.x, mo.y, wrap(mo.heading), stamp, done, origin)))
            session.put(robot_key(site, m, "goal"), msgspec.json.encode(
                Goal(m, reached, None if done else tuple(args.follow[reached]))))
            if done and done_at is None:
                done_at = t
            if (done_at is not None and t - done_at > LINGER_S) or t > seconds:
                break
            next_at += dt
            time.sleep(max(0.0, next_at - time.monotonic()))
    finally:
        sub.undeclare()
        session.close()
    px, deg = (np.array(errors).T if errors else (np.zeros(1), np.zeros(1)))
    print(json.dumps({"robot": m, "reached": reached, "places": len(args.follow),
                      "seconds": round(time.monotonic() - began, 2), "failsafe_frames": stops, "owners": owners,
                      "estimates": len(errors), "loc_err_p95_px": round(float(np.percentile(px, 95)), 3),
                      "loc_err_p95_deg": round(float(np.percentile(deg, 95)), 3),
                      # where it truly stood at the end: a robot left short says where it was lost
                      "end_pose": [round(agv.motion.x, 1), round(agv.motion.y, 1),
                                   round(math.degrees(wrap(agv.motion.heading)), 1)]}))
    return 0 if reached >= len(args.follow) else 1


def _compare(cmd: Command, history: list[tuple[float, Pose]], errors: list[tuple[float, float]]) -> None:
    """The camera's estimate against where this body truly was when its frame was drawn (the
    simulator's truth, held here; the camera never sees it)."""
    k = bisect.bisect_left([s for s, _ in history], cmd.stamp)
    if k < len(history) and history[k][0] == cmd.stamp:
        truth = history[k][1]
        errors.append((math.hypot(cmd.pose[0] - truth.x, cmd.pose[1] - truth.y),
                       abs(math.degrees(wrap(cmd.pose[2] - truth.heading)))))


def _moved_on(estimate: Pose, stamp: float, history: list[tuple[float, Pose]], now: Pose) -> Pose:
    """The camera's estimate of the robot when its frame was taken, moved on by what the robot's
    own odometry says it drove since (the message took part of a frame to come)."""
    k = bisect.bisect_left([s for s, _ in history], stamp)
    if not history or k >= len(history):
        return estimate
    then = history[k][1]
    return Pose(estimate.x + now.x - then.x, estimate.y + now.y - then.y,
                wrap(estimate.heading + now.heading - then.heading))

def run_observe(args: argparse.Namespace) -> int:
    from discmahn.network.deploy import load_deployment
    from discmahn.robots.fleet import clearance
    from discmahn.sources import read_source

    seconds = _seconds(args.seconds)
    if args.robots < 1:
        raise InputError(f"--robots must be at least 1, got {args.robots}")
    dep = load_deployment(args.layout)
    truth = clearance(read_source(dep.source).truth)
    tracks: dict[int, list[tuple[float, float, float]]] = {}
    done: dict[int, bool] = {}
    lock = threading.Lock()

    def on_body(sample) -> None:
        b = _decode(sample.payload.to_bytes(), Body)
        if b is not None:
            with lock:
                tracks.setdefault(b.marker, []).append((b.stamp, b.x, b.y))
                done[b.marker] = done.get(b.marker, False) or b.done

    session = robot_session(dep, listen=[args.listen])
    sub = session.declare_subscriber(robot_key(dep.site, "*", "body"), on_body)
    began = time.monotonic()
    try:
        while time.monotonic() - began < seconds:
            with lock:
                if len(done) >= args.robots and all(done.values()):
                    break
            time.sleep(0.1)
    finally:
        sub.undeclare()
        session.close()
    with lock:
        report = judge({m: sorted(v) for m, v in tracks.items()}, truth, RobotOptions().radius_px)
        report["done"] = sorted(m for m, d in done.items() if d)
        report["unfinished"] = args.robots - len(report["done"])
    print(json.dumps(report))
    return 0


def judge(tracks: dict[int, list[tuple[float, float, float]]], clear: np.ndarray, radius: float) -> dict:
    """Contacts between bodies and with obstacles along the robots' true tracks ((stamp, x, y)
    each), on a common clock every JUDGE_STEP_S (interpolated between a robot's frames): each
    contact counts once, however long it lasts."""
    ids = sorted(m for m, v in tracks.items() if len(v) >= 2)
    out = {"robots_seen": sorted(tracks), "collisions": 0, "touches": 0, "min_gap_px": None, "min_clearance_px": None,
           "contacts": []}
    if not ids:
        return out
    t0 = min(tracks[m][0][0] for m in ids)
    t1 = max(tracks[m][-1][0] for m in ids)
    times = np.arange(t0, t1, JUDGE_STEP_S)
    xy = np.full((len(ids), len(times), 2), np.nan)
    for k, m in enumerate(ids):
        s, x, y = np.array(tracks[m]).T
        live = (times >= s[0]) & (times <= s[-1])
        xy[k, live, 0] = np.interp(times[live], s, x)
        xy[k, live, 1] = np.interp(times[live], s, y)
    h, w = clear.shape
    ix = np.clip(np.rint(np.nan_to_num(xy[..., 0])), 0, w - 1).astype(int)
    iy = np.clip(np.rint(np.nan_to_num(xy[..., 1])), 0, h - 1).astype(int)
    gap = np.where(np.isnan(xy[..., 0]), np.inf, clear[iy, ix] - 0.5)
    out["min_clearance_px"] = round(float(gap.min()), 2)
    out["touches"] = int(sum(_episodes(gap[k] < radius) for k in range(len(ids))))
    best = math.inf
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            d = np.hypot(*(xy[a] - xy[b]).T)
            d = np.where(np.isnan(d), np.inf, d)
            best = min(best, float(d.min()) - 2 * radius)
            out["collisions"] += _episodes(d < 2 * radius)
            for k in _starts(d < 2 * radius):
                out["contacts"].append({"t": round(float(times[k] - t0), 2), "robots": [ids[a], ids[b]],
                                        "at": [[round(float(v), 1) for v in xy[a, k]], [round(float(v), 1) for v in xy[b, k]]]})
    out["min_gap_px"] = round(best, 2) if math.isfinite(best) else None
    return out


def _starts(contact: np.ndarray) -> list[int]:
    """Where each run of True begins."""
    c = np.concatenate([[False], contact])
    return [int(k) for k in np.nonzero(c[1:] & ~c[:-1])[0]]


def _episodes(contact: np.ndarray) -> int:
    """How many runs of True."""
    c = contact.astype(np.int8)
    return int(c[0] + np.count_nonzero(np.diff(c) == 1)) if len(c) else 0
