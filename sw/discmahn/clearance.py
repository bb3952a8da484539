"""The robot's clearance as part of the map: every camera's view once obstacles grow by it.

The gateways, the GNG samples, the waypoint graph and every planner work on these grown views, so
no part of a path comes closer to an obstacle than the robot's radius.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from discmahn.errors import InputError
from discmahn.layout import Layout
from discmahn.lineofsight import inflate_obstacles


def grown_views(views: dict[int, np.ndarray], layout: Layout, composed: np.ndarray,
                clearance: float) -> dict[int, np.ndarray]:
    """Each camera's free mask once obstacles grow by the clearance.

    A camera grows its own view's obstacles and those its neighbours see (`composed`, the global
    map) within `clearance` beyond its edges, so a robot near a view's edge keeps its distance from
    a shelf only the neighbour sees; inside the view only its own occupancy counts.
    """
    if clearance <= 0:
        return {cam.id: views[cam.id].copy() for cam in layout.cameras}
    r = int(math.ceil(clearance))
    out = {}
    for cam in layout.cameras:
        x0, y0, w, h = cam.rect
        ex, ey = max(0, x0 - r), max(0, y0 - r)
        around = composed[ey : y0 + h + r, ex : x0 + w + r].copy()
        around[y0 - ey : y0 - ey + h, x0 - ex : x0 - ex + w] = views[cam.id]
        grown = inflate_obstacles(around, clearance)
        out[cam.id] = grown[y0 - ey : y0 - ey + h, x0 - ex : x0 - ex + w].copy()
    return out


def check_room(grown: dict[int, np.ndarray], min_pixels: int, clearance: float) -> None:
    """Refuse a map where the robot fits nowhere: no free area of `min_pixels` in any grown view."""
    for safe in grown.values():
        sizes = cv2.connectedComponentsWithStats(safe.astype(np.uint8), connectivity=4)[2][1:, cv2.CC_STAT_AREA]
        if (sizes >= min_pixels).any():
            return
    robot = f" once obstacles grow by the {clearance:g} px clearance" if clearance > 0 else ""
    raise InputError(f"no free area of {min_pixels} px or more is left{robot}: the free space is all narrower "
                     "than the robot")
