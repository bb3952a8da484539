"""Robots seen by the cameras: drawn with an ArUco marker, found and localised by each camera from
its own image, handed over in the overlaps, and kept out of the occupancy."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from discmahn.config import RobotOptions
from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.layout import builtin_layout
from discmahn.occupancy import segment_view
from discmahn.robots.body import Pose, RobotLook, aruco_dictionary
from discmahn.robots.localise import Localiser, Ownership, erase_robots
from discmahn.world import World

OPTS = RobotOptions()


@pytest.fixture(scope="module")
def hall():
    free = warehouse(1, 2, (320, 240), 20, seed=0)
    return free, builtin_layout(1, 2, (320, 240), 20), World(free, [], seed=0)


def random_poses(free: np.ndarray, layout, n: int, seed: int) -> dict[int, Pose]:
    """n robots on free floor, their whole marker inside some view, at least a body apart."""
    clear = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    ys, xs = np.nonzero(clear > OPTS.radius_px + 2)
    rng = np.random.default_rng(seed)
    own = Ownership(layout)
    poses: dict[int, Pose] = {}
    while len(poses) < n:
        i = rng.integers(len(xs))
        p = Pose(xs[i] + rng.uniform(-0.5, 0.5), ys[i] + rng.uniform(-0.5, 0.5), rng.uniform(-math.pi, math.pi))
        if own.seeing(p.x, p.y, OPTS.marker_px * 0.75) and all(
                math.hypot(p.x - q.x, p.y - q.y) > 2 * OPTS.radius_px + 2 for q in poses.values()):
            poses[len(poses)] = p
    return poses


def angle_deg(a: float, b: float) -> float:
    return abs((math.degrees(a - b) + 180.0) % 360.0 - 180.0)


def test_pose_error_and_detection_rate(hall):
    """Every camera scans its own frame: p95 error within 2 px and 3 degrees, 95 % found."""
    free, layout, world = hall
    errors, headings, found, total = [], [], 0, 0
    for frame in range(4):
        poses = random_poses(free, layout, 10, seed=frame)
        look = RobotLook(OPTS).overlay(poses)
        seen = Localiser(layout, OPTS, 10.0).scan(lambda c, r: world.render(r, 0.0, frame, c, overlay=look), 0.0)
        for marker, truth in poses.items():
            total += 1
            s = seen.estimates.get(marker)
            if s is None:
                continue
            found += 1
            errors.append(math.hypot(s.pose.x - truth.x, s.pose.y - truth.y))
            headings.append(angle_deg(s.pose.heading, truth.heading))
        assert set(seen.estimates) <= set(poses)  # no marker read where there is none
    assert found / total >= 0.95
    assert np.percentile(errors, 95) <= 2.0
    assert np.percentile(headings, 95) <= 3.0


def test_tracking_hands_over_in_the_overlap(hall):
    """A robot driving along an aisle across the border: always one owner, the estimate every
    frame, one hand-over, inside the overlap where both cameras see it."""
    free, layout, world = hall
    clear = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    y = int(np.argmax(clear[:, 310]))  # the middle of an aisle crossing x = 310
    assert clear[y, 250:380].min() > OPTS.radius_px
    look = RobotLook(OPTS)
    loc = Localiser(layout, OPTS, 10.0)
    handovers, both = [], 0
    for k, x in enumerate(np.arange(250.0, 380.0, 6.0)):
        truth = {7: Pose(x, y + 0.3, 0.02)}
        draw = look.overlay(truth)
        render = lambda c, r: world.render(r, k * 0.1, k, c, overlay=draw)  # noqa: E731
        seen = loc.scan(render, k * 0.1) if k == 0 else loc.step(render, k * 0.1)
        s = seen.estimates[7]
        assert s is not None and math.hypot(s.pose.x - x, s.pose.y - truth[7].y) < 2.0
        assert s.camera == loc.tracks[7].owner
        handovers += [(x, h) for h in seen.handovers]
        both += seen.seen_by[7] == 2
    assert len(handovers) == 1
    x, (_, src, dst) = handovers[0]
    assert (src, dst) == (0, 1) and 300 <= x < 340  # inside the overlap [300, 320) plus one frame's drive
    assert both >= 1


def test_robots_are_erased_before_segmentation(hall):
    """Robots found in a frame are painted over before the camera segments it: they never become
    obstacles (without erasing they would)."""
    free, layout, world = hall
    poses = random_poses(free, layout, 6, seed=5)
    look = RobotLook(OPTS).overlay(poses)
    rect = layout.camera(0).rect
    image = world.render(rect, 0.0, 0, 0, overlay=look)
    seen = Localiser(layout, OPTS, 10.0).scan(lambda c, r: world.render(r, 0.0, 0, c, overlay=look), 0.0)
    mine = [s.pose for s in seen.estimates.values() if s.camera == 0]
    assert mine
    discs = np.zeros(free.shape[:2], np.uint8)
    for p in mine:
        cv2.circle(discs, (int(round(p.x)), int(round(p.y))), int(OPTS.radius_px) - 1, 1, -1)
    inside = discs[: rect[3], : rect[2]].astype(bool)
    raw = segment_view(image)[0]
    cleaned = segment_view(erase_robots(image, rect[:2], mine, OPTS.radius_px))[0]
    assert raw[inside].mean() < 0.5  # a robot seen as an obstacle
    assert cleaned[inside].mean() > 0.98
    truth = free[: rect[3], : rect[2]]
    assert (cleaned == truth).mean() > 0.98


def test_bad_robot_options():
    with pytest.raises(InputError, match="does not fit"):
        RobotOptions(radius_px=10.0, marker_px=16)
    with pytest.raises(InputError, match="unknown ArUco dictionary"):
        aruco_dictionary("DICT_APRILTAG_36h11")
    with pytest.raises(InputError, match="failsafe_s"):
        RobotOptions(failsafe_s=0.0)
