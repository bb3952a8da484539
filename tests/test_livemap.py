"""The living map on a small 2x2 hall: after every update the graphs pass the independent checks of
test_graph_shapes, neighbours agree on every transition point (and on what agreeing from scratch
gives), versions rise, transient obstacles never reshape the graph, and the cameras' occupancy
follows the world's truth."""
from __future__ import annotations

import numpy as np
import pytest
from test_graph_shapes import check_graphs, walk_clear

from discmahn.config import LiveOptions, MappingOptions
from discmahn.envgen import warehouse
from discmahn.errors import PlanningError
from discmahn.frames import Frame, simulated_frames
from discmahn.gateways import camera_gateways, transitions_between
from discmahn.layout import builtin_layout
from discmahn.livemap import LiveMap
from discmahn.mapping import border_width
from discmahn.occupancy import iou
from discmahn.planning.planners import Planners
from discmahn.planning.versioned import VersionedPlanners
from discmahn.sources import compose
from discmahn.world import Event, World

LAYOUT = builtin_layout(2, 2, (320, 240), 20)
OPTS = MappingOptions(epochs=4)
LIVE = LiveOptions(persist_s=0.3)
EVENTS = [
    Event("pallet", 0.2, rect=(60, 95, 30, 20)),  # the middle of camera 0's view
    Event("close", 0.2, rect=(250, 70, 20, 64)),  # an aisle closed completely, shelf to shelf
    Event("pallet", 0.6, rect=(300, 300, 20, 20)),  # on the border of cameras 2 and 3
    Event("pallet", 0.6, rect=(295, 205, 30, 30)),  # where all four cameras meet
    Event("remove", 0.6, rect=(40, 236, 30, 40)),  # a piece of shelf taken away
    Event("pallet", 1.0, 1.1, rect=(500, 330, 30, 30)),  # undone a frame later
    Event("forklift", 0.0, path=((30.0, 200.0), (590.0, 200.0)), speed=300.0),
]


@pytest.fixture(scope="module")
def run():
    hall = warehouse(2, 2, (320, 240), 20, seed=0)
    world = World(hall, EVENTS, seed=0)
    frames = simulated_frames(world, LAYOUT, fps=10, seconds=1.6)
    live = LiveMap(LAYOUT, next(frames), OPTS, LIVE)
    history = []
    for frame in frames:
        before = dict(live.versions)
        log = live.step(frame)
        history.append((frame, log, dict(live.versions)))
        if live.versions != before:
            check_state(live, {c for c in before if live.versions[c] != before[c]})
    return world, live, history


def composed(live: LiveMap) -> np.ndarray:
    return compose({cid: c.view for cid, c in live.cameras.items()}, LAYOUT)


def own_view(live: LiveMap, cid: int) -> np.ndarray:
    """The hall as camera cid alone sees it (its own view pasted into an occupied hall): each camera's
    graph answers to its own occupancy, which in an overlap may differ by a pixel from its neighbour's."""
    out = np.zeros((LAYOUT.map_size[1], LAYOUT.map_size[0]), bool)
    x, y, w, h = LAYOUT.camera(cid).rect
    out[y : y + h, x : x + w] = live.cameras[cid].view
    return out


def check_state(live: LiveMap, changed: set[int]) -> None:
    """The issue's checks after an update: the graphs that changed, and every pair's agreement."""
    for g in live.graphs:
        if g.id in changed:
            check_graphs(own_view(live, g.id), [g], OPTS.clearance)
    graphs = {g.id: g for g in live.graphs}
    gateways = {cid: camera_gateways(g.free, LAYOUT, cid, border_width(LAYOUT, cid, OPTS)) for cid, g in graphs.items()}
    for (a, b), agreed in live.transitions.items():
        mine = [(tp.key, tp.point) for tp in graphs[a].transition_points if tp.neighbour == b]
        theirs = [(tp.key, tp.point) for tp in graphs[b].transition_points if tp.neighbour == a]
        scratch = transitions_between(a, gateways[a][b], b, gateways[b][a], LAYOUT.overlap(a, b))
        assert mine == theirs == [(t.key, t.point) for t in agreed] == [(t.key, t.point) for t in scratch], (a, b)


def test_every_static_event_lands_and_versions_rise(run):
    world, live, history = run
    statics = [e for _, log, _ in history for e in log if e["kind"] == "static"]
    assert statics, "no static update"
    seen = {c for e in statics for c in e["cameras"]}
    assert seen == {0, 1, 2, 3}  # the corner pallet reaches all four
    assert any(e["transitions_changed"] for e in statics)  # the border and corner pallets
    for (_, _, before), (_, log, after) in zip(history, history[1:]):
        bumped = {int(c) for e in log if e["kind"] == "static" for c in e["versions"]}
        assert all(after[c] == before[c] + (c in bumped) for c in after)
    truth = world.static_free(1.6)
    assert iou(composed(live), truth) > 0.99
    for e in EVENTS[:4]:
        x, y, w, h = e.rect
        assert (~composed(live)[y : y + h, x : x + w]).mean() > 0.8, e
    x, y, w, h = EVENTS[4].rect
    assert composed(live)[y + 5 : y + h - 5, x + 5 : x + w - 5].all()  # the shelf is gone
    # waypoints grew back into the space the shelf left
    local = np.vstack([g.waypoints for g in live.graphs])
    assert ((local[:, 0] >= x) & (local[:, 0] < x + w) & (local[:, 1] >= y) & (local[:, 1] < y + h)).any()


def test_transients_are_reported_and_never_map(run):
    world, live, history = run
    undone = EVENTS[5].rect
    for frame, log, _ in history:
        for e in log:
            if e["kind"] == "static":
                x, y, w, h = e["rect"]
                assert not (x < undone[0] + undone[2] and undone[0] < x + w and y < undone[1] + undone[3]
                            and undone[1] < y + h), "the pallet taken away a frame later reached the map"
    x, y, w, h = undone
    assert composed(live)[y : y + h, x : x + w].all()


def test_paths_route_round_the_closed_aisle(run):
    world, live, _ = run
    free = composed(live)
    plan = Planners.from_cameras(live.graphs)
    path = plan.plan("dastar", (230.0, 100.0), (290.0, 100.0))  # either side of the barrier
    pts = path.waypoints(free)
    assert all(walk_clear(free, pts[i], pts[i + 1]) for i in range(len(pts) - 1))
    assert path.length(free) > 150  # round the shelf row, not through the barrier (60 px)


def test_blank_and_wrong_frames_keep_the_map(run):
    _, live, history = run
    before = [g.waypoints.copy() for g in live.graphs]
    versions = dict(live.versions)
    t = history[-1][0].t
    blank = Frame(999, t + 0.1, {cam.id: np.zeros((240, 320, 3), np.uint8) for cam in LAYOUT.cameras})
    log = live.step(blank)
    assert [e["kind"] for e in log] == ["blank"] * 4 and "covered or blinded" in log[0]["problem"]
    log = live.step(Frame(1000, t + 0.2, {cam.id: np.zeros((10, 10, 3), np.uint8) for cam in LAYOUT.cameras}))
    assert {e["kind"] for e in log} == {"skipped"}
    log = live.step(Frame(1001, t + 0.3, problem="frame 1001 (x.png) is 10x10 px"))
    assert log[0]["kind"] == "skipped"
    assert live.versions == versions and all(np.array_equal(a, g.waypoints) for a, g in zip(before, live.graphs))


def test_repair_keeps_the_clearance():
    """With a robot radius, the repaired graphs keep it from the new pallet and from obstacles the
    neighbour sees just beyond a view's edge (the planning mask is recomputed round the change)."""
    opts = MappingOptions(epochs=3, clearance=3.0)
    hall = warehouse(2, 2, (320, 240), 20, seed=0)
    world = World(hall, [Event("pallet", 0.1, rect=(295, 205, 30, 30))], seed=1)
    frames = simulated_frames(world, LAYOUT, fps=10, seconds=0.2)
    live = LiveMap(LAYOUT, next(frames), opts, LiveOptions(persist_s=0.0))
    for frame in frames:
        live.step(frame)
    assert all(v >= 1 for v in live.versions.values())
    hall_seen = composed(live)
    for g in live.graphs:
        x, y, w, h = g.subview
        seen = hall_seen.copy()
        seen[y : y + h, x : x + w] = live.cameras[g.id].view  # inside its view, only its own occupancy
        check_graphs(seen, [g], opts.clearance)


def test_a_border_closed_and_opened_again_takes_its_edge_out_of_p_and_back():
    """Both passages between two cameras closed: no transition is left, so P's edge between them goes
    on both sides (no path across); opened again, the transitions and the edge come back."""
    layout = builtin_layout(1, 2, (320, 240), 20)
    shut = [Event("close", 0.2, 1.0, rect=(290, 74, 40, 158)), Event("close", 0.2, 1.0, rect=(290, 8, 40, 42))]
    world = World(warehouse(1, 2, (320, 240), 20, seed=0), shut, seed=0)
    frames = simulated_frames(world, layout, fps=10, seconds=1.6)
    live = LiveMap(layout, next(frames), OPTS, LIVE)
    planners = VersionedPlanners()
    ends = ((250.0, 150.0), (370.0, 150.0))
    assert [g.neighbours for g in live.graphs] == [[1], [0]] and live.transitions[(0, 1)]
    seen = []
    for frame in frames:
        live.step(frame)
        linked = [list(g.neighbours) for g in live.graphs]
        if not seen or seen[-1][0] != linked:
            try:
                planners.plan(live.graphs, live.versions, *ends)
                found = True
            except PlanningError:
                found = False
            seen.append((linked, bool(live.transitions[(0, 1)]), found))
    assert seen == [([[1], [0]], True, True), ([[], []], False, False), ([[1], [0]], True, True)], seen


def test_a_capped_camera_keeps_its_cap_through_a_repair():
    """With `max_waypoints`, a repair whose relearned region gets the camera's density, its corners
    and the join's waypoints would overflow the cap (108 of 100 on camera 0 here, a shelf taken away
    beside a new pallet): the repaired graph is trimmed back to the cap and keeps every promise."""
    opts = MappingOptions(epochs=3, max_waypoints=100)
    world = World(warehouse(2, 2, (320, 240), 20, seed=0), [Event("remove", 0.1, rect=(40, 236, 30, 40)),
                  Event("pallet", 0.1, rect=(60, 95, 30, 20)), Event("remove", 0.1, rect=(400, 100, 60, 60))], seed=1)
    frames = simulated_frames(world, LAYOUT, fps=10, seconds=0.2)
    live = LiveMap(LAYOUT, next(frames), opts, LiveOptions(persist_s=0.0))
    for frame in frames:
        live.step(frame)
    repaired = [g for g in live.graphs if live.versions[g.id] >= 1]
    assert len(repaired) >= 2 and all(len(g.waypoints) <= 100 for g in live.graphs)
    hall_seen = composed(live)
    for g in repaired:
        x, y, w, h = g.subview
        seen = hall_seen.copy()
        seen[y : y + h, x : x + w] = live.cameras[g.id].view
        check_graphs(seen, [g], opts.clearance)
