"""Checking a query against the map, and finding which camera holds its start or goal."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from discmahn.errors import ObstacleError, PlanningError
from discmahn.hierarchy import ParentGraph
from discmahn.planning.links import Link, Network
from discmahn.planning.local import ON_OBSTACLE


@dataclass(frozen=True)
class Anchor:
    """A start or goal placed in a camera: the waypoint it snapped to and the leg to it."""

    camera: int
    waypoint: int
    distance: float
    point: tuple[float, float]  # the waypoint's global position
    xy: tuple[float, float]  # the start or goal itself


def shared_camera(parent: ParentGraph, start: tuple[float, float], goal: tuple[float, float]) -> int | None:
    """A camera that sees both start and goal (overlaps can make one), nearest the start first."""
    seeing_goal = set(parent.cameras_seeing(*goal))
    return next((cid for cid in parent.cameras_seeing(*start) if cid in seeing_goal), None)


def asking_camera(parent: ParentGraph, start: tuple[float, float], goal: tuple[float, float]) -> int:
    """The camera a robot at `start` asks, and which plans for it: one that sees the goal too if
    there is one, else the one seeing the start nearest its centre. Robots and planners share this
    rule, so a networked query makes the same requests as an in-process one."""
    seeing = parent.cameras_seeing(*start)
    if not seeing:
        raise PlanningError(f"start ({start[0]:g}, {start[1]:g}) is outside every camera's view")
    both = shared_camera(parent, start, goal)
    return seeing[0] if both is None else both


def locate(parent: ParentGraph, xy: tuple[float, float], what: str,
           snap: Callable[[int], dict], prefer: int | None = None) -> Anchor:
    """The first camera seeing `xy` that has a waypoint seeing it: `prefer` first, if it sees the
    point (a camera holding both ends needs no handover), then nearest centre first.

    `snap(camera_id)` asks that camera (a request, or a direct call for the flat planner). An
    obstacle under the point is the same in every view, so that error is raised at once.
    """
    cameras = parent.cameras_seeing(*xy)
    if prefer in cameras:
        cameras.remove(prefer)
        cameras.insert(0, prefer)
    if not cameras:
        raise PlanningError(f"{what} ({xy[0]:g}, {xy[1]:g}) is outside every camera's view")
    first_error: PlanningError | None = None
    for cid in cameras:
        try:
            reply = snap(cid)
        except ObstacleError:
            raise
        except PlanningError as exc:
            first_error = first_error or exc
            continue
        return Anchor(cid, int(reply["waypoint"]), float(reply["distance"]), tuple(reply["point"]), tuple(xy))
    assert first_error is not None
    raise first_error


def open_query(network: Network, parent: ParentGraph, start: tuple[float, float],
               goal: tuple[float, float]) -> tuple[Link, Anchor, Anchor]:
    """The asking camera's link (it asks on the AGV's behalf) and both anchors, snapped by their cameras."""
    both = shared_camera(parent, start, goal)
    link = network.link(asking_camera(parent, start, goal))
    s = locate(parent, start, "start",
               lambda cid: link.request(cid, "snap", {"point": list(start), "what": "start"}), both)
    g = locate(parent, goal, "goal",
               lambda cid: link.request(cid, "snap", {"point": list(goal), "what": "goal"}), both)
    return link, s, g


def check_query(free: np.ndarray, start: tuple[float, float], goal: tuple[float, float],
                raw: np.ndarray | None = None, clearance: float = 0.0) -> None:
    """Bad queries on the whole map: outside it, on an obstacle or inside the clearance kept from
    one, or in different free components.

    `free` is the occupancy the planners use (obstacles grown by `clearance`); `raw`, the map as
    mapped, tells a point on an obstacle from one that is only too close to it, so the message
    says which. Components are 4-connected because the line-of-sight test never cuts a corner.
    """
    h, w = free.shape
    cells = []
    for what, (x, y) in (("start", start), ("goal", goal)):
        ix, iy = int(round(x)), int(round(y))
        if not (0 <= ix < w and 0 <= iy < h):
            raise PlanningError(f"{what} ({x:g}, {y:g}) is outside the {w}x{h} map")
        if not free[iy, ix]:
            if raw is None:
                raise ObstacleError(f"{what} ({x:g}, {y:g}) {ON_OBSTACLE}")
            if not raw[iy, ix]:
                raise ObstacleError(f"{what} ({x:g}, {y:g}) is on an obstacle")
            raise ObstacleError(f"{what} ({x:g}, {y:g}) is free but within the robot's {clearance:g} px "
                                "clearance of an obstacle")
        cells.append((iy, ix))
    _, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    if labels[cells[0]] != labels[cells[1]]:
        raise PlanningError(f"start {start} and goal {goal} are in different free components of the map")
