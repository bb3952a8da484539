"""The living map over the network: real camera processes on loopback, one of them watching a folder
of frames in which the lower aisle between the two cameras gets closed. A robot's plan across the
border afterwards routes round it over the re-agreed transition points (the camera without frames
agrees again too), bad frames and bad messages leave the cameras serving, and a camera that
restarts catches up with its neighbour's map."""
from __future__ import annotations

import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from netutil import write_deployment

from discmahn.cli import main
from discmahn.envgen import warehouse
from discmahn.errors import DiscmahnError
from discmahn.gateways import camera_gateways
from discmahn.gng.backends import make_backend
from discmahn.layout import builtin_layout
from discmahn.lineofsight import inflate_obstacles, segment_clear
from discmahn.mapping import border_width, build_camera_graph
from discmahn.network.deploy import load_deployment
from discmahn.network.living import LivingMap, first_frame
from discmahn.network.manage import network_down, network_up, observer, read_pids, robot_query, run_dir, watch
from discmahn.network.messages import ROBOT
from discmahn.network.transport import ZenohLink, map_key, open_session
from discmahn.world import Event, World

LAYOUT = builtin_layout(1, 2, (320, 240), 20)  # cameras 0 and 1 share the strip x = 300..319
CLOSED = (290, 74, 40, 158)  # from the middle shelf down to the wall, across the shared strip
START, GOAL = (250.0, 150.0), (370.0, 150.0)  # either side of it: 120 px apart, round it far more
FPS, FRAMES, AT = 10, 35, 2.0  # 3.5 s of frames; the aisle closes at 2 s and is static PERSIST later
PERSIST = 1.0


def _frames(folder: Path) -> Path:
    """The rendered hall at FPS, then a frame of the wrong size, a blank one and an unreadable one."""
    folder.mkdir()
    world = World(warehouse(1, 2, (320, 240), 20, seed=0), [Event("close", AT, rect=CLOSED)], seed=0)
    size = LAYOUT.map_size
    for k in range(FRAMES):
        cv2.imwrite(str(folder / f"f{k:03d}.png"), world.render((0, 0, *size), k / FPS, k, 0))
    cv2.imwrite(str(folder / f"f{FRAMES:03d}.png"), np.zeros((50, 60, 3), np.uint8))
    cv2.imwrite(str(folder / f"f{FRAMES + 1:03d}.png"), np.zeros((size[1], size[0], 3), np.uint8))
    (folder / f"f{FRAMES + 2:03d}.png").write_bytes(b"not an image")
    return folder


def _layout(tmp: Path, frames: Path) -> Path:
    first = tmp / "hall0.png"
    first.write_bytes((frames / "f000.png").read_bytes())
    tables = (f'[source]\nkind = "image"\npath = "{first}"\n\n[mapping]\nepochs = 4\n\n'
              # a generous request timeout: on a loaded machine a camera busy with its frames may answer late,
              # and these tests are about the map, not about timeouts (test_network_faults is)
              "[network]\ntimeout_ms = 2000\nstartup_timeout_s = 120\n\n"
              f"[live]\npersist_s = {PERSIST}\nfps = {FPS:.1f}")
    path = write_deployment(tmp / "live.toml", LAYOUT, f"l{os.getpid()}{tmp.name[-6:]}", tables)
    text = path.read_text().replace("id = 1\n", f'id = 1\nframes = "{frames}"\n', 1)
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def live_net(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    dep = load_deployment(_layout(tmp, _frames(tmp / "frames")))
    assert dep.frames == {1: tmp / "frames"}
    folder = run_dir(dep, str(tmp / "run"))
    lines: list = []  # what a robot following the map (robot --watch) prints, from before the cameras start
    stop = threading.Event()
    robot = threading.Thread(target=watch, args=(dep, START, GOAL, "dastar", lines.append, stop), daemon=True)
    try:
        robot.start()
        network_up(dep, folder)
        deadline = time.monotonic() + 30
        while "frames ended" not in _log(folder, 1):
            assert time.monotonic() < deadline, _log(folder, 1)
            time.sleep(0.2)
        yield dep, folder, lines
    finally:
        stop.set()
        robot.join(timeout=5)
        network_down(dep, folder)


def _log(folder: Path, cam: int) -> str:
    return (folder / f"cam{cam}.log").read_text()


def _state(dep, cam: int) -> dict[int, dict]:
    """Camera cam's map_state answer: every camera's latest update it holds, by camera."""
    session, peers = observer(dep)
    try:
        peers.wait_for(lambda alive: cam in alive, 2.0)
        maps = ZenohLink(session, dep.site, ROBOT, timeout=dep.timeout_s).request(cam, "map_state", {})["maps"]
        return {m["camera"]: m for m in maps}
    finally:
        peers.close()
        session.close()


def _crosses(path: list, rect: tuple[int, int, int, int]) -> bool:
    """Whether the polyline touches a pixel of rect (the exact cell walk on the hall)."""
    x, y, w, h = rect
    free = np.ones(LAYOUT.map_size[::-1], dtype=bool)
    free[y : y + h, x : x + w] = False
    return any(not segment_clear(free, *a, *b) for a, b in zip(path, path[1:]))


def test_a_robot_replans_round_an_obstacle_while_it_is_transient(live_net):
    """A robot following the map (`robot --watch`) first goes straight through the lower aisle;
    the first frame that shows the aisle closing publishes it as a transient obstacle, and the
    robot's new path routes round it (the cells are blocked while the obstacle lasts), before the
    change is static and camera 1's graph repaired."""
    dep, folder, lines = live_net
    paths = [line for line in lines if "path" in line]
    assert paths and _crosses(paths[0]["path"], CLOSED), lines  # the way before the aisle closed
    changed = [line for line in paths if "frame_ms" in line and not _crosses(line["path"], CLOSED)]
    assert changed, lines
    first = changed[0]
    assert [1, 0] in first["versions"]  # planned before camera 1's graph changed: the cells were blocked
    assert all(not _crosses(line["path"], CLOSED) for line in paths[paths.index(first):])
    print(f"blocking frame to a following robot's new path (transient obstacle): {first['frame_ms']:.0f} ms")


def test_a_closed_aisle_is_routed_round_over_reagreed_transitions(live_net):
    dep, folder, _ = live_net
    ours, theirs = _state(dep, 0), _state(dep, 1)
    assert ours[0]["version"] >= 1 and theirs[1]["version"] >= 1  # camera 0 has no frames: it agreed again
    assert ours[0]["transitions"] == theirs[1]["transitions"] != []
    for _, x, y in ours[0]["transitions"]:  # the lower aisle's transition went, the upper one stayed
        assert not (CLOSED[0] <= x < CLOSED[0] + CLOSED[2] and CLOSED[1] <= y < CLOSED[1] + CLOSED[3])
    assert ours[1]["version"] == theirs[1]["version"]  # camera 0 heard camera 1's update
    reply = robot_query(dep, START, GOAL, "dastar")
    assert not _crosses(reply["path"], CLOSED)
    assert sorted(map(tuple, reply["versions"])) == [(0, ours[0]["version"]), (1, theirs[1]["version"])]
    assert reply["length"] > 2 * np.hypot(GOAL[0] - START[0], GOAL[1] - START[1])
    crossing = [p for p, t in zip(reply["path"], reply["transition"]) if t]
    assert crossing and all([round(x, 3), round(y, 3)] in [[round(a, 3), round(b, 3)] for _, a, b in
                                                           ours[0]["transitions"]] for x, y in crossing)
    lines = re.findall(r"frame to graph .*", _log(folder, 1))
    assert lines, _log(folder, 1)
    print("camera 1:", "; ".join(lines))


def test_bad_frames_and_bad_messages_leave_the_cameras_serving(live_net):
    dep, folder, _ = live_net
    text = _log(folder, 1)
    assert "is 60x50 px" in text and "cannot be read as an image" in text and "is blank" in text
    version = _state(dep, 1)[1]["version"]
    session, peers = observer(dep)
    try:
        for junk in (b"not json", b'{"v": 1, "camera": 0, "version": 9, "stamp": 0, "links": []}',
                     b'{"v": 1, "camera": 1, "version": -1, "stamp": 0, "links": []}'):
            session.put(map_key(dep.site, 1), junk)
        with pytest.raises(DiscmahnError, match="malformed request"):  # robots may not agree borders
            ZenohLink(session, dep.site, ROBOT, timeout=dep.timeout_s).request(
                0, "agree", {"neighbour": -1, "stamp": 0, "gateways": []})
        as_camera = ZenohLink(session, dep.site, 1, timeout=dep.timeout_s)  # plain TCP: anyone may say so
        with pytest.raises(DiscmahnError, match="agree payload"):
            as_camera.request(0, "agree", {"neighbour": 1, "stamp": 0,
                                           "gateways": [{"side": "east", "rect": [300, 0, -5, 10], "pixels": 3}]})
    finally:
        peers.close()
        session.close()
    deadline = time.monotonic() + 5
    while "dropped a malformed map update" not in _log(folder, 0):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert _state(dep, 0)[1]["version"] == version  # the forged versions did not stick
    assert not _crosses(robot_query(dep, START, GOAL, "dastar")["path"], CLOSED)


def test_a_restarted_camera_catches_up_with_its_neighbour(live_net):
    dep, folder, _ = live_net
    before = _state(dep, 1)[1]
    pid = read_pids(folder)[0]
    os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 5
    while 0 in read_pids(folder):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    network_up(dep, folder)  # starts only camera 0: from its source, which never saw the aisle close
    after = _state(dep, 0)
    assert after[1]["version"] == before["version"] >= 1  # caught up: camera 1 published nothing since
    assert after[0]["transitions"] == before["transitions"]
    assert "caught up" in _log(folder, 0).rsplit("camera 0 mapped", 1)[1]
    assert not _crosses(robot_query(dep, START, GOAL, "dastar")["path"], CLOSED)


def test_camera_frames_that_cannot_be_used_are_the_one_line_error(tmp_path, capsys):
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "a.png"), np.full((100, 100, 3), 128, np.uint8))
    layout = _layout(tmp_path, _frames(tmp_path / "good"))
    (tmp_path / "junk.mp4").write_bytes(b"no video")
    for bad, why in ((frames, "is 100x100 px"), (tmp_path / "none.mp4", "no such video file"),
                     (tmp_path / "junk.mp4", "cannot read it as a video")):
        assert main(["camera", "--id", "0", "--layout", str(layout), "--frames", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("discmahn-soc: error:") and why in err[0], err


def test_both_passages_closed_take_the_edge_out_of_p_on_both_sides_and_back(tmp_path):
    """Both cameras watch the hall; both passages between them close for a while, then open again:
    while closed neither camera links the other in P and a plan across has no path; opened, the
    transitions and the edge come back on both sides and the plan goes through."""
    shut = [Event("close", 0.5, 4.0, rect=CLOSED), Event("close", 0.5, 4.0, rect=(290, 8, 40, 42))]
    world = World(warehouse(1, 2, (320, 240), 20, seed=0), shut, seed=0)
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(55):  # closed for good from 1.5 s (PERSIST later), open for good from 5 s
        cv2.imwrite(str(frames / f"f{k:03d}.png"), world.render((0, 0, *LAYOUT.map_size), k / FPS, k, 0))
    path = _layout(tmp_path, frames)
    path.write_text(path.read_text().replace("id = 0\n", f'id = 0\nframes = "{frames}"\n', 1))
    dep = load_deployment(path)
    folder = run_dir(dep, str(tmp_path / "run"))
    network_up(dep, folder)
    try:
        def links() -> tuple[list[int], list[int]]:
            return _state(dep, 0)[0]["links"], _state(dep, 1)[1]["links"]

        assert links() == ([1], [0])
        deadline = time.monotonic() + 20
        while links() != ([], []):
            assert time.monotonic() < deadline, (_log(folder, 0), _log(folder, 1))
            time.sleep(0.1)
        with pytest.raises(DiscmahnError, match="no path"):
            robot_query(dep, START, GOAL, "dastar")
        while links() != ([1], [0]):
            assert time.monotonic() < deadline, (_log(folder, 0), _log(folder, 1))
            time.sleep(0.1)
        reply = robot_query(dep, START, GOAL, "dastar")
        assert reply["length"] < 2 * np.hypot(GOAL[0] - START[0], GOAL[1] - START[1])  # straight through again
    finally:
        network_down(dep, folder)


def test_a_stalled_frame_source_leaves_the_camera_its_map(tmp_path, caplog):
    """A source that stops delivering (here: after two frames) is a warning after `stall_s`; the
    frame thread ends and the camera's map and state stay as they were."""
    frames = _frames(tmp_path / "frames")
    path = _layout(tmp_path, frames)
    path.write_text(path.read_text().replace("[live]\n", "[live]\nstall_s = 0.3\n"))
    dep = load_deployment(path)
    source, image, model, view = first_frame(dep, 1)
    safe = inflate_obstacles(view, dep.mapping.clearance)
    gateways = camera_gateways(safe, dep.layout, 1, border_width(dep.layout, 1, dep.mapping))
    backend = make_backend("cpu")
    graph, _ = build_camera_graph(1, view, dep.layout, [], dep.mapping, backend, safe_local=safe)
    backend.close()
    release = threading.Event()

    def stalling():
        yield next(source)
        yield next(source)
        release.wait()

    session = open_session([], [])
    living = LivingMap(dep, 1, session, graph, view, {0: []}, gateways, lambda: None, image, model)
    try:
        with caplog.at_level(logging.WARNING, logger="discmahn.camera"):
            living.watch(stalling(), ZenohLink(session, dep.site, 1, timeout=0.2))
            living._threads[-1].join(timeout=10)
        assert not living._threads[-1].is_alive()
        assert "delivered nothing for 0.3 s after frame 2" in caplog.text
        assert living.version == 0 and living.state()["maps"][0]["camera"] == 1
    finally:
        release.set()
        living.close()
        session.close()


def test_robot_watch_prints_json_lines_until_interrupted(live_net, capsys):
    dep, _, _ = live_net
    cmd = [sys.executable, "-m", "discmahn.cli", "robot", "--layout", str(dep.path), "--watch",
           "--at", f"{START[0]:g},{START[1]:g}", "--to", f"{GOAL[0]:g},{GOAL[1]:g}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = json.loads(proc.stdout.readline())
        assert line["why"] == "start" and not _crosses(line["path"], CLOSED), line
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    assert main(["robot", "--layout", str(dep.path), "--watch", "--at", "9999,9999", "--to", "1,1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("discmahn-soc: error:") and "outside every camera's view" in err[-1]
