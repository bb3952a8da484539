"""The differential-drive AGV: pure pursuit on the path, stopping where its stretch ends, the
300 ms fail-safe."""
from __future__ import annotations

import math

import numpy as np

from discmahn.config import RobotOptions
from discmahn.robots.body import Pose
from discmahn.robots.drive import Agv, along

OPTS = RobotOptions()
DT = 0.1


def distance_to(path: np.ndarray, x: float, y: float) -> float:
    k, f = along(path, x, y)
    p = path[k] + f * (path[k + 1] - path[k])
    return math.hypot(p[0] - x, p[1] - y)


def drive(agv: Agv, path: np.ndarray, seconds: float, noise: float = 0.0, heard=lambda t: True):
    """Run the robot on its own pose (plus Gaussian noise, as a camera's estimate); the trace."""
    rng = np.random.default_rng(0)
    trace = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        m = agv.motion
        if heard(t):
            est = Pose(m.x + noise * rng.standard_normal(), m.y + noise * rng.standard_normal(), m.heading)
            agv.hear(t, est, path, DT)
        agv.step(t, DT)
        trace.append((t + DT, agv.motion.x, agv.motion.y, agv.motion.v))
    return np.array(trace)


def test_pure_pursuit_follows_an_l_turn_and_stops_at_the_end():
    path = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 150.0]])
    agv = Agv(1, Pose(0.0, 0.0, 0.0), OPTS)
    trace = drive(agv, path, 6.0, noise=0.3)
    assert max(distance_to(path, x, y) for _, x, y, _ in trace) < 6.0
    done = np.nonzero(np.hypot(trace[:, 1] - 200, trace[:, 2] - 150) < 1.5)[0]
    assert len(done)
    free_flow = 350.0 / OPTS.max_speed_px_s
    assert trace[done[0], 0] < 1.6 * free_flow + 1.0
    assert abs(trace[-1, 3]) < 1e-6  # stopped


def test_never_drives_past_the_end_of_its_stretch():
    """The camera clears the path only up to x = 100 (a node beyond is blocked): the robot,
    at full speed before, stops short of it."""
    agv = Agv(1, Pose(0.0, 0.0, 0.0), OPTS)
    agv.motion.v = OPTS.max_speed_px_s
    trace = drive(agv, np.array([[0.0, 0.0], [100.0, 0.0]]), 3.0)
    assert trace[:, 1].max() <= 100.5


def test_a_stretch_cut_behind_it_at_speed_stops_it_straight_then_it_turns_back():
    """At top speed its stretch is cut to the node it has just passed (its next one given to a
    robot with an earlier place): it brakes straight along its lane, and turns back only once
    slow. Turning while braking carved an arc 5 px off the lane, into a shelf corner (t = 35 s
    of the 16-robot day run)."""
    agv = Agv(1, Pose(0.0, 0.0, 0.0), OPTS)
    agv.motion.v = OPTS.max_speed_px_s
    trace = drive(agv, np.array([[-10.0, 0.0]]), 3.0)
    braking = trace[: int(np.argmax(trace[:, 3] == 0.0)) + 1]
    assert len(braking) < len(trace) and np.abs(braking[:, 2]).max() < 0.5  # stopped, no swerve
    assert np.abs(trace[:, 2]).max() < 4.0  # nor on its way back
    assert math.hypot(trace[-1, 1] + 10.0, trace[-1, 2]) < 3.0  # on the node in the end


def test_failsafe_stops_after_300_ms_of_silence_and_goes_on():
    path = np.array([[0.0, 0.0], [2000.0, 0.0]])
    agv = Agv(1, Pose(0.0, 0.0, 0.0), OPTS)
    silent = (1.0, 3.0)
    trace = drive(agv, path, 4.0, heard=lambda t: not (silent[0] <= t < silent[1]))
    t, x, v = trace[:, 0], trace[:, 1], trace[:, 3]
    assert v[t <= 1.0][-1] > 0.9 * OPTS.max_speed_px_s
    # still driving until 300 ms after the last message, then braking to a stop
    last_heard = 0.9
    assert v[np.isclose(t, last_heard + 0.3)][0] > 0.5 * OPTS.max_speed_px_s
    braking = OPTS.max_speed_px_s / OPTS.max_accel_px_s2
    still = (t >= last_heard + 0.3 + braking + DT) & (t < silent[1])
    assert np.all(v[still] == 0.0) and np.ptp(x[still]) == 0.0
    assert x[-1] > x[still][-1] + 20.0  # heard again: driving on
