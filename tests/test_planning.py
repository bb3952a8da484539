"""Local search, snapping, the link, path assembly and shortcutting, and bad queries."""
from __future__ import annotations

import json

import numpy as np
import pytest

from discmahn.errors import InputError, NetworkError, PlanningError
from discmahn.hierarchy import parent_graph
from discmahn.lineofsight import inflate_obstacles, segment_clear
from discmahn.planning.camera import CameraAgent, agents
from discmahn.planning.links import InProcessNetwork
from discmahn.planning.path import Path, polyline_length, shortcut
from discmahn.planning.planners import PLANNERS, Planners
from discmahn.planning.query import check_query
from discmahn.simgraph import lattice_cameras, synthetic_cameras


def walled_map() -> np.ndarray:
    """110x110, a wall down the middle with a gap at the top only."""
    free = np.ones((110, 110), bool)
    free[20:110, 50:60] = False
    return free


@pytest.fixture(scope="module")
def walled():
    free = walled_map()
    cams = lattice_cameras(free, 2, 2, overlap=10, spacing=8)
    return free, cams, Planners.from_cameras(cams)


def valid(path: Path, free: np.ndarray) -> bool:
    pts = path.waypoints(free)
    return all(segment_clear(free, *pts[i], *pts[i + 1]) for i in range(len(pts) - 1))


@pytest.mark.parametrize("name", PLANNERS)
def test_every_planner_goes_round_the_wall(walled, name):
    free, _, planners = walled
    path = planners.plan(name, (10.0, 80.0), (100.0, 80.0))
    assert path.points[0].tolist() == [10.0, 80.0] and path.points[-1].tolist() == [100.0, 80.0]
    assert valid(path, free)
    assert path.points[:, 1].min() < 20  # through the gap at the top
    assert path.length(free) <= path.cost + 1e-9


def test_shortcut_is_clear_and_never_longer(walled):
    free, _, planners = walled
    pts = planners.plan("dastar", (10.0, 80.0), (100.0, 80.0)).waypoints(free)
    short = shortcut(pts, free)
    assert polyline_length(short) < polyline_length(pts)
    assert all(segment_clear(free, *short[i], *short[i + 1]) for i in range(len(short) - 1))
    assert len(short) <= 4  # start, round the wall's top corners, goal


def test_transition_point_stays_where_its_neighbours_cannot_see_each_other():
    free = np.ones((20, 20), bool)
    free[5:20, 8:12] = False
    pts = np.array([[2.0, 10.0], [10.0, 2.0], [18.0, 10.0]])
    path = Path(pts, np.array([False, True, False]), 0.0, [])
    assert len(path.waypoints(free)) == 3
    assert len(path.waypoints(None)) == 2  # the paper's rule on a map without obstacles


def test_requests_are_counted_with_their_json_size():
    cams = synthetic_cameras(3, 0.5, seed=5)
    network = InProcessNetwork({cid: a.handle for cid, a in agents(cams, parent_graph(cams)).items()})
    link = network.link(0)
    payload = {"point": cams[4].waypoints[0].tolist(), "what": "goal"}
    reply = link.request(4, "snap", payload)
    assert reply["waypoint"] == 0 and reply["distance"] == 0.0
    sent = len(json.dumps({"kind": "snap", "payload": payload}, separators=(",", ":")))
    got = len(json.dumps(reply, separators=(",", ":")))
    assert (link.stats.requests, link.stats.bytes) == (1, sent + got)
    link.request(0, "snap", {"point": cams[0].waypoints[0].tolist()})
    assert link.stats.requests == 1 and link.stats.local_calls == 1


def test_errors_travel_back_through_the_link():
    cams = synthetic_cameras(2, 0.5, seed=5)
    network = InProcessNetwork({cid: a.handle for cid, a in agents(cams, parent_graph(cams)).items()})
    link = network.link(0)
    with pytest.raises(InputError, match="does not answer requests of kind 'bogus'"):
        link.request(1, "bogus", {})
    with pytest.raises(InputError, match="has no node"):
        link.request(1, "local_path", {"from": {"wp": 999}, "to": {"wp": 0}})
    with pytest.raises(NetworkError, match="camera 7 is not on the network"):
        link.request(7, "snap", {"point": [0, 0]})


def test_a_camera_answers_from_its_own_graph_only():
    cams = synthetic_cameras(2, 0.5, seed=6)
    agent = CameraAgent.from_camera(cams[3], parent_graph(cams))
    assert agent.child.camera_id == 3 and len(agent.child.points) == len(cams[3].waypoints) + len(cams[3].transition_points)
    table = agent.handle("border_table", {})
    assert len(table["costs"]) == len(cams[3].transition_points)
    assert all(table["costs"][i][i] == 0.0 for i in range(len(table["costs"])))


def test_a_boolean_is_not_a_waypoint_index():
    cams = synthetic_cameras(2, 0.5, seed=6)
    agent = CameraAgent.from_camera(cams[3], parent_graph(cams))
    assert agent.node({"wp": 1}) == 1
    for ref in ({"wp": True}, {"wp": False}, {"wp": 1.0}, {"wp": -1}, {"wp": len(cams[3].waypoints)}):
        with pytest.raises(InputError, match="has no node"):
            agent.node(ref)


@pytest.mark.parametrize("name", PLANNERS)
def test_bad_queries_say_what_is_wrong(walled, name):
    _, _, planners = walled
    with pytest.raises(PlanningError, match=r"start \(-30, 5\) is outside every camera's view"):
        planners.plan(name, (-30.0, 5.0), (100.0, 80.0))
    with pytest.raises(PlanningError, match=r"goal \(55, 80\) is on an obstacle"):
        planners.plan(name, (10.0, 80.0), (55.0, 80.0))


@pytest.mark.parametrize("name", PLANNERS)
def test_goal_in_another_component_ends_with_an_error(name):
    free = walled_map()
    free[0:20, 50:60] = False  # close the gap: two components
    cams = lattice_cameras(free, 2, 2, overlap=10, spacing=8)
    with pytest.raises(PlanningError, match="no .*from|found no way"):
        Planners.from_cameras(cams).plan(name, (10.0, 80.0), (100.0, 80.0))
    with pytest.raises(PlanningError, match="different free components"):
        check_query(free, (10.0, 80.0), (100.0, 80.0))


@pytest.mark.parametrize("name", PLANNERS)
def test_camera_without_waypoints_is_named(name):
    free = np.ones((110, 110), bool)
    cams = lattice_cameras(free, 2, 2, overlap=10, spacing=8)
    cams[3].waypoints = np.zeros((0, 2))
    cams[3].edges = np.zeros((0, 2), np.int64)
    for tp in cams[3].transition_points:
        tp.attached = []
    with pytest.raises(PlanningError, match="camera 3 has no waypoints"):
        Planners.from_cameras(cams).plan(name, (10.0, 10.0), (100.0, 100.0))


def test_check_query_on_the_map():
    free = walled_map()
    check_query(free, (10.0, 80.0), (100.0, 80.0))
    with pytest.raises(PlanningError, match=r"goal \(200, 5\) is outside the 110x110 map"):
        check_query(free, (10.0, 80.0), (200.0, 5.0))
    with pytest.raises(PlanningError, match=r"start \(55, 50\) is on an obstacle"):
        check_query(free, (55.0, 50.0), (10.0, 5.0))


def test_check_query_tells_the_clearance_band_from_an_obstacle():
    raw = walled_map()
    grown = inflate_obstacles(raw, 3.0)
    with pytest.raises(PlanningError, match=r"^start \(48, 50\) is free but within the robot's 3 px clearance"):
        check_query(grown, (48.0, 50.0), (10.0, 5.0), raw, 3.0)
    with pytest.raises(PlanningError, match=r"^goal \(55, 50\) is on an obstacle$"):
        check_query(grown, (10.0, 5.0), (55.0, 50.0), raw, 3.0)
    check_query(grown, (46.0, 50.0), (10.0, 5.0), raw, 3.0)  # 4 px from the wall: outside the band


@pytest.mark.parametrize("name", PLANNERS)
def test_a_start_in_an_overlap_is_served_by_the_camera_that_also_sees_the_goal(walled, name):
    _, _, planners = walled
    # (52, 5) is nearer camera 0's centre, but camera 1 sees it and the goal as well
    path = planners.plan(name, (52.0, 5.0), (100.0, 10.0))
    assert path.cameras == [1]
    assert path.requests == 0
