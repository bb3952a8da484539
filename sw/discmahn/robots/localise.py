"""The cameras find the robots in their own frames and estimate each one's pose in global pixels.

Each camera runs OpenCV's ArUco detector (sub-pixel corners) on its own image only: the marker's
id names the robot, the mean of its four corners is the robot's centre (an overhead camera looks
straight down, so the marker is not foreshortened) and the heading is read off the image gradients
over the marker (`edge_heading`), the quarter turn chosen by the mean direction of its four edges. A
camera scans its whole view once at the start; after that it looks only in
a small window round where it last saw each robot it tracks, grown by the farthest a robot can
drive in one frame, and scans the whole view again only when a robot is lost.

Ownership: the hall is split among the cameras (`Ownership`: each point belongs to the camera
whose view holds it and whose centre is nearest, so an overlap is split down its middle, where
the transition points lie). Exactly one camera owns a robot at a time: the one whose part holds
the robot's last estimate. When an estimate crosses into a neighbour's part and the neighbour sees
the robot too (both see it inside their overlap), the owner hands it over; when the owner loses
the robot and a neighbour sees it, the neighbour takes it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import cv2
import numpy as np

from discmahn.config import RobotOptions
from discmahn.layout import Layout, Rect
from discmahn.robots.body import Pose, aruco_dictionary

LOST_FRAMES = 3  # a robot not seen in its window this many frames running is searched for in the whole view
WINDOW_SLACK_PX = 6.0  # beyond the body and one frame's drive
MARKER_GROW = 1.15  # the heading's gradients are read over the marker grown by this (its outer edges)


@dataclass(frozen=True)
class Sighting:
    """One marker found in one camera's image: which robot, its pose, which camera saw it."""

    marker: int
    pose: Pose
    camera: int


class MarkerFinder:
    """OpenCV's ArUco detector set for small markers, returning poses in global pixels."""

    def __init__(self, opts: RobotOptions = RobotOptions()) -> None:
        params = cv2.aruco.DetectorParameters()
        # corners from lines fitted to the marker's contour: at under 3 px per cell this halves the
        # heading error of the sub-pixel corner search, whose window sees the next cell's edges
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
        params.minDistanceToBorder = 1  # a marker inside an overlap lies a pixel or two from the view's edge
        # read the bits from the marker resampled at 8 px a cell (4 by default): at under 3 camera
        # pixels a cell, some sub-pixel phases of some markers otherwise read wrong every frame
        params.perspectiveRemovePixelPerCell = 8
        params.adaptiveThreshWinSizeMax = 13  # thresholding windows past a marker's size find nothing more
        self.detector = cv2.aruco.ArucoDetector(aruco_dictionary(opts.dictionary), params)

    def find(self, image: np.ndarray, origin: tuple[int, int], camera: int) -> list[Sighting]:
        """Every marker in a uint8 BGR image whose top-left pixel is `origin` (global px)."""
        corners, ids, _ = self.detector.detectMarkers(image)
        if ids is None:
            return []
        out = []
        for quad, marker in zip(corners, ids.ravel()):
            q = quad.reshape(4, 2).astype(np.float64)
            centre = q.mean(axis=0)
            across = (q[3] - q[0]) + (q[2] - q[1])  # the marker's y axis, turned a quarter back below
            axis = (q[1] - q[0]) + (q[2] - q[3]) + np.array([across[1], -across[0]])
            heading = edge_heading(image, q, math.atan2(axis[1], axis[0]))
            out.append(Sighting(int(marker), Pose(float(centre[0] + origin[0]), float(centre[1] + origin[1]),
                                                  heading), camera))
        return out


def edge_heading(image: np.ndarray, quad: np.ndarray, coarse: float) -> float:
    """The heading refined from the image gradients over the marker: every edge of its cells runs
    along or across its axes, so the gradient directions phi, weighted by their strength, give the
    axes' angle modulo a quarter turn as atan2(sum w sin 4 phi, sum w cos 4 phi) / 4, from
    hundreds of edge pixels rather than four corners (a tenth of the corners' error); the corners'
    `coarse` heading picks the quarter."""
    centre = quad.mean(axis=0)
    grown = centre + (quad - centre) * MARKER_GROW
    x0, y0 = np.floor(grown.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(grown.max(axis=0)).astype(int) + 2
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return coarse
    part = image[y0:y1, x0:x1]
    grey = (cv2.cvtColor(part, cv2.COLOR_BGR2GRAY) if part.ndim == 3 else part).astype(np.float32)
    gx, gy = cv2.Scharr(grey, cv2.CV_32F, 1, 0), cv2.Scharr(grey, cv2.CV_32F, 0, 1)
    mask = np.zeros(grey.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.rint((grown - (x0, y0)) * 16).astype(np.int32), 1, cv2.LINE_8, 4)
    inside = mask.astype(bool)
    weight = (gx * gx + gy * gy)[inside]
    phi = np.arctan2(gy[inside], gx[inside])
    angle = math.atan2(float((weight * np.sin(4 * phi)).sum()), float((weight * np.cos(4 * phi)).sum())) / 4
    return coarse + (angle - coarse + math.pi / 4) % (math.pi / 2) - math.pi / 4


class Ownership:
    """Which camera owns each point of the hall: the nearest view centre among the views holding it."""

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        self._centres = {c.id: (c.rect[0] + c.rect[2] / 2.0, c.rect[1] + c.rect[3] / 2.0) for c in layout.cameras}

    def owner(self, x: float, y: float) -> int | None:
        """The owner of point (x, y), None outside every view."""
        best, best_d = None, math.inf
        for cam in self.layout.cameras:
            if inside(cam.rect, x, y):
                cx, cy = self._centres[cam.id]
                d = (x - cx) ** 2 + (y - cy) ** 2
                if d < best_d:
                    best, best_d = cam.id, d
        return best

    def seeing(self, x: float, y: float, margin: float) -> list[int]:
        """Cameras whose view holds the disc of `margin` round (x, y) entirely."""
        return [c.id for c in self.layout.cameras if inside(c.rect, x - margin, y - margin)
                and inside(c.rect, x + margin, y + margin)]


def inside(rect: Rect, x: float, y: float) -> bool:
    return rect[0] - 0.5 <= x <= rect[0] + rect[2] - 0.5 and rect[1] - 0.5 <= y <= rect[1] + rect[3] - 0.5


@dataclass
class Track:
    """What the owning camera keeps of one robot between frames."""

    owner: int
    pose: Pose
    velocity: tuple[float, float] = (0.0, 0.0)  # px per frame, from the last two estimates
    missed: int = 0
    seen_at: float = 0.0


@dataclass
class FrameSightings:
    """One frame's outcome: the owner's estimate per robot (None when it did not see it this
    frame), how many cameras saw each, the hand-overs, and the pixels of images the cameras read."""

    estimates: dict[int, Sighting | None] = field(default_factory=dict)
    seen_by: dict[int, int] = field(default_factory=dict)
    handovers: list[tuple[int, int, int]] = field(default_factory=list)  # (marker, from, to)
    pixels: int = 0


Renderer = Callable[[int, Rect], np.ndarray]  # (camera id, global window) -> that camera's uint8 BGR image of it


class Localiser:
    """Every camera's detection and tracking of the robots, and their ownership."""

    def __init__(self, layout: Layout, opts: RobotOptions, fps: float) -> None:
        self.layout, self.opts, self.fps = layout, opts, fps
        self.finder = MarkerFinder(opts)
        self.ownership = Ownership(layout)
        self.tracks: dict[int, Track] = {}
        self.reach = opts.radius_px + opts.max_speed_px_s / fps + WINDOW_SLACK_PX

    def scan(self, render: Renderer, t: float) -> FrameSightings:
        """Every camera reads its whole view; each robot found goes to the camera owning where it is."""
        out = FrameSightings()
        found: dict[int, list[Sighting]] = {}
        for cam in self.layout.cameras:
            image = render(cam.id, cam.rect)
            out.pixels += image.shape[0] * image.shape[1]
            for s in self.finder.find(image, cam.rect[:2], cam.id):
                found.setdefault(s.marker, []).append(s)
        for marker, sightings in found.items():
            owner = self.ownership.owner(sightings[0].pose.x, sightings[0].pose.y)
            mine = [s for s in sightings if s.camera == owner] or sightings
            self.tracks[marker] = Track(mine[0].camera, mine[0].pose, seen_at=t)
            out.estimates[marker] = mine[0]
            out.seen_by[marker] = len(sightings)
        return out

    def step(self, render: Renderer, t: float) -> FrameSightings:
        """One frame: each tracked robot looked for in a window round its predicted position by
        the cameras whose view holds that window's robot (its owner first), ownership updated."""
        out = FrameSightings()
        lost = False
        for marker, track in self.tracks.items():
            px, py = track.pose.x + track.velocity[0], track.pose.y + track.velocity[1]
            sightings = {}
            for cam in self._watchers(track.owner, px, py, track.pose.heading):
                rect = self._window(cam, px, py)
                if rect is None:
                    continue
                image = render(cam, rect)
                out.pixels += rect[2] * rect[3]
                for s in self.finder.find(image, rect[:2], cam):
                    if s.marker == marker:
                        sightings[cam] = s
            out.seen_by[marker] = len(sightings)
            out.estimates[marker] = self._update(marker, track, sightings, t, out)
            lost |= track.missed >= LOST_FRAMES
        if lost:
            self._search(render, t, out)
        return out

    def _watchers(self, owner: int, x: float, y: float, heading: float) -> list[int]:
        """The owner, then every other camera that would see the whole marker at (x, y)."""
        half = self.opts.marker_px / 2.0 * (abs(math.cos(heading)) + abs(math.sin(heading))) + 1.0
        return [owner] + [c for c in self.ownership.seeing(x, y, half) if c != owner]

    def _window(self, cam: int, x: float, y: float) -> Rect | None:
        """The search window round (x, y), cut to camera cam's view."""
        vx, vy, vw, vh = self.layout.camera(cam).rect
        r = self.reach
        ax, ay = max(vx, int(math.floor(x - r))), max(vy, int(math.floor(y - r)))
        bx, by = min(vx + vw, int(math.ceil(x + r)) + 1), min(vy + vh, int(math.ceil(y + r)) + 1)
        if bx - ax < 8 or by - ay < 8:
            return None
        return (ax, ay, bx - ax, by - ay)

    def _update(self, marker: int, track: Track, sightings: dict[int, Sighting], t: float,
                out: FrameSightings) -> Sighting | None:
        """The owner's estimate, and a hand-over when the robot moved into a neighbour's part
        (the neighbour sees it) or the owner lost it (a neighbour sees it)."""
        mine = sightings.get(track.owner)
        if mine is None and not sightings:
            track.missed += 1
            return None
        if mine is None:  # the owner lost it; a neighbour that sees it takes it
            mine = next(iter(sightings.values()))
        target = self.ownership.owner(mine.pose.x, mine.pose.y)
        if target != mine.camera and target in sightings:
            mine = sightings[target]
        if mine.camera != track.owner:
            out.handovers.append((marker, track.owner, mine.camera))
            track.owner = mine.camera
        track.velocity = (mine.pose.x - track.pose.x, mine.pose.y - track.pose.y) if track.missed == 0 else (0.0, 0.0)
        track.pose, track.missed, track.seen_at = mine.pose, 0, t
        return mine

    def _search(self, render: Renderer, t: float, out: FrameSightings) -> None:
        """Whole views scanned again for the robots lost for LOST_FRAMES frames."""
        lost = {m for m, tr in self.tracks.items() if tr.missed >= LOST_FRAMES}
        for cam in self.layout.cameras:
            image = render(cam.id, cam.rect)
            out.pixels += image.shape[0] * image.shape[1]
            for s in self.finder.find(image, cam.rect[:2], cam.id):
                if s.marker in lost:
                    track = self.tracks[s.marker]
                    if track.owner != s.camera:
                        out.handovers.append((s.marker, track.owner, s.camera))
                    self.tracks[s.marker] = Track(s.camera, s.pose, seen_at=t)
                    out.estimates[s.marker] = s
                    lost.discard(s.marker)


ERASE_SLACK_PX = 3  # beyond the body: its anti-aliased rim


def erase_robots(image: np.ndarray, origin: tuple[int, int], poses: list[Pose], radius: float) -> np.ndarray:
    """The image with the robots the camera found painted over with the floor round them
    (OpenCV's inpainting), so robots never become obstacles of the map: a camera segments this
    image, not the raw one. `origin` is the image's top-left pixel (global px)."""
    mask = np.zeros(image.shape[:2], np.uint8)
    for p in poses:
        cv2.circle(mask, (int(round(p.x - origin[0])), int(round(p.y - origin[1]))),
                   int(math.ceil(radius + ERASE_SLACK_PX)), 255, -1)
    if not mask.any():
        return image
    return cv2.inpaint(image, mask, 3, cv2.INPAINT_TELEA)
