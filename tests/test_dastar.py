"""D-A*, greedy and the cached variant against a brute-force optimum on the joined graph."""
from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from discmahn.errors import PlanningError
from discmahn.hierarchy import build_hierarchy
from discmahn.planning.camera import CameraAgent
from discmahn.planning.dastar import plan_dastar
from discmahn.planning.links import InProcessNetwork
from discmahn.planning.planners import Planners
from discmahn.simgraph import random_queries, synthetic_cameras
from discmahn.waypoints import CameraGraph


def brute_force(cams: list[CameraGraph], start: tuple[float, float], goal: tuple[float, float]) -> float:
    """Dijkstra (networkx) on every waypoint graph joined, written apart from the planners' code.

    The synthetic starts and goals sit on waypoints of a single camera, so no snapping is needed.
    """
    g = nx.Graph()
    where = {}
    for cam in cams:
        for i, (x, y) in enumerate(cam.waypoints):
            where[(x, y)] = ("w", cam.id, i)
        for i, j in cam.edges:
            g.add_edge(("w", cam.id, i), ("w", cam.id, j), weight=math.dist(cam.waypoints[i], cam.waypoints[j]))
        for tp in cam.transition_points:
            for i in tp.attached:
                g.add_edge(("t", cam.id, tp.key), ("w", cam.id, i), weight=math.dist(tp.point, cam.waypoints[i]))
            g.add_edge(("t", cam.id, tp.key), ("t", tp.neighbour, tp.key), weight=0.0)
    return nx.dijkstra_path_length(g, where[start], where[goal])


@pytest.mark.parametrize("grid,connectivity,seed", [(4, 0.25, 1), (6, 0.5, 2), (8, 0.75, 3)])
def test_no_planner_beats_the_optimum_and_cached_is_exact(grid, connectivity, seed):
    cams = synthetic_cameras(grid, connectivity, seed=seed)
    planners = Planners.from_cameras(cams)
    for start, goal in random_queries(cams, 12, seed=seed + 100):
        best = brute_force(cams, start, goal)
        assert planners.plan("flat", start, goal).cost == pytest.approx(best, rel=1e-9)
        assert planners.plan("cached", start, goal).cost == pytest.approx(best, rel=1e-9)
        for name in ("dastar", "greedy"):
            assert planners.plan(name, start, goal).cost >= best * (1 - 1e-9)


def test_dastar_is_close_to_optimal_and_beats_greedy_on_average():
    cams = synthetic_cameras(10, 0.5, seed=7)
    planners = Planners.from_cameras(cams)
    ratios, vs_greedy = [], []
    for start, goal in random_queries(cams, 30, seed=8):
        flat = planners.plan("flat", start, goal).cost
        d = planners.plan("dastar", start, goal).cost
        ratios.append(d / flat)
        vs_greedy.append(d / planners.plan("greedy", start, goal).cost)
    assert np.mean(ratios) < 1.10
    assert np.mean(vs_greedy) < 1.0


def test_path_is_rebuilt_through_the_cameras_of_the_parent_path():
    cams = synthetic_cameras(5, 0.5, seed=9)
    planners = Planners.from_cameras(cams)
    start, goal = tuple(cams[0].waypoints[0]), tuple(cams[24].waypoints[0])
    path = planners.plan("dastar", start, goal)
    assert path.cameras[0] == 0 and path.cameras[-1] == 24
    parent = planners.hierarchy.parent
    assert all(b in parent.neighbours[a] for a, b in zip(path.cameras, path.cameras[1:]))
    # without obstacles the driven path drops every transition point and is not longer than its cost
    assert len(path.waypoints(None)) == int((~path.transition).sum())
    assert path.length() <= path.cost + 1e-9
    # one crossing request per expanded camera but the start, plus goal snap, line 15 and rebuild
    assert path.requests <= path.stats["expansions"] - 1 + 2 + len(path.cameras)


def test_searches_are_bounded_by_the_number_of_cameras():
    cams = synthetic_cameras(6, 0.25, seed=10)
    # cut the parent graph into two halves: no transition point joins columns 2 and 3
    for cam in cams:
        col = cam.id % 6
        other = {2: 1, 3: -1}.get(col)
        if other is not None:
            cam.neighbours = [n for n in cam.neighbours if n != cam.id + other]
            cam.transition_points = [tp for tp in cam.transition_points if tp.neighbour != cam.id + other]
    planners = Planners.from_cameras(cams)
    start, goal = tuple(cams[0].waypoints[0]), tuple(cams[5].waypoints[0])
    for name in ("greedy", "dastar", "cached", "flat"):
        with pytest.raises(PlanningError):
            planners.plan(name, start, goal)
    # D-A* asks each (camera, entry point) of the start's half at most once: a camera again only from
    # an entry that arrives clearly cheaper than its first expansion reached it
    link_counts = []
    network = planners.network

    class Counting(InProcessNetwork):
        def link(self, asker):
            link = super().link(asker)
            link_counts.append(link)
            return link

    with pytest.raises(PlanningError):
        plan_dastar(Counting(network.handlers), planners.hierarchy.parent, start, goal)
    half = [cam for cam in cams if cam.id % 6 < 3]
    entries = 1 + sum(len(cam.transition_points) for cam in half)
    assert link_counts[0].stats.requests <= entries + 2


def test_agents_built_one_camera_at_a_time_give_the_same_paths():
    cams = synthetic_cameras(5, 0.5, seed=11)
    h = build_hierarchy(cams)
    separate = InProcessNetwork({c.id: CameraAgent.from_camera(c, h.parent).handle for c in cams})
    shared = Planners(h)
    for start, goal in random_queries(cams, 5, seed=12):
        a = plan_dastar(separate, h.parent, start, goal)
        b = shared.plan("dastar", start, goal)
        assert a.cost == b.cost and a.requests == b.requests and a.bytes == b.bytes


def test_a_view_split_by_a_wall_is_crossed_twice():
    """Start and goal in one camera whose wall the path must go round through the other camera."""
    from discmahn.simgraph import lattice_cameras

    free = np.ones((60, 110), bool)
    free[28:33, 50:] = False  # splits camera 1 (x >= 50) into a top and a bottom part
    cams = lattice_cameras(free, 1, 2, overlap=10, spacing=6)
    planners = Planners.from_cameras(cams)
    best = planners.plan("flat", (100.0, 10.0), (100.0, 50.0))
    for name in ("greedy", "dastar", "cached"):
        path = planners.plan(name, (100.0, 10.0), (100.0, 50.0))
        assert path.cameras == [1, 0, 1], name
        assert path.points[:, 0].min() < 50  # round the wall's end in camera 0
        assert path.cost >= best.cost * (1 - 1e-9)
    assert planners.plan("cached", (100.0, 10.0), (100.0, 50.0)).cost == pytest.approx(best.cost)



@pytest.mark.parametrize("seed", [4, 5])
def test_a_camera_entered_first_the_long_way_is_asked_again_from_the_short_way(seed):
    # Closing each camera for good at its first expansion (the paper's A* over cameras read
    # literally) made these queries up to 1.19-1.20x the flat optimum: a camera first entered from
    # the side the heuristic favoured refused the cheaper entry found later.
    cams = synthetic_cameras(3, 0.25, seed=seed)
    planners = Planners.from_cameras(cams)
    worst = max(planners.plan("dastar", s, g).cost / planners.plan("flat", s, g).cost
                for s, g in random_queries(cams, 40, seed=seed))
    assert worst <= 1.05
