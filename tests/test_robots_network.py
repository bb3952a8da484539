"""Robots over the network with real processes: `network up`, one `agv` process per robot, an observer.

The cameras find the robots in their own rendered frames, own them (handed over between the two
views), hold the reservations of their nodes and send each robot its estimated pose and the path
it may drive; the observer judges by the robots' true bodies only.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from discmahn.config import RobotOptions, TrafficOptions
from discmahn.envgen import warehouse
from discmahn.layout import builtin_layout
from discmahn.network.deploy import load_deployment
from discmahn.network.manage import network_down, network_up, read_pids, run_dir
from discmahn.robots.client import judge
from discmahn.robots.fleet import clearance
from discmahn.robots.net import NodeTable
from discmahn.robots.roadmap import Roadmap
from discmahn.robots.tasks import random_starts, stations
from netutil import free_ports, write_deployment

ROWS, COLS = 1, 2


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "discmahn.cli", *args]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    path = tmp_path_factory.mktemp("robotnet") / "site.toml"
    tables = (f'[source]\nkind = "builtin"\nseed = 0\nrows = {ROWS}\ncols = {COLS}\n\n[mapping]\nepochs = 2\n\n'
              "[network]\ntimeout_ms = 500\nstartup_timeout_s = 120")
    write_deployment(path, builtin_layout(ROWS, COLS), f"r{os.getpid()}", tables)
    dep = load_deployment(path)
    folder = run_dir(dep, str(path.parent / "run"))
    network_up(dep, folder)
    yield dep, folder
    network_down(dep, folder)
    assert not read_pids(folder)


def _places(k: int, seed: int) -> tuple[list[tuple[float, float]], list[list[tuple[float, float]]]]:
    """k seeded starts on drop stations, and for each robot two places: a pick in the other
    camera's half of the hall (so it is handed over on the way) and its own start again."""
    free = warehouse(ROWS, COLS, seed=0)
    layout = builtin_layout(ROWS, COLS)
    picks, drops = stations(free, layout, RobotOptions(), TrafficOptions())
    starts = random_starts(drops, k, RobotOptions(), TrafficOptions(), seed)
    middle = free.shape[1] / 2
    rng = np.random.default_rng(seed)
    out, used = [], []
    for m in sorted(starts):
        s = starts[m]
        far = [p for p in picks if (p[0] > middle) != (s.x > middle)
               and all(np.hypot(p[0] - q[0], p[1] - q[1]) > 60 for q in used)]
        goal = far[rng.integers(len(far))]
        used.append(goal)
        out.append([(float(goal[0]), float(goal[1])), (s.x, s.y)])
    return [(starts[m].x, starts[m].y) for m in sorted(starts)], out


@pytest.mark.network
@pytest.mark.xdist_group("network")
def test_robots_cross_cameras_over_zenoh_without_contact(site):
    dep, folder = site
    starts, places = _places(3, seed=1)
    judge_at = f"tcp/127.0.0.1:{free_ports(1)[0]}"
    observer = subprocess.Popen(_cli("observe", "--layout", str(dep.path), "--robots", str(len(starts)),
                                     "--seconds", "100", "--listen", judge_at), stdout=subprocess.PIPE, text=True)
    # robots end as soon as they are done (about 30 s here); the long limit is for a loaded machine, where
    # the cameras' frames come late and the robots wait (fail-safe) more often
    robots = [subprocess.Popen(_cli("robot", "--layout", str(dep.path), "--id", str(m), "--at", f"{x},{y}",
                                    "--follow", *[f"{px},{py}" for px, py in places[m]], "--seconds", "95",
                                    "--judge", judge_at),
                               stdout=subprocess.PIPE, text=True) for m, (x, y) in enumerate(starts)]
    try:
        outs = [json.loads(p.communicate(timeout=120)[0]) for p in robots]
        report = json.loads(observer.communicate(timeout=120)[0])
    finally:
        for p in robots + [observer]:
            if p.poll() is None:
                p.kill()
                p.wait()
    print(json.dumps({"robots": outs, "judge": report}))  # the figures, with pytest -s
    logs = "".join((folder / f"cam{c.id}.log").read_text() for c in dep.layout.cameras)
    short = [o["robot"] for o in outs if o["reached"] != 2]
    said = [line for line in logs.splitlines() if any(f"robot {m}" in line for m in short)]
    assert not short, json.dumps({"robots": outs, "camera lines on them": said[-40:]})
    assert [p.returncode for p in robots] == [0] * len(starts)
    assert all(len(o["owners"]) >= 2 for o in outs), outs  # driven by both cameras in turn
    assert max(o["loc_err_p95_px"] for o in outs) <= 2.0 and max(o["loc_err_p95_deg"] for o in outs) <= 3.0, outs
    assert report["robots_seen"] == list(range(len(starts)))
    assert report["unfinished"] == 0, json.dumps(report)
    assert report["collisions"] == 0, json.dumps(report)
    assert report["touches"] == 0, json.dumps(report)
    assert "lattice of" in logs
    # legs planned in the corridor round their D-A* route, on the tables of the cameras it crosses
    assert logs.count("in the D-A* corridor over cameras") >= len(starts), logs
    assert logs.count("handed over to camera") >= len(starts)  # each crossed to the other camera's part


def test_judge_counts_contacts_once_each():
    free = np.ones((200, 300), bool)
    free[:, 250:] = False  # an obstacle from x = 250 on
    clear, r = clearance(free), 13.0
    a = [(0.0, 20.0, 100.0), (1.0, 60.0, 100.0), (2.0, 20.0, 100.0)]  # out and back
    b = [(0.0, 100.0, 100.0), (1.0, 70.0, 100.0), (2.0, 100.0, 100.0)]  # meets a at t = 1
    c = [(0.0, 200.0, 160.0), (2.0, 245.0, 160.0)]  # drives against the obstacle
    report = judge({0: a, 1: b, 2: c}, clear, r)
    assert report["collisions"] == 1 and report["touches"] == 1
    assert report["min_gap_px"] < 0
    report = judge({0: a, 2: c[:1] + [(2.0, 200.0, 160.0)]}, clear, r)
    assert report["collisions"] == 0 and report["touches"] == 0


@pytest.mark.network
@pytest.mark.xdist_group("network")
def test_agv_bad_input_is_one_line(site):
    dep, _ = site
    for args, message in [(["--id", "99", "--at", "100,100", "--follow", "200,200"], "not in DICT_4X4_50"),
                          (["--id", "1", "--at", "5000,100", "--follow", "200,200"], "outside every camera's view"),
                          (["--id", "1", "--at", "100,100", "--follow", "200,200", "--seconds", "0"], "--seconds")]:
        out = subprocess.run(_cli("robot", "--layout", str(dep.path), *args),
                                      capture_output=True, text=True, timeout=30, check=False)
        assert out.returncode == 2 and out.stderr.count("\n") == 1 and message in out.stderr, out.stderr


@pytest.mark.network
@pytest.mark.xdist_group("network")
def test_two_robot_processes_with_one_id_are_reported(site):
    """Two robot processes both --id 7: the cameras log the clash and tell them; each ends with
    a one-line error (exit 2), never a robot driven on the other's body."""
    dep, folder = site
    starts, places = _places(2, seed=3)
    robots = [subprocess.Popen(_cli("robot", "--layout", str(dep.path), "--id", "7", "--at", f"{x},{y}",
                                    "--follow", *[f"{px},{py}" for px, py in places[k]], "--seconds", "20"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for k, (x, y) in enumerate(starts)]
    try:
        errs = [p.communicate(timeout=40)[1] for p in robots]
    finally:
        for p in robots:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert [p.returncode for p in robots] == [2, 2], errs
    assert all(e.count("\n") == 1 and e.startswith("discmahn-soc: error: robot 7: another robot process")
               for e in errs), errs
    logs = "".join((folder / f"cam{c.id}.log").read_text() for c in dep.layout.cameras)
    assert "robot 7: bodies from two robot processes" in logs


@pytest.mark.network
@pytest.mark.xdist_group("network")
def test_the_reservations_of_a_robot_process_gone_expire(site):
    """A robot process killed mid-plan puts no more bodies: the camera owning it drops its plan in
    every camera holding it after GONE_S, so its places no longer stop the other robots."""
    import time

    from discmahn.robots.net import GONE_S

    dep, folder = site
    starts, places = _places(1, seed=4)
    logs = lambda: "".join((folder / f"cam{c.id}.log").read_text() for c in dep.layout.cameras)  # noqa: E731
    robot = subprocess.Popen(_cli("robot", "--layout", str(dep.path), "--id", "9", "--at", f"{starts[0][0]},{starts[0][1]}",
                                  "--follow", *[f"{px},{py}" for px, py in places[0]], "--seconds", "30"),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        while "robot 9 planned" not in logs() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert "robot 9 planned" in logs()
        assert "robot 9 gone" not in logs()
        robot.kill()
        robot.wait()
        killed = time.monotonic()
        while "robot 9 gone" not in logs() and time.monotonic() < killed + GONE_S + 10.0:
            time.sleep(0.2)
    finally:
        if robot.poll() is None:
            robot.kill()
            robot.wait()
    gone = [line for line in logs().splitlines() if "robot 9 gone" in line]
    assert len(gone) == 1 and "reservations in cameras [" in gone[0], gone
    assert time.monotonic() - killed >= GONE_S - 0.5  # not before its time


# ---- the reservations spread over the cameras, in process -------------------------------------

@pytest.fixture(scope="module")
def two_tables():
    free = warehouse(ROWS, COLS, seed=0)
    roadmap = Roadmap(free, builtin_layout(ROWS, COLS), RobotOptions(), TrafficOptions())
    v = next(n for n in range(len(roadmap)) if roadmap.owner[n] == 0
             and any(roadmap.owner[u] == 1 for u in roadmap.conflicts[n]))
    u = next(int(w) for w in roadmap.conflicts[v] if roadmap.owner[w] == 1)
    return roadmap, v, u


def test_plans_in_conflict_across_a_border_are_never_both_taken(two_tables):
    """X stands on v (camera 0's) and Y on u (camera 1's, in conflict with v) at the same step,
    and they reserve in the order that passes each camera's check of its own nodes' places
    alone: X at 0, Y at 0, Y at 1, X at 1. Camera 0 must refuse Y: Y's marks on v meet X's place."""
    roadmap, v, u = two_tables
    cams = {c: NodeTable(roadmap, c) for c in (0, 1)}
    x, y = [(10, v)], [(10, u)]
    assert cams[0].reserve(0, 1, 10, x, None) is None
    assert cams[0].reserve(1, 1, 10, y, None) == 0
    assert cams[1].reserve(1, 1, 10, y, None) is None  # camera 1 alone sees no conflict yet
    cams[1].drop(1, 1)  # Y refused at 0, so dropped where it was taken
    assert cams[1].reserve(0, 1, 10, x, None) is None
    # a step apart is still a conflict (the one-step gap); two steps apart is not
    assert cams[0].reserve(1, 2, 11, [(11, u)], None) == 0
    assert cams[0].reserve(1, 3, 12, [(12, u)], None) is None


def test_a_park_conflicts_with_every_later_pass_either_way(two_tables):
    roadmap, v, u = two_tables
    cam = NodeTable(roadmap, 0)
    assert cam.reserve(0, 1, 5, [(5, v)], (v, 5)) is None  # X parks on v from step 5
    assert cam.reserve(1, 1, 90, [(90, u)], None) == 0  # Y passes u beside it much later
    assert cam.reserve(1, 2, 3, [(3, u)], None) is None  # ... but two steps before is fine
    cam2 = NodeTable(roadmap, 0)
    assert cam2.reserve(1, 1, 90, [(90, u)], None) is None  # the pass first, then the park
    assert cam2.reserve(0, 1, 5, [(5, v)], (v, 5)) == 1


def test_order_waits_for_a_robot_until_it_has_moved_past(two_tables):
    roadmap, v, u = two_tables
    cam = NodeTable(roadmap, 0)
    assert cam.reserve(0, 1, 10, [(10, v), (11, v), (12, u)], None) is None
    assert cam.reserve(1, 1, 14, [(14, v)], None) is None
    assert cam.blocker(1, v, 14) == 0  # robot 0 holds v (or u beside it) at steps 10-12, not moved on
    cam.at[0] = 12  # its owner says it stands on u now (step 12): still beside v
    assert cam.blocker(1, v, 14) == 0
    cam.at[0] = 13  # ... and now further on
    assert cam.blocker(1, v, 14) is None
