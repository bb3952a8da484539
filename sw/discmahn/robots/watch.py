"""The cameras watching for what blocks the robots' way: people, forklifts, a dropped pallet.

Each camera compares its own frames with the view it started from (`changes.ChangeDetector`,
the living map's detector), after painting over the robots it and its neighbours found there
(`localise.erase_robots`), so a robot is never an obstacle to itself or to the others' plans:
the others know it through the reservations. A change that is still young (transient: a person,
a forklift, a pallet just put down) is reported: every roadmap node with a robot's body of it is
blocked. Robots never drive into a blocked node, and plan around one that stays blocked.

A change that stayed put for `persist_s` is static, as the living map decides it (`livemap`):
its tiles are segmented again into the camera's occupancy view and become the reference, and
the camera is reported as re-mapped (`ObstacleWatch.remapped`), so the fleet reshapes the lattice
its reservations live on (`Fleet.remap`): a pallet put down removes nodes, a shelf taken away
adds some. It is then no longer blocked: it is part of the map.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from discmahn.changes import SMOOTH_PX, ChangeDetector
from discmahn.config import LiveOptions, RobotOptions
from discmahn.layout import Layout, Rect
from discmahn.livemap import segment_tiles
from discmahn.occupancy import FloorModel, segment_view
from discmahn.robots.body import Pose
from discmahn.robots.localise import ERASE_SLACK_PX, erase_robots
from discmahn.robots.roadmap import Roadmap


class ObstacleWatch:
    """Every camera's change detector, and the nodes their changes block."""

    def __init__(self, layout: Layout, first: dict[int, np.ndarray], poses: list[Pose], roadmap: Roadmap,
                 robot: RobotOptions, live: LiveOptions = LiveOptions(),
                 maps: dict[int, tuple[np.ndarray, FloorModel]] | None = None) -> None:
        """`maps`: each camera's occupancy view and floor model, as the fleet mapped them (default:
        segmented from `first`), so a static change patches the map the fleet plans on."""
        self.layout, self.roadmap, self.robot, self.live = layout, roadmap, robot, live
        erased = {c.id: self._erased(c.id, first[c.id], poses) for c in layout.cameras}
        self.detectors = {c: ChangeDetector(image, live) for c, image in erased.items()}
        segmented = maps if maps is not None else {c: segment_view(image) for c, image in erased.items()}
        self.views = {c: view for c, (view, _) in segmented.items()}  # each camera's occupancy (True = free)
        self.models = {c: model for c, (_, model) in segmented.items()}
        self.rects: list[Rect] = []
        self.remapped: list[int] = []  # the cameras whose occupancy view the last frame changed

    def _erased(self, cam: int, image: np.ndarray, poses: list[Pose]) -> np.ndarray:
        x0, y0, w, h = self.layout.camera(cam).rect
        r = self.robot.radius_px
        near = [p for p in poses if x0 - r <= p.x <= x0 + w + r and y0 - r <= p.y <= y0 + h + r]
        return erase_robots(image, (x0, y0), near, r)

    def observe(self, views: dict[int, np.ndarray], poses: list[Pose], t: float) -> set[int]:
        """The nodes blocked now, from each camera's frame (the robots in it at `poses`); the
        cameras whose static changes re-mapped their view are left in `remapped`."""
        self.rects, self.remapped = [], []
        for cam in self.layout.cameras:
            image = self._erased(cam.id, views[cam.id], poses)
            detector = self.detectors[cam.id]
            det = detector.observe(image, t)
            discs, under = self._under_robots(cam.id, detector, poses)
            if det.transient:  # what moved in them, never the paint under a robot (it blocked its own way)
                young = np.zeros(discs.shape, bool)
                for x, y, w, h in det.transient:
                    young[y : y + h, x : x + w] = True
                self.rects += self._rects(cam.id, det.moved & young & ~discs)
            ready = det.ready & ~under
            held = det.ready & under
            if held.any():  # blocked meanwhile where it changed beside the robots, never under them
                self.rects += self._rects(cam.id, det.moved & detector.tile_mask(held) & ~discs)
            if ready.any():
                view = segment_tiles(image, self.views[cam.id], self.models[cam.id], detector, ready, det.moved,
                                     self.live.seg_margin_px)
                detector.accept(image, ready)
                if (view != self.views[cam.id]).any():
                    self.views[cam.id] = view
                    self.remapped.append(cam.id)
        return self.blocked_nodes()

    def _under_robots(self, cam: int, detector: ChangeDetector, poses: list[Pose]) -> tuple[np.ndarray, np.ndarray]:
        """The view pixels the robots were painted over on (their discs, grown by the detector's
        5x5 smoothing), and the tiles those reach into. What the camera has there is paint, which
        differs from the floor beside a shelf: changes inside the discs are never reported (a
        robot's own paint blocked the nodes round it, cut its stretch behind it at speed, and it
        drifted 3.5 px into a shelf braking); and a robot standing still for `persist_s` (dwelling
        2 s at a pick) would be taken into the map round where it stands (and out again once it
        left). So those tiles join the map only once the robots have gone, and until then only
        what changed beside the discs is blocked."""
        x0, y0, w, h = self.layout.camera(cam).rect
        t = detector.opts.tile_px
        discs = np.zeros((h, w), np.uint8)
        under = np.zeros(detector.tiles, bool)
        r = self.robot.radius_px + ERASE_SLACK_PX + SMOOTH_PX // 2  # the box filter spreads the paint this far
        for p in poses:
            cx, cy = p.x - x0, p.y - y0
            if not (-r <= cx <= w + r and -r <= cy <= h + r):
                continue
            cv2.circle(discs, (int(round(cx)), int(round(cy))), int(math.ceil(r)), 1, -1)
            ax, ay = max(int((cx - r) // t), 0), max(int((cy - r) // t), 0)
            bx, by = min(int((cx + r) // t), under.shape[1] - 1), min(int((cy + r) // t), under.shape[0] - 1)
            under[ay : by + 1, ax : bx + 1] = True
        return discs.astype(bool), under

    def _rects(self, cam: int, mask: np.ndarray) -> list[Rect]:
        """The rectangles (global px) round the 8-connected pieces of a view mask."""
        x0, y0 = self.layout.camera(cam).rect[:2]
        n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        return [(int(stats[k, 0]) + x0, int(stats[k, 1]) + y0, int(stats[k, 2]), int(stats[k, 3])) for k in range(1, n)]

    def blocked_nodes(self) -> set[int]:
        """Nodes within a body (plus the node margin) of a changed rectangle."""
        pts = self.roadmap.points
        reach = self.robot.radius_px + self.roadmap.traffic.node_margin_px
        out: set[int] = set()
        for x, y, w, h in self.rects:
            dx = np.maximum(0.0, np.maximum(x - pts[:, 0], pts[:, 0] - (x + w - 1)))
            dy = np.maximum(0.0, np.maximum(y - pts[:, 1], pts[:, 1] - (y + h - 1)))
            out.update(int(n) for n in np.nonzero(dx * dx + dy * dy < reach * reach)[0])
        return out
