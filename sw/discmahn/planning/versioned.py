"""D-A* over a map that changes: a camera's planning agent is rebuilt only when its graph's version rises.

A camera's agent holds its child graph and the shortest-path trees from each of its transition
points (`CameraAgent`), which take most of the time of building the planners; a change of one
camera's map invalidates only that camera's agent, so a robot's new path after a change costs the
changed cameras' agents and one query.
"""
from __future__ import annotations

from discmahn.hierarchy import child_graph, parent_graph
from discmahn.planning.camera import CameraAgent
from discmahn.planning.dastar import plan_dastar
from discmahn.planning.links import InProcessNetwork
from discmahn.planning.path import Path
from discmahn.waypoints import CameraGraph


class VersionedPlanners:
    """D-A* in process over graphs that carry versions; agents are kept per (camera, version)."""

    def __init__(self) -> None:
        self._agents: dict[int, tuple[int, CameraAgent]] = {}

    def plan(self, graphs: list[CameraGraph], versions: dict[int, int], start: tuple[float, float],
             goal: tuple[float, float]) -> Path:
        """A D-A* path on the current graphs; agents of cameras whose version changed are rebuilt."""
        parent = parent_graph(graphs)
        for g in graphs:
            kept = self._agents.get(g.id)
            if kept is None or kept[0] != versions[g.id]:
                self._agents[g.id] = (versions[g.id], CameraAgent(child_graph(g), parent))
        network = InProcessNetwork({cid: agent.handle for cid, (_, agent) in self._agents.items()})
        return plan_dastar(network, parent, start, goal)
