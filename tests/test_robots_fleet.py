"""The fleet in the loop on a small hall: tasks end, bodies never touch, the cameras' estimates
are what the robots drive on, a blocked node is never entered, the fail-safe stops a robot its
camera cannot see; bad robots and tasks are one-line errors or tasks reported impossible."""
from __future__ import annotations

import math

import numpy as np
import pytest

from discmahn.cli import main
from discmahn.config import MappingOptions, RobotOptions, TrafficOptions
from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.layout import builtin_layout
from discmahn.robots.body import Pose
from discmahn.robots.fleet import Fleet, Task
from discmahn.robots.tasks import Dispatcher, random_starts, reachable, stations
from discmahn.world import World

ROBOT, TRAFFIC = RobotOptions(), TrafficOptions()


@pytest.fixture(scope="module")
def hall():
    free = warehouse(1, 2, (320, 240), 20, seed=0)
    return free, builtin_layout(1, 2, (320, 240), 20)


def small_fleet(hall, n: int, seed: int = 0, route: MappingOptions | None = None) -> tuple[Fleet, Dispatcher]:
    free, layout = hall
    picks, drops = stations(free, layout, ROBOT, TRAFFIC)
    fleet = Fleet(World(free, [], seed), layout, random_starts(np.vstack([picks, drops]), n, ROBOT, TRAFFIC, seed),
                  ROBOT, TRAFFIC, route=route)
    points = reachable(np.vstack([picks, drops]), fleet.roadmap)
    return fleet, Dispatcher(points, points, ROBOT, TRAFFIC, seed)


def test_four_robots_end_their_tasks_apart(hall):
    """Along D-A* routes over the cameras' own waypoint graphs, with reservations and their order."""
    fleet, dispatcher = small_fleet(hall, 4, route=MappingOptions(epochs=4))
    taken = []
    for k in range(8):
        tid, pick, drop = dispatcher.next(k % 4, taken)
        taken += [pick, drop]
        fleet.assign(Task(tid, k % 4, pick, drop))
    owners_ok = True
    while fleet.busy() and fleet.t < 150.0:
        fleet.step()
        for m, track in fleet.localiser.tracks.items():
            x, y = fleet.robots[m].agv.motion.x, fleet.robots[m].agv.motion.y
            rect = fleet.layout.camera(track.owner).rect
            owners_ok &= rect[0] - 1 <= x <= rect[0] + rect[2] and rect[1] - 1 <= y <= rect[1] + rect[3]
    s = fleet.summary(fleet.t)
    assert s["unfinished"] == 0 and s["impossible"] == 0 and s["tasks_done"] == 8
    assert s["collisions"] == 0 and s["obstacle_touches"] == 0 and s["min_gap_px"] > 0
    assert s["deadlocks_detected"] == 0
    assert s["loc_err_p95_px"] <= 2.0 and s["loc_err_p95_deg"] <= 3.0 and s["detection_rate"] > 0.95
    assert s["handovers"] >= 1 and owners_ok  # one owner at a time, a camera that sees the robot
    assert 1.0 <= s["mean_task_ratio"] < 3.0
    assert fleet.planners is not None and s["messages_per_task"] > 0
    assert any(len(st.route) >= 2 for st in fleet.robots.values())  # legs went along D-A* routes


def test_a_node_reported_blocked_is_never_entered(hall):
    """Nodes on the robot's plan are reported blocked: it stops short of them, and once they stay
    blocked it plans around them; it never enters them."""
    fleet, dispatcher = small_fleet(hall, 1, seed=2)
    _, pick, drop = dispatcher.next(0, [])
    fleet.assign(Task(0, 0, pick, pick))  # one trip
    fleet.step()
    plan = fleet.traffic.plans[0]
    ahead = [v.node for v in plan.visits[len(plan.visits) // 3 : len(plan.visits) // 3 + 3]]
    fleet.blocked = set(ahead)
    block_pts = fleet.roadmap.points[ahead]
    closest = math.inf
    while fleet.busy() and fleet.t < 60.0:
        fleet.step()
        m = fleet.robots[0].agv.motion
        closest = min(closest, float(np.hypot(block_pts[:, 0] - m.x, block_pts[:, 1] - m.y).min()))
    assert closest > TRAFFIC.grid_px / 2  # never in a blocked cell
    assert any(e["kind"] == "blocked_replan" for e in fleet.events)
    assert not fleet.busy() and fleet.done[0].done is not None and fleet.judge.touches == 0


def test_failsafe_stops_a_robot_no_camera_sees(hall):
    fleet, dispatcher = small_fleet(hall, 1, seed=3)
    _, pick, drop = dispatcher.next(0, [])
    fleet.assign(Task(0, 0, pick, drop))
    while fleet.robots[0].agv.motion.v < 30.0 and fleet.t < 30.0:
        fleet.step()
    assert fleet.robots[0].agv.motion.v >= 30.0
    seen = fleet._render
    fleet._render = lambda cam, rect: np.zeros((rect[3], rect[2], 3), np.uint8)  # every lens covered
    xs = []
    for _ in range(15):
        fleet.step()
        xs.append((fleet.robots[0].agv.motion.x, fleet.robots[0].agv.motion.y))
    assert fleet.robots[0].agv.stopped_by_failsafe and fleet.robots[0].agv.motion.v == 0.0
    assert np.ptp(np.array(xs[-5:]), axis=0).max() == 0.0
    fleet._render = seen
    while fleet.busy() and fleet.t < 120.0:
        fleet.step()
    assert not fleet.busy()


def test_bad_starts_are_one_line_errors(hall):
    free, layout = hall
    world = World(free, [], 0)
    with pytest.raises(InputError, match="inside or against an obstacle"):
        Fleet(world, layout, {0: Pose(2.0, 2.0, 0.0)}, ROBOT, TRAFFIC)
    with pytest.raises(InputError, match="outside every camera's view"):
        Fleet(world, layout, {0: Pose(-50.0, 30.0, 0.0)}, ROBOT, TRAFFIC)
    with pytest.raises(InputError, match="on top of each other"):
        Fleet(world, layout, {0: Pose(35.0, 35.0, 0.0), 1: Pose(45.0, 35.0, 0.0)}, ROBOT, TRAFFIC)
    with pytest.raises(InputError, match="not in DICT_4X4_50"):
        Fleet(world, layout, {77: Pose(35.0, 35.0, 0.0)}, ROBOT, TRAFFIC)


def test_a_task_to_an_unreachable_place_is_reported_impossible(hall):
    fleet, _ = small_fleet(hall, 1, seed=4)
    fleet.assign(Task(0, 0, (2.0, 2.0), (35.0, 35.0)))  # inside the wall
    while fleet.busy() and fleet.t < 5.0:
        fleet.step()
    assert not fleet.busy()
    assert fleet.done[0].impossible and "no room" in fleet.done[0].impossible


def test_robots_file_errors(tmp_path, capsys):
    shared = tmp_path / "shared.toml"
    shared.write_text("[[robot]]\nmarker = 1\nat = [35.0, 35.0]\n[[robot]]\nmarker = 1\nat = [135.0, 35.0]\n")
    stray = tmp_path / "stray.toml"
    stray.write_text("[[robot]]\nmarker = 1\nat = [35.0, 35.0]\nspeed = 3\n")
    out = ["--out", str(tmp_path / "out"), "--quiet"]
    cases = [(["--robots-file", str(shared)], "already another robot's"), (["--robots-file", str(stray)], "unknown field"),
             (["--robots-file", str(tmp_path / "none.toml")], "no such robots file"),
             (["--robots", "0"], "--robots must be at least 1"), (["--robots", "2", "--tasks", "-1"], "--tasks must be"),
             (["--robots", "2", "--fps", "0"], "fps must be"), (["--robots", "2", "--seconds", "-1"], "--seconds must be"),
             (["--robots", "2", "--persist", "-1"], "persist_s must be"),  # it reaches the robots' watch
             (["--robots", "2", "--robots-file", str(stray)], "not both")]
    for argv, text in cases:
        code = main(["simulate", "--builtin"] + argv + out)
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and text in err and err.startswith("discmahn-soc: error:"), (argv, err)


def test_robots_wait_for_a_person_crossing_their_way(hall):
    """A person walks across the hall; the cameras see it (change detection on frames with the
    robots erased), the robot waits for it and never touches it (the truth with the person)."""
    from discmahn.world import Event

    free, layout = hall
    person = Event("person", 0.5, path=((330.0, 10.0), (330.0, 230.0)), speed=30.0)
    world = World(free, [person], 0)
    fleet = Fleet(world, layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.watch_obstacles()
    fleet.assign(Task(0, 0, (585.0, 125.0), (585.0, 125.0)))  # one trip across
    blocked_seen = 0
    while fleet.busy() and fleet.t < 60.0:
        fleet.step()
        blocked_seen += bool(fleet.blocked)
    assert not fleet.busy() and fleet.done[0].done is not None
    assert blocked_seen > 10  # the person was seen, frame after frame
    assert fleet.judge.touches == 0 and fleet.judge.collisions == 0


def test_simulation_writes_a_video_and_a_log(hall, tmp_path):
    import json

    import cv2

    from discmahn.robots.command import simulate

    fleet, dispatcher = small_fleet(hall, 2, seed=5)
    for k in range(2):
        tid, pick, drop = dispatcher.next(k, [])
        fleet.assign(Task(tid, k, pick, pick))
    summary = simulate(fleet, 60.0, tmp_path, progress=False)
    video = cv2.VideoCapture(str(tmp_path / "robots.mp4"))
    frames = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    video.release()
    assert frames == fleet.frame and frames > 10
    log = json.loads((tmp_path / "log.json").read_text())
    assert log["summary"] == summary and summary["tasks_done"] == 2 and summary["collisions"] == 0
    assert {t["id"] for t in log["tasks"]} == {0, 1} and all(t["done"] for t in log["tasks"])
    assert any(e["kind"] == "plan" for e in log["events"])


def test_a_forklift_driven_into_a_standing_robot_is_a_hit_not_its_touch(hall):
    """A forklift at twice a robot's top speed drives down the lane a robot stands in: the robot
    cannot get away, so the judge counts a hit by a mover, logged with its kind, not a touch."""
    from discmahn.world import Event

    free, layout = hall
    forklift = Event("forklift", 0.2, path=((600.0, 125.0), (20.0, 125.0)), speed=240.0)
    fleet = Fleet(World(free, [forklift], 0), layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.watch_obstacles()
    while fleet.t < 3.0:
        fleet.step()
    assert fleet.judge.mover_hits == 1 and fleet.judge.touches == 0
    hits = [e for e in fleet.events if e["kind"] == "hit_by_mover"]
    assert len(hits) == 1 and hits[0]["robot"] == 0 and hits[0]["mover"] == "forklift"
    assert fleet.summary(fleet.t)["hit_by_movers"] == 1


def test_a_robot_driving_into_a_person_is_its_own_touch(hall):
    """Cameras that do not watch for obstacles let the robot drive into a person all but standing
    in its lane: the robot closed the gap, so it is the robot's touch, not a hit by the person."""
    from discmahn.world import Event

    free, layout = hall
    person = Event("person", 0.5, path=((330.0, 125.0), (330.0, 126.0)), speed=0.01)  # after the first map
    fleet = Fleet(World(free, [person], 0), layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.assign(Task(0, 0, (585.0, 125.0), (585.0, 125.0)))
    while fleet.judge.touches == 0 and fleet.t < 10.0:
        fleet.step()
    assert fleet.judge.touches == 1 and fleet.judge.mover_hits == 0
    assert [e["mover"] for e in fleet.events if e["kind"] == "touch"] == ["person"]


def test_a_robot_parked_while_driving_stops_ahead_on_its_lane(hall):
    """Parked at top speed (a blocked-node cascade, a broken cycle), a robot stops on the node
    its cleared stretch lets it brake for, straight ahead, not on its nearest node: braking
    while turning back to that one swerved it off its lane (into a shelf at t = 19.6 s of the
    16-robot day run)."""
    from discmahn.robots.traffic import park_cascade

    free, layout = hall
    fleet = Fleet(World(free, [], 0), layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.assign(Task(0, 0, (585.0, 125.0), (585.0, 125.0)))
    while fleet.robots[0].agv.motion.v < 0.95 * ROBOT.max_speed_px_s and fleet.t < 10.0:
        fleet.step()
    x0 = fleet.robots[0].agv.motion.x
    parked = park_cascade(fleet.traffic, 0, fleet._standing(), fleet.plan_step)
    fleet._replan(parked)
    node = fleet.roadmap.points[fleet.traffic.current(0).node]
    assert node[0] > x0 + 20.0  # ahead, beyond the braking distance
    headings, ys = [], []
    while fleet.traffic.parked(0) and fleet.t < 15.0:
        fleet.step()
        m = fleet.robots[0].agv.motion
        headings.append(abs(math.degrees(m.heading)))
        ys.append(m.y)
        if m.v == 0.0 and math.hypot(m.x - node[0], m.y - node[1]) < TRAFFIC.reach_px:
            break
    assert max(headings) < 10.0 and np.ptp(ys) < 3.0  # straight on, no swerve
    assert fleet.robots[0].agv.motion.x > x0


def test_a_robot_parked_short_of_its_goal_has_not_arrived(hall):
    """Parked on its way (a blocked-node cascade, a broken cycle, a re-map), a robot stands on
    the last node of its one-node plan: that is not its goal, so it plans on and picks only where
    the pick is (it was counted as picking where it was parked before)."""
    from discmahn.robots.traffic import park_cascade

    free, layout = hall
    fleet = Fleet(World(free, [], 0), layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.assign(Task(0, 0, (585.0, 125.0), (45.0, 125.0)))
    while fleet.robots[0].agv.motion.x < 150.0 and fleet.t < 10.0:
        fleet.step()
    fleet._replan(park_cascade(fleet.traffic, 0, fleet._standing(), fleet.plan_step))
    picked_at = None
    while fleet.busy() and fleet.t < 40.0 and picked_at is None:
        fleet.step()
        if fleet.robots[0].tasks[0].picked is not None:
            picked_at = fleet.robots[0].agv.motion.x
    assert picked_at is not None and abs(picked_at - 585.0) < 10.0, picked_at
