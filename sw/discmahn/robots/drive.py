"""The simulated AGV: a differential drive, a pure pursuit tracking controller, and its fail-safe.

The camera that owns a robot sends it, every frame, the pose it estimated from its image and the
stretch of path the robot may drive now (`Agv.hear`). The robot steers by pure pursuit on that
estimate, never on its true state: it aims at the point of the path a look-ahead ahead of where
it is (`lookahead_s` of its speed, at least `lookahead_px`), turns on the arc through it, and brakes so
as to stop at the end of the stretch (it never
drives beyond it, so it never enters a node the camera has not cleared or reports blocked). It is
pure pursuit's carrot-chasing form: the turn rate is proportional to the angle between the heading
and the aim, and the forward speed falls with the square of that angle's cosine (zero beyond 80
degrees: it turns on the spot), so a sharp turn is taken slowly and cut little. Turns further
along are braked for in time (`corner_speed`). It holds a command for
the whole frame; the physics (wheel speed and acceleration limits) run `substeps` steps a frame.

A frame without a message (the camera did not find the marker) the robot steers on its last
estimate moved on by its wheel odometry (`coast`). Fail-safe: a robot that has heard nothing
from its camera for `failsafe_s` (default 300 ms) brakes to a stop, and goes on as soon as it
hears from a camera again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from discmahn.config import RobotOptions
from discmahn.robots.body import Pose

SPIN_ANGLE = math.radians(80.0)  # aim further off than this: turn on the spot first
SPIN_SPEED = 0.3  # ... once slower than this share of the top speed: turning while braking from
# speed carves an arc off the lane (into a shelf), braking straight stays on it (corners are
# taken at a fifth of the top speed, so they still turn at once)
TRACK_FACTOR = 1.6  # wheel track over the body radius
TURN_GAIN = 7.0  # turn rate per radian between the heading and the aim
ALIGN_POWER = 6  # the forward speed falls with this power of the cosine of the heading error
ARRIVE_PX = 1.0  # this close to the end of its stretch the robot stops
CORNER_SLOW = 1.6  # a turn of 45 degrees or more is taken at a fifth of the top speed
CORNER_STEP_PX = 8.0  # the path ahead is checked for turns this often


@dataclass
class Motion:
    """The robot's true state (the simulator's ground truth): pose, forward and turn speed."""

    x: float
    y: float
    heading: float
    v: float = 0.0
    w: float = 0.0

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.heading)


def wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def along(path: np.ndarray, x: float, y: float) -> tuple[int, float]:
    """(segment index, fraction) of the point of the polyline nearest (x, y)."""
    if len(path) == 1:
        return 0, 0.0
    a, b = path[:-1], path[1:]
    d = b - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-12)
    f = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / length2, 0.0, 1.0)
    px, py = a[:, 0] + f * d[:, 0], a[:, 1] + f * d[:, 1]
    k = int(np.argmin((px - x) ** 2 + (py - y) ** 2))
    return k, float(f[k])


def remaining(path: np.ndarray, k: int, f: float) -> float:
    """Arc length from (segment k, fraction f) to the end of the polyline."""
    if len(path) < 2:
        return 0.0
    seg = np.hypot(*np.diff(path, axis=0).T)
    return float(seg[k] * (1.0 - f) + seg[k + 1 :].sum())


def arcs(path: np.ndarray) -> np.ndarray:
    """Arc length at each vertex of the polyline."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))]) if len(path) > 1 else np.zeros(1)


def points_at(path: np.ndarray, arc: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The points of the polyline at arc lengths s (clipped to its ends)."""
    s = np.clip(s, 0.0, arc[-1])
    return np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=-1)


def aim_point(path: np.ndarray, k: int, f: float, distance: float) -> np.ndarray:
    """The point `distance` further along the polyline from (segment k, fraction f), or its end."""
    if len(path) < 2:
        return path[-1]
    arc = arcs(path)
    here = arc[k] + f * (arc[k + 1] - arc[k])
    return points_at(path, arc, np.array([here + distance]))[0]


def lookahead(opts: RobotOptions, speed: float) -> float:
    """Pure pursuit's look-ahead: short when slow (turns cut little), longer when fast (steady)."""
    return max(opts.lookahead_px, opts.lookahead_s * abs(speed))


def pursue(pose: Pose, path: np.ndarray, opts: RobotOptions, dt: float, speed: float) -> tuple[float, float]:
    """The (forward speed, turn rate) that follows the polyline from `pose` and stops at its end;
    `speed` is the robot's own (its wheel odometry), for the look-ahead and the braking."""
    k, f = along(path, pose.x, pose.y)
    left = remaining(path, k, f)
    end = path[-1]
    to_end = math.hypot(end[0] - pose.x, end[1] - pose.y)
    if to_end < ARRIVE_PX or (left < 0.5 and to_end < 2.0 * ARRIVE_PX):
        return 0.0, 0.0
    target = aim_point(path, k, f, lookahead(opts, speed))
    alpha = wrap(math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.heading)
    w = float(np.clip(TURN_GAIN * alpha, -opts.max_turn_rad_s, opts.max_turn_rad_s))
    if abs(alpha) > SPIN_ANGLE:  # behind it (its stretch cut short, or overshot): stop straight, then turn
        return 0.0, (w if abs(speed) <= SPIN_SPEED * opts.max_speed_px_s else 0.0)
    stop = left if left > 0.5 else to_end * math.cos(alpha)
    v = min(opts.max_speed_px_s, math.sqrt(2.0 * opts.max_accel_px_s2 * max(0.0, stop - speed * dt)), stop / dt,
            corner_speed(path, k, f, min(left, opts.max_speed_px_s ** 2 / (2 * opts.max_accel_px_s2)), opts,
                         speed * dt))
    return v * math.cos(alpha) ** ALIGN_POWER, w


def corner_speed(path: np.ndarray, k: int, f: float, ahead: float, opts: RobotOptions, lag: float) -> float:
    """The speed from which the robot can still slow down for every turn within `ahead` px, with
    `lag` px driven before the next command.

    A turn is the angle between the chords of `lookahead_px` before and after a point: a bend of
    the plan, or a one-node jog to the next lane, which pure pursuit would otherwise overshoot
    at speed. The speed allowed at a turn falls with its angle.
    """
    if len(path) < 2:
        return opts.max_speed_px_s
    arc = arcs(path)
    here = arc[k] + f * (arc[k + 1] - arc[k])
    look = opts.lookahead_px
    d = np.arange(0.0, ahead + 1e-9, CORNER_STEP_PX)
    back = points_at(path, arc, here + np.maximum(0.0, d - look))
    at = points_at(path, arc, here + d)
    front = points_at(path, arc, here + d + look)
    u, w = at - back, front - at
    valid = (np.hypot(*u.T) > 1e-6) & (np.hypot(*w.T) > 1e-6)
    if not valid.any():
        return opts.max_speed_px_s
    turn = np.abs((np.arctan2(w[:, 1], w[:, 0]) - np.arctan2(u[:, 1], u[:, 0]) + math.pi) % (2 * math.pi) - math.pi)
    v_turn = opts.max_speed_px_s * np.maximum(0.2, 1.0 - CORNER_SLOW * turn / (math.pi / 2))
    limit = np.sqrt(v_turn ** 2 + 2.0 * opts.max_accel_px_s2 * np.maximum(0.0, d - lag))
    return float(min(opts.max_speed_px_s, limit[valid].min()))


class Agv:
    """One robot: its marker id, true motion, what it last heard, and its physics."""

    def __init__(self, marker: int, pose: Pose, opts: RobotOptions = RobotOptions()) -> None:
        self.marker, self.opts = marker, opts
        self.motion = Motion(pose.x, pose.y, pose.heading)
        self.command = (0.0, 0.0)
        self.heard_at = -math.inf
        self.stopped_by_failsafe = False
        self.estimate: Pose | None = None
        self.path = np.zeros((0, 2))
        self.odometry = self.motion.pose  # where its wheels said it was when it last heard

    def coast(self, t: float, dt: float) -> None:
        """A frame without a message (before the fail-safe): steer on the last estimate moved on by
        the wheels' odometry since then, along the last stretch."""
        if self.estimate is None or t - self.heard_at > self.opts.failsafe_s + 1e-9:
            return
        o, m, e = self.odometry, self.motion, self.estimate
        turn = e.heading - o.heading
        dx, dy = m.x - o.x, m.y - o.y
        c, s = math.cos(turn), math.sin(turn)
        self._steer(Pose(e.x + c * dx - s * dy, e.y + s * dx + c * dy, wrap(m.heading + turn)), dt)

    def hear(self, t: float, estimate: Pose, path: np.ndarray, dt: float) -> None:
        """The owning camera's message for this frame: the estimated pose and the path it may drive."""
        self.heard_at = t
        self.estimate, self.path = estimate, path
        self.odometry = self.motion.pose
        self._steer(estimate, dt)

    def _steer(self, estimate: Pose, dt: float) -> None:
        path = self.path
        if not len(path):
            self.command = (0.0, 0.0)
            return
        # the command holds for the whole frame: steer from where the robot will be half-way through it
        v, w = self.motion.v, self.motion.w
        ahead = Pose(estimate.x + v * dt / 2 * math.cos(estimate.heading + w * dt / 4),
                     estimate.y + v * dt / 2 * math.sin(estimate.heading + w * dt / 4), estimate.heading + w * dt / 2)
        self.command = pursue(ahead, path, self.opts, dt, v)

    def step(self, t: float, dt: float) -> None:
        """Drive for one frame (dt), from time t, holding the command; stop if nothing was heard
        for `failsafe_s`."""
        n = self.opts.substeps
        h = dt / n
        for i in range(n):
            silent = t + i * h - self.heard_at > self.opts.failsafe_s + 1e-9
            self.stopped_by_failsafe = silent
            v, w = (0.0, 0.0) if silent else self.command
            self._integrate(v, w, h)

    def _integrate(self, v_cmd: float, w_cmd: float, h: float) -> None:
        m, o = self.motion, self.opts
        half_track = TRACK_FACTOR * o.radius_px / 2.0
        # wheel speeds within max_speed: slow the forward speed before the turn
        if abs(v_cmd) + abs(w_cmd) * half_track > o.max_speed_px_s:
            v_cmd = math.copysign(max(0.0, o.max_speed_px_s - abs(w_cmd) * half_track), v_cmd)
        dv = o.max_accel_px_s2 * h
        dw = o.max_accel_px_s2 / half_track * h
        m.v += min(dv, max(-dv, v_cmd - m.v))
        m.w += min(dw, max(-dw, w_cmd - m.w))
        m.w = min(o.max_turn_rad_s, max(-o.max_turn_rad_s, m.w))
        mid = m.heading + 0.5 * m.w * h
        m.x += m.v * math.cos(mid) * h
        m.y += m.v * math.sin(mid) * h
        m.heading = wrap(m.heading + m.w * h)
