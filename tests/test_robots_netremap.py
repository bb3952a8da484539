"""A networked camera's traffic follows its own static map change, with real processes: camera 1
watches a folder of frames in which a pallet is put down across the straight way between the two
cameras; once its living map has taken the pallet in, its traffic service closes the lattice nodes
the pallet took away, and a robot driven from camera 0's part to camera 1's goes round it (its
true body, heard on its `body` key, never within its radius of the pallet)."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import msgspec
import numpy as np
import pytest
from netutil import free_ports, write_deployment

from discmahn.config import RobotOptions
from discmahn.envgen import warehouse
from discmahn.layout import builtin_layout
from discmahn.network.deploy import load_deployment
from discmahn.network.manage import network_down, network_up, read_pids, run_dir
from discmahn.robots.client import robot_session
from discmahn.robots.fleet import rect_distance
from discmahn.robots.net import Body, robot_key
from discmahn.world import Event, World

LAYOUT = builtin_layout(1, 2, (320, 240), 20)
PALLET = (400, 109, 32, 32)  # across y = 125, in camera 1's part
START, GOAL = (45.0, 125.0), (585.0, 125.0)  # the straight way between them crosses the pallet
FPS, FRAMES, AT, PERSIST = 10, 40, 1.0, 1.0


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("netremap")
    frames = tmp / "frames"
    frames.mkdir()
    world = World(warehouse(1, 2, (320, 240), 20, seed=0), [Event("pallet", AT, rect=PALLET)], seed=0)
    for k in range(FRAMES):
        cv2.imwrite(str(frames / f"f{k:03d}.png"), world.render((0, 0, *LAYOUT.map_size), k / FPS, k, 0))
    first = tmp / "hall0.png"
    first.write_bytes((frames / "f000.png").read_bytes())
    tables = (f'[source]\nkind = "image"\npath = "{first}"\n\n[mapping]\nepochs = 2\n\n'
              "[network]\ntimeout_ms = 2000\nstartup_timeout_s = 120\n\n"
              f"[live]\npersist_s = {PERSIST}\nfps = {FPS:.1f}")
    path = write_deployment(tmp / "site.toml", LAYOUT, f"m{os.getpid()}", tables)
    path.write_text(path.read_text().replace("id = 1\n", f'id = 1\nframes = "{frames}"\n', 1))
    dep = load_deployment(path)
    folder = run_dir(dep, str(tmp / "run"))
    network_up(dep, folder)
    yield dep, folder
    network_down(dep, folder)
    assert not read_pids(folder)


def _log(folder: Path, cam: int) -> str:
    return (folder / f"cam{cam}.log").read_text()


@pytest.mark.network
@pytest.mark.xdist_group("network")
def test_a_pallet_in_a_cameras_frames_closes_its_nodes_and_the_robot_goes_round(site):
    dep, folder = site
    track: list[tuple[float, float]] = []
    lock = threading.Lock()

    def on_body(sample) -> None:
        b = msgspec.json.decode(sample.payload.to_bytes(), type=Body)
        with lock:
            track.append((b.x, b.y))

    listen = f"tcp/127.0.0.1:{free_ports(1)[0]}"  # peers forward nothing: the robot dials us, as it dials a judge
    session = robot_session(dep, listen=[listen])
    sub = session.declare_subscriber(robot_key(dep.site, 0, "body"), on_body)
    robot = subprocess.Popen([sys.executable, "-m", "discmahn.cli", "robot", "--layout", str(dep.path), "--id", "0",
                              "--at", f"{START[0]:g},{START[1]:g}", "--follow", f"{GOAL[0]:g},{GOAL[1]:g}",
                              "--seconds", "60", "--judge", listen], stdout=subprocess.PIPE, text=True)
    try:
        out = json.loads(robot.communicate(timeout=90)[0])
    finally:
        if robot.poll() is None:
            robot.kill()
            robot.wait()
        sub.undeclare()
        session.close()
    print(json.dumps(out))
    assert out["reached"] == 1 and robot.returncode == 0, out
    with lock:
        gaps = [rect_distance(PALLET, x, y) for x, y in track]
    assert len(gaps) > 50 and max(x for x, _ in track) > PALLET[0] + PALLET[2]  # it drove past it
    assert min(gaps) >= RobotOptions().radius_px, min(gaps)  # round it, never touching it
    log = _log(folder, 1)
    assert "frame" in log and "changed" in log  # camera 1's living map took the pallet in
    closed = [int(n) for n in re.findall(r": (\d+) of its lattice nodes closed", log)]
    assert closed and closed[0] > 0, log  # the pallet's nodes, by its own traffic service


def test_a_closed_node_is_refused_ordered_shut_and_its_robots_named():
    """A camera's table after a static change closed a node of its own: a plan through it is
    refused (also when only its body sweeps it, beside a diagonal move), no robot is let start for
    it, the robots to come by it are named for re-planning, and the planner goes round it."""
    from discmahn.config import TrafficOptions
    from discmahn.robots.net import CLOSED, NodeTable
    from discmahn.robots.roadmap import Roadmap
    from discmahn.robots.traffic import Traffic

    free = warehouse(1, 2, (320, 240), 20, seed=0)
    roadmap = Roadmap(free, LAYOUT, RobotOptions(), TrafficOptions())
    a, b = roadmap.nearest(45.0, 125.0), roadmap.nearest(585.0, 125.0)
    straight = Traffic(roadmap, [0, 1]).plan(0, a, 0, b)
    nodes = [v.node for v in straight.visits]
    shut = next(n for n in nodes if roadmap.owner[n] == 1)
    cam = NodeTable(roadmap, 1)
    steps = [(straight.visits[0].start + k, n) for k, (n, _) in enumerate(straight.steps)]
    assert cam.reserve(0, 1, 0, steps, None) is None
    assert cam.close({shut}, 0) == {0}  # robot 0 will stand on it: its owner must plan it again
    assert cam.reserve(1, 1, 500, steps[:1] + [(501, shut)], None) == CLOSED
    assert cam.blocker(1, shut, 501) == CLOSED
    assert cam.snapshot(0)["closed"] == [shut]
    closed = np.zeros(len(roadmap), bool)
    closed[shut] = True
    round_it = Traffic(roadmap, [0, 1]).plan(0, a, 0, b, closed=closed)
    assert round_it is not None and all(n != shut and shut not in e for n, e in round_it.steps)
