"""Planning over a changing map (planning/versioned.py): what is kept per camera lasts only while its version stands."""
from __future__ import annotations

import numpy as np
import pytest

from discmahn.errors import PlanningError
from discmahn.planning.planners import Planners
from discmahn.planning.versioned import VersionedPlanners
from discmahn.simgraph import lattice_cameras

START, GOAL = (10.0, 20.0), (140.0, 20.0)


def corridor(wall: slice | None) -> list:
    """Three cameras side by side over a 150x40 corridor; `wall` (rows) blocks x 70..75, in the middle camera only."""
    free = np.ones((40, 150), bool)
    if wall is not None:
        free[wall, 70:76] = False
    return lattice_cameras(free, 1, 3, overlap=10, spacing=6)


def changed_versions(before: list, after: list, versions: dict[int, int]) -> dict[int, int]:
    """Versions with each camera whose graph differs raised by one."""
    out = dict(versions)
    for a, b in zip(before, after):
        if not (np.array_equal(a.waypoints, b.waypoints) and np.array_equal(a.edges, b.edges)):
            out[a.id] += 1
    return out


@pytest.mark.parametrize("planner", ["cached", "dastar"])
def test_a_change_drops_only_the_changed_cameras_agent_and_table(planner):
    robots = VersionedPlanners()
    open_, versions = corridor(None), {0: 0, 1: 0, 2: 0}
    first = robots.plan(open_, versions, START, GOAL, planner)
    again = robots.plan(open_, versions, START, GOAL, planner)
    assert np.allclose(first.points, again.points)
    if planner == "cached":
        assert first.stats["tables_fetched"] >= 2 and again.stats["tables_fetched"] == 0  # kept between queries

    closed = corridor(slice(0, 40))
    versions = changed_versions(open_, closed, versions)
    assert versions == {0: 0, 1: 1, 2: 0}  # the wall is in the middle camera's view only
    # the middle camera's old table would still cross it (and its new agent then fail to connect)
    with pytest.raises(PlanningError, match="no path"):
        robots.plan(closed, versions, START, GOAL, planner)

    gap = corridor(slice(0, 30))
    versions = changed_versions(closed, gap, versions)
    path = robots.plan(gap, versions, START, GOAL, planner)
    fresh = Planners.from_cameras(gap).plan(planner, START, GOAL)
    assert np.allclose(path.points, fresh.points) and path.cost == pytest.approx(fresh.cost)
    assert path.points[:, 1].max() >= 30  # through the gap at the bottom
    if planner == "cached":
        assert path.stats["tables_fetched"] == 1  # the middle camera's, the others kept
