"""What a robot looks like from the ceiling: a round white body with an ArUco marker on top.

The marker's x axis (from its first corner to its second, OpenCV's order) points where the robot
drives, so the cameras read the heading off the corners. A robot is drawn into the noiseless lit
view before the sensor noise (`World.render(..., overlay=)`), lit by the hall's light like every
object, from a texture 8 texture pixels per marker cell, blurred to the camera's pixel and warped
with the robot's pose at sub-pixel precision: the camera sees an anti-aliased marker at any angle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from discmahn.config import RobotOptions
from discmahn.errors import InputError
from discmahn.layout import Rect

CELLS = 6  # a 4x4 ArUco marker with its one-cell black border
TEXTURE_CELL = 8  # texture pixels per marker cell
BODY_WHITE = 235.0  # the body's top, a light grey that the floor (about 150) never reaches


@dataclass(frozen=True)
class Pose:
    """Where a robot is: global pixels (x column, y row) and heading in radians (image axes: 0 is
    +x, pi/2 is +y, down the image)."""

    x: float
    y: float
    heading: float


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """One of OpenCV's predefined 4x4 ArUco dictionaries by name (DICT_4X4_50, _100, _250, _1000)."""
    if not name.startswith("DICT_4X4_") or not hasattr(cv2.aruco, name):
        raise InputError(f"unknown ArUco dictionary {name!r} (a 4x4 one such as DICT_4X4_50)")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def dictionary_size(name: str) -> int:
    """How many marker ids the dictionary holds."""
    return int(name.rsplit("_", 1)[1])


class RobotLook:
    """Textures (white body, marker) per marker id, and drawing them into lit views."""

    def __init__(self, opts: RobotOptions = RobotOptions()) -> None:
        self.opts = opts
        self.dictionary = aruco_dictionary(opts.dictionary)
        self.scale = opts.marker_px / (CELLS * TEXTURE_CELL)  # camera pixels per texture pixel
        self._textures: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def texture(self, marker: int) -> tuple[np.ndarray, np.ndarray]:
        """(albedo, alpha) of the robot with this marker, float32, blurred to the camera's pixel."""
        if marker not in self._textures:
            side = CELLS * TEXTURE_CELL
            half = int(math.ceil(self.opts.radius_px / self.scale)) + 2
            size = 2 * half
            alpha = np.zeros((size, size), np.float32)
            cv2.circle(alpha, (half * 16 - 8, half * 16 - 8), int(round(self.opts.radius_px / self.scale * 16)), 1.0, -1,
                       cv2.LINE_AA, shift=4)
            albedo = np.full((size, size), BODY_WHITE, np.float32)
            o = half - side // 2
            albedo[o : o + side, o : o + side] = cv2.aruco.generateImageMarker(self.dictionary, marker, side)
            albedo[o : o + side, o : o + side] *= BODY_WHITE / 255.0
            sigma = 0.5 / self.scale
            self._textures[marker] = (cv2.GaussianBlur(albedo, (0, 0), sigma), cv2.GaussianBlur(alpha, (0, 0), sigma))
        return self._textures[marker]

    def draw(self, view: np.ndarray, rect: Rect, light: np.ndarray, marker: int, pose: Pose) -> None:
        """Draw one robot into a lit view (float32 BGR of the global window `rect`), in place."""
        r = self.opts.radius_px + 2
        x0, y0, w, h = rect
        ax, ay = max(x0, int(math.floor(pose.x - r))), max(y0, int(math.floor(pose.y - r)))
        bx, by = min(x0 + w, int(math.ceil(pose.x + r)) + 1), min(y0 + h, int(math.ceil(pose.y + r)) + 1)
        if ax >= bx or ay >= by:
            return
        albedo, alpha = self.texture(marker)
        centre = (albedo.shape[1] - 1) / 2.0
        c, s = math.cos(pose.heading) * self.scale, math.sin(pose.heading) * self.scale
        # texture (u, v) -> window pixel: rotate by the heading, scale, put the centre on the pose
        m = np.array([[c, -s, 0.0], [s, c, 0.0]])
        m[:, 2] = np.array([pose.x - ax, pose.y - ay]) - m[:, :2] @ np.array([centre, centre])
        size = (bx - ax, by - ay)
        a = cv2.warpAffine(alpha, m, size, flags=cv2.INTER_LINEAR)[..., None]
        top = cv2.warpAffine(albedo, m, size, flags=cv2.INTER_LINEAR)[..., None] * light[ay:by, ax:bx, None]
        part = view[ay - y0 : by - y0, ax - x0 : bx - x0]
        part *= 1.0 - a
        part += a * top

    def overlay(self, robots: dict[int, Pose]):
        """An `overlay` for `World.render` that draws these robots (marker id -> pose)."""
        def draw_all(view: np.ndarray, rect: Rect, light: np.ndarray) -> None:
            for marker, pose in robots.items():
                self.draw(view, rect, light, marker, pose)
        return draw_all
