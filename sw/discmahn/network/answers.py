"""A planning camera's check of what other cameras answer, against what it knows itself.

It knows P (every camera's view and neighbours), its own occupancy, and the transition points it
agreed with its neighbours. So: every point camera I returns lies in I's view; a transition point
`a-b-k` comes from a or b, lies in their overlap, and is exactly the agreed one when this camera is
a or b; a point inside this camera's own view is not on an obstacle it sees. An answer that fails is
rejected (the link treats its sender as failing), whatever its transport proved about who sent it.
"""
from __future__ import annotations

import numpy as np

from discmahn.gateways import Transition
from discmahn.hierarchy import ParentGraph
from discmahn.layout import intersect
from discmahn.network.messages import MalformedMessage


class AnswerCheck:
    def __init__(self, parent: ParentGraph, cam_id: int, view: np.ndarray, transitions: list[Transition]) -> None:
        self.parent, self.id, self.view = parent, cam_id, view
        self.agreed = {t.key: t.point for t in transitions}

    def __call__(self, camera: int, kind: str, reply: dict) -> None:
        for key, xy in _transition_points(kind, reply):
            self._transition(camera, key, xy)
        for xy in _points(kind, reply):
            self._point(camera, xy)

    def _point(self, camera: int, xy: list[float]) -> None:
        if not _inside(self.parent.subviews[camera], xy):
            raise MalformedMessage(f"answer rejected: point {_fmt(xy)} is outside camera {camera}'s view")
        x0, y0, w, h = self.parent.subviews[self.id]
        if _inside((x0, y0, w, h), xy):
            ix, iy = int(round(xy[0])) - x0, int(round(xy[1])) - y0
            # one pixel of slack: two cameras' own segmentations of a shared strip may differ by an edge
            if not self.view[max(iy - 1, 0):iy + 2, max(ix - 1, 0):ix + 2].any():
                raise MalformedMessage(f"answer rejected: point {_fmt(xy)} of camera {camera} is on an "
                                       f"obstacle camera {self.id} sees")

    def _transition(self, camera: int, key: str, xy: list[float]) -> None:
        try:
            a, b, _ = (int(part) for part in key.split("-"))
        except ValueError:
            raise MalformedMessage(f"answer rejected: {key!r} is not a transition key") from None
        other = b if a == camera else a
        if camera not in (a, b) or other not in self.parent.neighbours.get(camera, ()):
            raise MalformedMessage(f"answer rejected: camera {camera} sent transition point {key} "
                                   f"it does not share")
        region = intersect(self.parent.subviews[a], self.parent.subviews[b])
        if region is None or not _inside(region, xy):
            raise MalformedMessage(f"answer rejected: transition point {key} at {_fmt(xy)} is outside the "
                                   f"overlap of cameras {a} and {b}")
        if self.id in (a, b) and (key not in self.agreed or tuple(map(float, xy)) != tuple(self.agreed[key])):
            raise MalformedMessage(f"answer rejected: transition point {key} at {_fmt(xy)} is not the one "
                                   f"camera {self.id} agreed")


def _points(kind: str, reply: dict) -> list:
    if kind == "snap":
        return [reply["point"]]
    if kind == "crossing":
        return [e[3:5] for e in reply["exits"]]
    if kind in ("local_path", "greedy_step", "border_table"):
        return reply.get("points", [])
    return []


def _transition_points(kind: str, reply: dict) -> list[tuple[str, list[float]]]:
    if kind == "crossing":
        return [(e[1], e[3:5]) for e in reply["exits"]]
    if kind == "border_table":
        return list(zip(reply["keys"], reply["points"]))
    return []


def _inside(rect: tuple[int, int, int, int], xy: list[float]) -> bool:
    """The same test as ParentGraph.cameras_seeing: pixel centres on integers."""
    x0, y0, w, h = rect
    return x0 - 0.5 <= xy[0] < x0 + w - 0.5 and y0 - 0.5 <= xy[1] < y0 + h - 0.5


def _fmt(xy: list[float]) -> str:
    return f"({xy[0]:g}, {xy[1]:g})"
