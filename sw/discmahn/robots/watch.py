"""The cameras watching for what blocks the robots' way: people, forklifts, a dropped pallet.

Each camera compares its own frames with the view it started from (`changes.ChangeDetector`,
the living map's detector), after painting over the robots it and its neighbours found there
(`localise.erase_robots`), so a robot is never an obstacle to itself or to the others' plans:
the others know it through the reservations. Whatever changed, a moment ago (transient) or for
a while (it stays changed), is reported: every roadmap node with a robot's body of it is
blocked. Robots never drive into a blocked node, and plan around one that stays blocked.
"""
from __future__ import annotations

import cv2
import numpy as np

from discmahn.changes import ChangeDetector
from discmahn.config import LiveOptions, RobotOptions
from discmahn.layout import Layout, Rect
from discmahn.robots.body import Pose
from discmahn.robots.localise import erase_robots
from discmahn.robots.roadmap import Roadmap


class ObstacleWatch:
    """Every camera's change detector, and the nodes their changes block."""

    def __init__(self, layout: Layout, first: dict[int, np.ndarray], poses: list[Pose], roadmap: Roadmap,
                 robot: RobotOptions, live: LiveOptions = LiveOptions()) -> None:
        self.layout, self.roadmap, self.robot = layout, roadmap, robot
        self.detectors = {c.id: ChangeDetector(self._erased(c.id, first[c.id], poses), live) for c in layout.cameras}
        self.rects: list[Rect] = []

    def _erased(self, cam: int, image: np.ndarray, poses: list[Pose]) -> np.ndarray:
        x0, y0, w, h = self.layout.camera(cam).rect
        r = self.robot.radius_px
        near = [p for p in poses if x0 - r <= p.x <= x0 + w + r and y0 - r <= p.y <= y0 + h + r]
        return erase_robots(image, (x0, y0), near, r)

    def observe(self, views: dict[int, np.ndarray], poses: list[Pose], t: float) -> set[int]:
        """The nodes blocked now, from each camera's frame (the robots in it at `poses`)."""
        self.rects = []
        for cam in self.layout.cameras:
            det = self.detectors[cam.id].observe(self._erased(cam.id, views[cam.id], poses), t)
            x0, y0 = cam.rect[:2]
            rects = list(det.transient)
            if det.ready.any():
                mask = self.detectors[cam.id].tile_mask(det.ready).astype(np.uint8)
                n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
                rects += [tuple(int(v) for v in stats[k, :4]) for k in range(1, n)]
            self.rects += [(x + x0, y + y0, w, h) for x, y, w, h in rects]
        return self.blocked_nodes()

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
