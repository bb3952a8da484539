"""`network up|down|status`: every camera of a layout as its own process, and `robot`, which asks one.

Process ids live in a run folder (default: <tmp>/discmahn-<site>), one `cam<ID>.pid` and
`cam<ID>.log` per camera, so `down` finds what `up` started even from another shell. A pid file
holds the process id and its start time; a process is taken for that camera only while its start
time and command line still match, so a stale file never gets an unrelated process signalled.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from discmahn import cliargs
from discmahn.config import FIRST_PORT, CameraGrid, default_of
from discmahn.errors import InputError, MalformedRequest, NetworkError, PlanningError, UnreachableError
from discmahn.layout import load_layout
from discmahn.network.deploy import PLAIN_WARNING, Deployment, deployment_text, load_deployment
from discmahn.network.messages import ROBOT, decode_map
from discmahn.network.security import make_certificates
from discmahn.network.transport import PeerTracker, ZenohLink, alive_key, cam_of_key, map_key
from discmahn.outputs import fresh_file
from discmahn.planning.query import asking_camera
from discmahn.sources import Source, read_source, source_layout

ROBOT_TIMEOUT_S = 10.0  # a whole D-A* query: many requests, each with its own timeout
WATCH_QUEUE = 256  # map updates a watching robot holds before it drops the newest


def run_dir(dep: Deployment, override: str | None) -> Path:
    path = Path(override) if override else Path(tempfile.gettempdir()) / f"discmahn-{dep.site}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def pid_alive(pid: int) -> bool:
    _reap(pid)  # a killed child of ours lingers as a zombie, which kill(pid, 0) still finds
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _started(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (/proc/PID/stat field 22), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _is_camera(pid: int, cam_id: int, started: str) -> bool:
    """Whether `pid` is still the camera process we started: same start time, same command."""
    if _started(pid) != started:
        return False
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False
    wanted = [b"discmahn.cli", b"camera", b"--id", str(cam_id).encode()]
    return any(argv[k:k + len(wanted)] == wanted for k in range(len(argv)))


def read_pids(folder: Path) -> dict[int, int]:
    """The camera processes of this run folder that are still running; stale pid files go."""
    out = {}
    for f in folder.glob("cam*.pid"):
        try:
            cam = int(f.stem[3:])
            pid_text, started = f.read_text().split()
            pid = int(pid_text)
        except ValueError:
            f.unlink(missing_ok=True)
            continue
        if pid_alive(pid) and _is_camera(pid, cam, started):
            out[cam] = pid
        else:
            f.unlink(missing_ok=True)
    return out


def start_camera(dep: Deployment, cam_id: int, folder: Path) -> subprocess.Popen:
    """Start one camera process, detached, logging to cam<ID>.log."""
    log = open(folder / f"cam{cam_id}.log", "ab")
    proc = subprocess.Popen(
        [sys.executable, "-m", "discmahn.cli", "camera", "--id", str(cam_id), "--layout", str(dep.path)],
        stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
    )
    (folder / f"cam{cam_id}.pid").write_text(f"{proc.pid} {_started(proc.pid)}")
    return proc


def observer(dep: Deployment):
    """A session that listens nowhere and connects to every camera: for status, up and robots."""
    session = dep.open_session(None)
    return session, PeerTracker(session, dep.site, ROBOT, dep.timeout_s)


def cameras_alive(dep: Deployment, timeout: float = 1.0) -> set[int]:
    """The cameras whose liveliness tokens exist now: one liveliness query, answered from the
    tokens the mesh holds, so a hung camera costs no wait (a tracker would wait out `timeout`)."""
    session = dep.open_session(None)
    try:
        alive: set[int] = set()
        for _ in range(2):  # a token can trail its transport by a moment: ask again if one is missing
            for reply in session.liveliness().get(alive_key(dep.site), timeout=timeout):
                if reply.ok is not None and (cam := cam_of_key(str(reply.ok.key_expr))) is not None:
                    alive.add(cam)
            if len(alive) == len(dep.layout.cameras):
                break
            time.sleep(0.2)
        return alive
    finally:
        session.close()


def network_up(dep: Deployment, folder: Path, ids: list[int] | None = None) -> dict[int, int]:
    """Start the cameras that are not running and wait until every one is alive."""
    ids = ids if ids is not None else [c.id for c in dep.layout.cameras]
    if dep.security is None:
        print(f"discmahn-soc: warning: {PLAIN_WARNING}", file=sys.stderr)
    running = read_pids(folder)
    procs = {c: start_camera(dep, c, folder) for c in ids if c not in running}
    session, peers = observer(dep)
    try:
        deadline = time.monotonic() + dep.startup_timeout_s
        while not peers.wait_for(lambda alive: set(ids) <= alive, 0.5):
            failed = [c for c, p in procs.items() if p.poll() is not None]
            if failed or time.monotonic() > deadline:
                network_down(dep, folder, ids)
                why = f"camera {failed[0]} exited" if failed else "cameras did not come up in time"
                raise NetworkError(f"{why}; see {folder}/cam*.log")
        _wait_for_mesh(session, dep, peers, deadline, folder)
    finally:
        peers.close()
        session.close()
    return {c: p for c, p in read_pids(folder).items() if c in ids}


def _wait_for_mesh(session, dep: Deployment, peers: PeerTracker, deadline: float, folder: Path) -> None:
    """Until every live camera sees every other one: a camera whose liveliness view still lags
    would plan around a peer that is up, so `up` returns only once the views agree."""
    link = ZenohLink(session, dep.site, asker=ROBOT, timeout=dep.timeout_s)  # a slow start is no suspect
    pending = peers.alive()
    while pending:
        everyone = peers.alive()
        for cam in sorted(pending):
            try:
                if everyone <= set(link.request(cam, "ping", {}).get("sees", [])):
                    pending.discard(cam)
            except NetworkError:
                pass
        pending &= peers.alive()
        if pending and time.monotonic() > deadline:
            raise NetworkError(f"cameras {sorted(pending)} do not see every peer in time; see {folder}/cam*.log")
        if pending:
            time.sleep(0.05)


def network_down(dep: Deployment, folder: Path, ids: list[int] | None = None, grace_s: float = 5.0) -> list[int]:
    """Stop cameras (SIGTERM, then SIGKILL after the grace period); returns the ids stopped."""
    pids = {c: p for c, p in read_pids(folder).items() if ids is None or c in ids}
    for pid in pids.values():  # only processes read_pids proved to be our cameras
        _signal(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for cam, pid in pids.items():
        while pid_alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        if pid_alive(pid):
            _signal(pid, signal.SIGKILL)
            _reap(pid)
        (folder / f"cam{cam}.pid").unlink(missing_ok=True)
    return sorted(pids)


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _reap(pid: int) -> None:
    """Collect a child we started ourselves, so it does not linger as a zombie."""
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        pass


def robot_query(dep: Deployment, at: tuple[float, float], to: tuple[float, float], planner: str,
                timeout: float = ROBOT_TIMEOUT_S) -> dict:
    """Ask the camera whose subview holds the robot (planning.query.asking_camera) for a whole path."""
    parent = dep.parent()
    seeing = parent.cameras_seeing(*at)
    if not seeing:
        raise InputError(f"robot position {at[0]:g},{at[1]:g} is outside every camera's view")
    # Wait for every camera that sees either end, not just the first one up: a fresh session's
    # liveliness arrives camera by camera, and asking from a partial set picks another asker.
    wanted = set(seeing) | set(parent.cameras_seeing(*to))
    session, peers = observer(dep)
    try:
        peers.wait_for(lambda alive: wanted <= alive, min(2.0, timeout))
        return plan_request(session, dep, peers, at, to, planner, timeout)
    finally:
        peers.close()
        session.close()


def plan_request(session, dep: Deployment, peers: PeerTracker, at: tuple[float, float], to: tuple[float, float],
                 planner: str, timeout: float = ROBOT_TIMEOUT_S) -> dict:
    """A robot's plan request to the camera that sees it (planning.query.asking_camera). A camera
    that does not acknowledge it within the request timeout is suspected and another camera that
    sees the robot asked, or the query fails at once; the plan itself may take up to `timeout`."""
    parent = dep.parent()
    link = ZenohLink(session, dep.site, asker=ROBOT, timeout=dep.timeout_s, peers=peers, patience=timeout)
    while True:
        alive = peers.alive()
        seeing = parent.cameras_seeing(*at)
        if not set(seeing) & alive:
            raise UnreachableError(f"camera {seeing[0]}, which sees the robot, is unreachable")
        asked = asking_camera(parent.restricted(alive), at, to)
        try:
            avoid = sorted(peers.unusable() & set(parent.subviews))
            return link.request(asked, "plan", {"start": list(at), "goal": list(to), "planner": planner, "avoid": avoid})
        except UnreachableError:
            if peers.is_alive(asked):
                raise  # it took the request and failed on its own: no other camera would do better
            # suspected or gone now, so the next round asks another camera or fails


def watch(dep: Deployment, at: tuple[float, float], to: tuple[float, float], planner: str,
           emit: Callable[[dict], None], stop: threading.Event) -> None:
    """A robot that keeps its session open (`robot --watch`): its path, then a new one whenever a
    camera's map update (discmahn/<site>/cam/*/map) touches it, until `stop` is set.

    An update touches the path when its changed rectangle or one of its transient obstacles, grown
    by the clearance, meets a leg of the path, or when the camera's edges in P changed; after an
    answer of no path, every update that changes something is a reason to ask again. Each path
    that differs from the last is emitted ({"t", "why", "path", "length", "cameras", "versions"},
    with "frame_ms": from the frame that showed the change to this path), a failure as {"t",
    "why", "error"}. The robot stays at `at`: it does not drive (robots/ does)."""
    if not dep.parent().cameras_seeing(*at):
        raise InputError(f"robot position {at[0]:g},{at[1]:g} is outside every camera's view")
    session, peers = observer(dep)
    updates: queue.Queue = queue.Queue(maxsize=WATCH_QUEUE)

    def heard(sample) -> None:  # runs in Zenoh's thread: hand on, never block there
        try:
            updates.put_nowait((str(sample.key_expr), sample.payload.to_bytes()))
        except queue.Full:
            pass  # a flood: the next update that matters replans anyway

    subscriber = session.declare_subscriber(map_key(dep.site), heard)
    wanted = set(dep.parent().cameras_seeing(*at)) | set(dep.parent().cameras_seeing(*to))
    last: dict | None = None
    links: dict[int, list[int]] = {}

    def ask(why: str, stamp: int | None) -> None:
        nonlocal last
        try:
            reply = plan_request(session, dep, peers, at, to, planner)
            line = {k: reply[k] for k in ("path", "length", "cameras", "versions") if k in reply}
        except (PlanningError, NetworkError) as exc:
            line = {"error": str(exc)}
        if last is not None and {k: v for k, v in line.items() if k != "versions"} == \
                {k: v for k, v in last.items() if k != "versions"}:
            return
        last = line
        extra = {} if stamp is None else {"frame_ms": round((time.time_ns() - stamp) / 1e6, 1)}
        emit({"t": round(time.time(), 3), "why": why, **line, **extra})

    try:
        peers.wait_for(lambda alive: wanted <= alive, dep.startup_timeout_s)
        ask("start", None)
        while not stop.is_set():
            try:
                key, data = updates.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                cam = int(key.rsplit("/", 2)[-2])
                update = decode_map(data, cam)
            except (ValueError, MalformedRequest):
                continue  # not a map update: whoever sent it, it changes nothing here
            moved = links.get(cam, update["links"]) != update["links"]
            links[cam] = update["links"]
            if moved or "error" in last or _touches(last["path"], update, dep.mapping.clearance):
                ask(f"camera {cam} changed (version {update['version']})", update["stamp"])
    finally:
        subscriber.undeclare()
        peers.close()
        session.close()


def _touches(path: list, update: dict, clearance: float) -> bool:
    """Whether a rectangle of the update (its change, its transient obstacles), grown by the
    clearance and a pixel, meets the box of a leg of the path."""
    rects = [update["rect"]] if update["rect"] is not None else []
    rects += update["transient"]
    if not rects or len(path) < 2:
        return False
    pts = np.asarray(path, dtype=np.float64)
    lo, hi = np.minimum(pts[:-1], pts[1:]), np.maximum(pts[:-1], pts[1:])
    g = clearance + 1
    return any(((lo[:, 0] <= x + w + g) & (hi[:, 0] >= x - g) & (lo[:, 1] <= y + h + g) & (hi[:, 1] >= y - g)).any()
               for x, y, w, h in rects)


# ---- commands ------------------------------------------------------------------------------

def register(sub: argparse._SubParsersAction) -> None:
    net = sub.add_parser("network", help="start, stop or list the camera processes of a layout")
    net_sub = net.add_subparsers(dest="action", required=True)
    for action, helptext in (("up", "start every camera and wait until all are alive"),
                             ("down", "stop every camera"), ("status", "list who is alive")):
        p = net_sub.add_parser(action, help=helptext)
        p.add_argument("--layout", required=True)
        p.add_argument("--run-dir", help="where pid and log files go (default: <tmp>/discmahn-<site>)")
        p.set_defaults(func=run_network)
    grid = CameraGrid()
    lay = net_sub.add_parser("layout", help="write a deployment file: a grid of loopback cameras over a map")
    cliargs.source_flags(lay)
    lay.add_argument("--grid", type=cliargs.grid, help=f"RxC cameras (default {grid.rows}x{grid.cols})")
    lay.add_argument("--view", type=cliargs.size, help="WxH of each view (default: sized to cover the map; "
                     f"{grid.view[0]}x{grid.view[1]} for --builtin)")
    lay.add_argument("--overlap", type=int, default=grid.overlap, help="pixels neighbouring views share")
    lay.add_argument("--seed", type=int, default=default_of(Source, "seed"), help="the built-in warehouse's seed")
    lay.add_argument("--site", default="default", help="the site name (part of every network key)")
    lay.add_argument("--port", type=int, default=FIRST_PORT, help="camera I listens on tcp/127.0.0.1:PORT+I")
    lay.add_argument("--out", type=Path, required=True, help="the TOML file to write (never overwritten)")
    lay.set_defaults(func=run_layout)
    certs = net_sub.add_parser("certs", help="make a site CA and a certificate per camera and for robots")
    certs.add_argument("--layout", required=True)
    certs.add_argument("--out", required=True, help="folder for ca.pem, cam<ID>.pem/.key, robot.pem/.key")
    certs.set_defaults(func=run_certs)


def run_network(args: argparse.Namespace) -> int:
    dep = load_deployment(args.layout)
    folder = run_dir(dep, args.run_dir)
    if args.action == "up":
        for cam, pid in sorted(network_up(dep, folder).items()):
            print(f"camera {cam} pid {pid}")
    elif args.action == "down":
        stopped = network_down(dep, folder)
        print(f"stopped {len(stopped)} camera(s)" + (f": {stopped}" if stopped else ""))
    else:
        alive, pids = cameras_alive(dep), read_pids(folder)
        for cam in dep.layout.cameras:
            state = "alive" if cam.id in alive else "down"
            print(f"camera {cam.id} {state} {cam.endpoint} pid {pids.get(cam.id, '-')}")
    return 0


def run_layout(args: argparse.Namespace) -> int:
    """Write a deployment over a map and read it back as `network up` will (so every check runs
    before the file is kept); an existing file is never replaced (it may hold hand edits)."""
    source = cliargs.source_of(args)
    if args.out.exists():
        raise InputError(f"--out {args.out} exists (remove it or choose another name)")
    size = (0, 0) if source.kind == "builtin" else read_source(source).size
    layout = source_layout(source, size, None, args.grid, args.view, args.overlap)
    last = args.port + len(layout.cameras) - 1
    if not 0 < args.port <= last < 65536:
        raise InputError(f"--port {args.port}: {len(layout.cameras)} cameras need ports {args.port} to {last}, "
                         "within 1 to 65535")
    cams = tuple(dataclasses.replace(c, endpoint=f"tcp/127.0.0.1:{args.port + k}") for k, c in enumerate(layout.cameras))
    layout = dataclasses.replace(layout, cameras=cams, site=args.site)
    with fresh_file(args.out) as tmp:
        tmp.write_text(f"# {len(cams)} cameras over the {source.kind} source below; start them with:\n"
                       f"#   discmahn-soc network up --layout {args.out}\n" + deployment_text(layout, source, args.out))
        try:
            load_deployment(tmp)
        except InputError as e:  # name the file the user asked for, not the temporary one beside it
            raise InputError(str(e).replace(str(tmp), str(args.out))) from None
    print(f"wrote {args.out}: {len(cams)} cameras ({layout.map_size[0]}x{layout.map_size[1]} px), "
          f"tcp/127.0.0.1:{args.port}-{last}")
    return 0


def run_certs(args: argparse.Namespace) -> int:
    """Write the certificates, then the layout lines that name them (relative to the layout file,
    as the layout reads them)."""
    layout = load_layout(args.layout)
    out = Path(args.out)
    make_certificates(layout.site, {c.id: c.endpoint for c in layout.cameras}, out)
    where = Path(os.path.relpath(out.resolve(), Path(args.layout).resolve().parent))
    print(f"# add to {args.layout}, with every endpoint tls/...:")
    print(certificate_lines(where, [c.id for c in layout.cameras]))
    return 0


def certificate_lines(where: Path, cam_ids: list[int]) -> str:
    """The [tls] table, then what each [[camera]] table gets, as TOML."""
    lines = ["[tls]", f'ca = "{where / "ca.pem"}"', f'robot_certificate = "{where / "robot.pem"}"',
             f'robot_key = "{where / "robot.key"}"', "# and in each [[camera]] table:"]
    lines += [f'#   id = {i}: certificate = "{where / f"cam{i}.pem"}", key = "{where / f"cam{i}.key"}"' for i in cam_ids]
    return "\n".join(lines)


def run_robot(args: argparse.Namespace) -> int:
    """`robot --at --to [--watch]` (the parser is robots.client's, which also drives robots)."""
    dep = load_deployment(args.layout)
    if args.watch:
        stop = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: stop.set())
        watch(dep, args.at, args.to, args.planner, lambda line: print(json.dumps(line), flush=True), stop)
        return 0
    reply = robot_query(dep, args.at, args.to, args.planner)
    doc = {k: reply[k] for k in ("path", "length", "cameras", "requests")}
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"{args.planner}: {len(doc['path'])} points, length {doc['length']:.1f} px, "
              f"cameras {doc['cameras']}, {doc['requests']} requests (asked camera {reply.get('asked')})")
    return 0
