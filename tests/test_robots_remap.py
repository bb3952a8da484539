"""Static changes of the map reshape the robots' lattice (issue 9): a pallet put down on a robot's
planned way removes nodes, the robot's plan through them is dropped and made again round it, and
it never touches it; a shelf taken away adds nodes, and a robot's plan uses the passage it left.
The cameras see both only in their frames (change detection, then segmentation of the tiles that
stayed changed); the truth judges the touches."""
from __future__ import annotations

import numpy as np
import pytest

from discmahn.config import RobotOptions, TrafficOptions
from discmahn.envgen import warehouse
from discmahn.layout import builtin_layout
from discmahn.robots.body import Pose
from discmahn.robots.fleet import Fleet, Task
from discmahn.world import Event, World

ROBOT, TRAFFIC = RobotOptions(), TrafficOptions()


@pytest.fixture(scope="module")
def hall():
    free = warehouse(1, 2, (320, 240), 20, seed=0)
    return free, builtin_layout(1, 2, (320, 240), 20)


def nodes_in(fleet: Fleet, rect: tuple[int, int, int, int]) -> int:
    x, y, w, h = rect
    p = fleet.roadmap.points
    return int(((p[:, 0] >= x) & (p[:, 0] < x + w) & (p[:, 1] >= y) & (p[:, 1] < y + h)).sum())


def test_a_pallet_put_on_the_planned_way_is_planned_round_and_never_touched(hall):
    free, layout = hall
    pallet = (290, 110, 32, 32)  # across the straight way from (45, 125) to (585, 125)
    world = World(free, [Event("pallet", 1.0, rect=pallet)], 0)
    fleet = Fleet(world, layout, {0: Pose(45.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.watch_obstacles()
    fleet.assign(Task(0, 0, (585.0, 125.0), (585.0, 125.0)))
    fleet.step()
    first = fleet.roadmap.points[[v.node for v in fleet.traffic.plans[0].visits]]
    assert nodes_in(fleet, pallet) > 0 and (np.abs(first[:, 1] - 125.0) < 1.0).all()  # straight through it
    xs, ys = [], []
    while fleet.busy() and fleet.t < 40.0:
        fleet.step()
        xs.append(fleet.robots[0].agv.motion.x)
        ys.append(fleet.robots[0].agv.motion.y)
    remaps = [e for e in fleet.events if e["kind"] == "remap"]
    assert remaps and remaps[0]["replanned"] == [0] and remaps[0]["t"] < 3.0  # re-mapped after persist_s
    assert nodes_in(fleet, pallet) == 0  # the lattice lost the pallet's nodes
    assert fleet.done and fleet.done[0].done is not None and fleet.done[0].impossible is None
    assert fleet.judge.touches == 0 and fleet.judge.collisions == 0
    xs, ys = np.array(xs), np.array(ys)
    by = np.abs(ys[(xs > 290) & (xs < 322)] - 126.0)
    assert by.size and by.min() > 16 + ROBOT.radius_px  # it went round it, clear of it


def test_a_shelf_taken_away_leaves_a_passage_the_robots_use(hall):
    """The robot stands clear of the rack's tiles while it goes (a tile a robot stands in joins
    the map only once it has left); then it picks above where the rack stood and drops below."""
    free, layout = hall
    shelf = (48, 49, 83, 24)  # the rack between (90, 25) and (90, 105)
    assert not free[49:73, 48:131].any()
    world = World(free, [Event("remove", 0.3, rect=shelf)], 0)
    fleet = Fleet(world, layout, {0: Pose(250.0, 125.0, 0.0)}, ROBOT, TRAFFIC)
    fleet.watch_obstacles()
    assert nodes_in(fleet, (60, 52, 60, 18)) == 0
    while fleet.t < 3.0 and not any(e["kind"] == "remap" for e in fleet.events):
        fleet.step()
    assert nodes_in(fleet, (60, 52, 60, 18)) > 0  # the lattice gained the free space
    fleet.assign(Task(0, 0, (90.0, 25.0), (90.0, 105.0)))
    ys, xs = [], []
    while fleet.busy() and fleet.t < 40.0:
        fleet.step()
        if fleet.robots[0].leg == "to_drop":
            xs.append(fleet.robots[0].agv.motion.x)
            ys.append(fleet.robots[0].agv.motion.y)
    assert fleet.done and fleet.done[0].done is not None
    xs, ys = np.array(xs), np.array(ys)
    through = (ys > 52) & (ys < 70)
    assert through.any() and (np.abs(xs[through] - 90.0) < 20).all()  # straight down where the rack was
    assert fleet.judge.touches == 0
