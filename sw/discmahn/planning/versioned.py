"""Planning over a map that changes: what a camera's graph yields is kept only while its version stands.

Two things are kept per camera and dropped when that camera's graph's version rises: its planning
agent (`CameraAgent`: the child graph and the shortest-path trees from its transition points,
searched as requests need them) and, for the cached planner, its border-cost table as the asker
received it. So a robot's new path after a change costs the changed cameras' new agents, their
tables if the cached planner needs them, and one query; a stale table is never used.
"""
from __future__ import annotations

from discmahn.errors import InputError
from discmahn.hierarchy import child_graph, parent_graph
from discmahn.planning.cached import plan_cached
from discmahn.planning.camera import CameraAgent
from discmahn.planning.dastar import plan_dastar
from discmahn.planning.links import InProcessNetwork
from discmahn.planning.path import Path
from discmahn.planning.trees import Csr
from discmahn.waypoints import CameraGraph

PLANNERS = ("dastar", "cached")  # the decentralised planners that are exact on the joined graph


class VersionedPlanners:
    """D-A* or the cached planner in process over graphs that carry versions."""

    def __init__(self) -> None:
        self._agents: dict[int, tuple[int, CameraAgent]] = {}
        self._tables: dict[int, dict] = {}  # camera -> border table, for the agent kept in _agents
        Csr.from_adjacency([[]]).trees([0])  # compiled now (or loaded from Numba's cache), not at the first replanning

    def plan(self, graphs: list[CameraGraph], versions: dict[int, int], start: tuple[float, float],
             goal: tuple[float, float], planner: str = "dastar") -> Path:
        """A path on the current graphs; what was kept for a camera whose version changed is rebuilt."""
        if planner not in PLANNERS:
            raise InputError(f"unknown planner {planner!r} for a changing map (choose from {', '.join(PLANNERS)})")
        parent = parent_graph(graphs)
        for g in graphs:
            kept = self._agents.get(g.id)
            if kept is None or kept[0] != versions[g.id]:
                self._agents[g.id] = (versions[g.id], CameraAgent(child_graph(g), parent))
                self._tables.pop(g.id, None)
        network = InProcessNetwork({cid: agent.handle for cid, (_, agent) in self._agents.items()})
        if planner == "cached":
            return plan_cached(network, parent, start, goal, self._tables)
        return plan_dastar(network, parent, start, goal)
