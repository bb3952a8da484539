"""The waypoint graph on the shapes that used to break it (issue 11), judged by checkers that share no
code with the mapping: a brute-force grown-obstacle mask, a pure-Python component labelling, networkx
pieces, and a segment walk that tests every pixel square in the segment's box."""
from __future__ import annotations

from collections import deque

import networkx as nx
import numpy as np
import pytest

from discmahn import occupancy
from discmahn.bench.scenarios import random_pairs
from discmahn.cli import main
from discmahn.errors import InputError, PlanningError
from discmahn.gateways import camera_gateways, transitions_between
from discmahn.layout import grid_layout
from discmahn.config import MappingOptions
from discmahn.mapping import build_camera_graphs
from discmahn.sources import crop
from discmahn.planning.planners import Planners

AREA_PX = 64  # the "free area": 4-connected, 64 px or more


def grown(free: np.ndarray, r: float) -> np.ndarray:
    """Free pixels with no obstacle pixel centre within distance r (brute force over the disc's offsets)."""
    h, w = free.shape
    out = free.copy()
    big = int(np.ceil(r))
    for dy in range(-big, big + 1):
        for dx in range(-big, big + 1):
            if 0 < dx * dx + dy * dy <= r * r:
                occ = np.zeros((h, w), bool)  # occ[y, x]: pixel (x + dx, y + dy) is an obstacle
                occ[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)] = \
                    ~free[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)]
                out &= ~occ
    return out


def areas(free: np.ndarray) -> np.ndarray:
    """4-connected labels by breadth-first search (0: occupied or an area under AREA_PX)."""
    h, w = free.shape
    labels = np.zeros((h, w), np.int64)
    k = 0
    for y0, x0 in zip(*np.nonzero(free)):
        if labels[y0, x0]:
            continue
        k += 1
        labels[y0, x0] = k
        todo, cells = deque([(y0, x0)]), [(y0, x0)]
        while todo:
            y, x = todo.popleft()
            for ny, nx_ in ((y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)):
                if 0 <= ny < h and 0 <= nx_ < w and free[ny, nx_] and not labels[ny, nx_]:
                    labels[ny, nx_] = k
                    todo.append((ny, nx_))
                    cells.append((ny, nx_))
        if len(cells) < AREA_PX:
            for c in cells:
                labels[c] = -1
    labels[labels < 0] = 0
    return labels


def walk_clear(free: np.ndarray, a, b) -> bool:
    """Every pixel square [x-.5, x+.5] x [y-.5, y+.5] the closed segment a-b meets is free (and on the map)."""
    (ax, ay), (bx, by) = a, b
    h, w = free.shape
    for cy in range(int(np.floor(min(ay, by) - 0.5)), int(np.ceil(max(ay, by) + 0.5)) + 1):
        for cx in range(int(np.floor(min(ax, bx) - 0.5)), int(np.ceil(max(ax, bx) + 0.5)) + 1):
            if min(ax, bx) > cx + 0.5 or max(ax, bx) < cx - 0.5 or min(ay, by) > cy + 0.5 or max(ay, by) < cy - 0.5:
                continue
            side = [(bx - ax) * (py - ay) - (by - ay) * (px - ax) for px in (cx - 0.5, cx + 0.5)
                    for py in (cy - 0.5, cy + 0.5)]
            if min(side) <= 0 <= max(side) and not (0 <= cx < w and 0 <= cy < h and free[cy, cx]):
                return False
    return True


def check_graphs(free: np.ndarray, graphs, clearance: float) -> list[int]:
    """Issue 11's property 1 per camera, against the grown obstacles: every waypoint and edge clear,
    every free area exactly one piece, every transition point in an area attached to it. Returns
    the pieces per area of every camera (all ones)."""
    safe = grown(free, clearance)
    pieces = []
    for g in graphs:
        view = crop(safe, g.subview)
        labels = areas(view)
        local = g.waypoints - np.array(g.subview[:2], float)
        for i, j in g.edges:
            assert walk_clear(view, local[i], local[j]), f"camera {g.id}: edge {i}-{j} meets an obstacle"
        graph = nx.Graph()
        graph.add_nodes_from(range(len(local)))
        graph.add_edges_from(map(tuple, g.edges.tolist()))
        found = {}
        for comp in nx.connected_components(graph):
            for k in {labels[int(round(local[i, 1])), int(round(local[i, 0]))] for i in comp} - {0}:
                found[k] = found.get(k, 0) + 1
        for k in range(1, labels.max() + 1):
            if (labels == k).any():
                assert found.get(k, 0) == 1, f"camera {g.id}: a free area of {(labels == k).sum()} px holds " \
                                             f"{found.get(k, 0)} graph pieces"
                pieces.append(found[k])
        for tp in g.transition_points:
            t = (tp.point[0] - g.subview[0], tp.point[1] - g.subview[1])
            assert tp.attached and all(walk_clear(view, t, local[i]) for i in tp.attached), tp.key
    return pieces


def check_paths(free: np.ndarray, graphs, clearance: float, n: int = 12, planners=("dastar", "cached")) -> None:
    """Property 3: every pair whose start and goal share a free area is solved, and every segment of
    the path as driven and as shortcut keeps the clearance."""
    from discmahn.planning.path import shortcut

    safe = grown(free, clearance)
    plan = Planners.from_cameras(graphs)
    for start, goal in random_pairs(safe, n, seed=1):
        for name in planners:
            path = plan.plan(name, start, goal)
            driven = path.waypoints(safe)
            for pts in (driven, shortcut(driven, safe)):
                assert all(walk_clear(safe, pts[i], pts[i + 1]) for i in range(len(pts) - 1)), (name, start, goal)


def test_bent_one_pixel_passage():
    free = np.zeros((120, 200), bool)
    free[10:60, 10:60] = True  # room A
    free[60:110, 140:190] = True  # room B
    free[35, 60:100] = True  # a one-pixel passage that bends twice
    free[35:85, 100] = True
    free[85, 100:140] = True
    graphs, _, _ = build_camera_graphs(free, grid_layout((200, 120), 1, 2, overlap=20), MappingOptions(epochs=4))
    assert check_graphs(free, graphs, 0.0)
    check_paths(free, graphs, 0.0, n=6, planners=("dastar", "cached", "greedy", "flat"))


@pytest.mark.parametrize("cell_px", [2, 3])
def test_rooms_with_one_cell_doors(shared_dir, cell_px):
    free = occupancy.load_movingai(shared_dir / "movingai" / "room-32-32-4.map", cell_px)
    layout = grid_layout((free.shape[1], free.shape[0]), 3, 3)
    graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(epochs=4))
    check_graphs(free, graphs, 0.0)
    check_paths(free, graphs, 0.0)


def test_laser_scan_map_with_slivers_and_all_unknown_views(shared_dir):
    free = occupancy.load_ros_map(shared_dir / "rosmaps" / "nav2_turtlebot3_world" / "turtlebot3_world.yaml").free
    layout = grid_layout((free.shape[1], free.shape[0]), 3, 3)
    graphs, _, stats = build_camera_graphs(free, layout, MappingOptions(epochs=4))
    empty = [g.id for g in graphs if not crop(free, g.subview).any()]
    assert empty and all(len(graphs[i].waypoints) == 0 for i in empty)  # the unknown rim: empty cameras
    check_graphs(free, graphs, 0.0)
    check_paths(free, graphs, 0.0)


def test_a_camera_that_sees_nothing_is_routed_around():
    free = np.ones((300, 300), bool)
    layout = grid_layout((300, 300), 3, 3, overlap=20)
    x0, y0, w, h = layout.camera(4).rect
    free[y0 : y0 + h, x0 : x0 + w] = False  # the centre camera sees only obstacles
    graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(epochs=3))
    assert len(graphs[4].waypoints) == 0 and graphs[4].transition_points == []
    check_graphs(free, graphs, 0.0)
    plan = Planners.from_cameras(graphs)
    for name in ("greedy", "dastar", "cached", "flat"):
        pts = plan.plan(name, (20.0, 150.0), (280.0, 150.0)).waypoints(free)
        assert all(walk_clear(free, pts[i], pts[i + 1]) for i in range(len(pts) - 1))
    with pytest.raises(PlanningError):
        plan.plan("dastar", (20.0, 150.0), (150.0, 150.0))


def test_comb_shaped_overlap_band_gets_a_point_per_aisle():
    free = np.ones((200, 300), bool)
    layout = grid_layout((300, 200), 2, 1, overlap=20)
    (_, oy, _, oh) = layout.overlap(0, 1)
    aisles = [(10, 16), (40, 44), (80, 90), (130, 133), (200, 230), (260, 270)]
    free[oy + 3 : oy + 17, :] = False  # a row of shelves inside the band...
    for a, b in aisles:
        free[:, a:b] = True  # ...crossed by vertical aisles
    views = {cam.id: crop(free, cam.rect) for cam in layout.cameras}
    gw = {c: camera_gateways(views[c], layout, c, 20) for c in (0, 1)}
    mine = transitions_between(0, gw[0][1], 1, gw[1][0], layout.overlap(0, 1))
    theirs = transitions_between(1, gw[1][0], 0, gw[0][1], layout.overlap(0, 1))
    assert mine == theirs
    for a, b in aisles:
        assert any(a <= t.point[0] <= b - 1 and oy + 3 <= t.point[1] < oy + 17 for t in mine), (a, b)
    graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(epochs=3))
    check_graphs(free, graphs, 0.0)
    # down one aisle: the path crosses the band in that aisle, not through another crossing
    pts = Planners.from_cameras(graphs).plan("cached", (85.0, 20.0), (85.0, 180.0)).points
    in_band = pts[(pts[:, 1] >= oy + 3) & (pts[:, 1] < oy + 17)]
    assert len(in_band) and ((in_band[:, 0] >= 80) & (in_band[:, 0] <= 89)).all()


def test_clearance_on_a_map_with_narrow_gaps(shared_dir):
    free = occupancy.load_movingai(shared_dir / "movingai" / "room-32-32-4.map", 4)
    layout = grid_layout((free.shape[1], free.shape[0]), 2, 2)
    graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(epochs=3, clearance=1.5))
    assert all((g.free <= crop(free, g.subview)).all() for g in graphs)
    check_graphs(free, graphs, 1.5)
    check_paths(free, graphs, 1.5, planners=("dastar", "cached", "flat"))


@pytest.mark.parametrize("tolerance", [1.0, 3.0])
def test_outline_corners_keep_every_promise(shared_dir, tolerance):
    """Outline corners move off the obstacles' boundary (and a coarse outline far off it): on a scan
    map's slivers and unknown rim, at a clearance, over 3x3 cameras, every waypoint and edge and
    every path must stay clear of the grown obstacles and every free area one piece all the same."""
    free = occupancy.load_ros_map(shared_dir / "rosmaps" / "nav2_turtlebot3_world" / "turtlebot3_world.yaml").free
    layout = grid_layout((free.shape[1], free.shape[0]), 3, 3)
    opts = MappingOptions(epochs=3, clearance=3.0, corner_tolerance=tolerance)
    graphs, _, _ = build_camera_graphs(free, layout, opts)
    check_graphs(free, graphs, 3.0)
    check_paths(free, graphs, 3.0, planners=("dastar", "flat"))


def test_no_room_for_the_robot_is_one_line(tmp_path, capsys, shared_dir):
    slivers = np.zeros((100, 100), bool)
    slivers[::3, :] = True  # one-pixel lanes two pixels apart: no disc of radius 1 fits anywhere
    with pytest.raises(InputError, match="all narrower than the robot"):
        build_camera_graphs(slivers, grid_layout((100, 100), 1, 1), MappingOptions(clearance=1.0))
    maze = shared_dir / "movingai" / "maze-32-32-4.map"
    assert main(["map", "--movingai", str(maze), "--cell-px", "2", "--clearance", "6", "--out",
                 str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "all narrower than the robot" in err


def test_downscaled_samples_keep_a_one_pixel_passage():
    from discmahn.mapping import gng_samples

    free = np.zeros((120, 160), bool)
    free[10:50, 10:50] = True
    free[30, 50:110] = True  # one pixel wide, far narrower than a 4x4 block
    free[10:50, 110:150] = True
    samples, factor = gng_samples(free, 0.25)
    back = np.rint((samples + 0.5) * factor - 0.5).astype(int)
    assert factor == 4.0 and free[back[:, 1], back[:, 0]].all()  # every sample on a free pixel
    on_passage = back[(back[:, 0] >= 50) & (back[:, 0] < 110)]
    assert len(on_passage) == 14 and (on_passage[:, 1] == 30).all()  # one per block wholly along it


def test_sight_edges_join_each_waypoint_to_the_nearest_it_sees():
    from discmahn.waypoints import add_sight_edges

    free = np.ones((40, 60), bool)
    free[10:30, 20:24] = False  # a wall the edges must not cross
    rng = np.random.default_rng(3)
    nodes = rng.uniform(0, 59, (120, 2))
    nodes = nodes[[walk_clear(free, p, p) for p in nodes]]
    k = 5
    edges = add_sight_edges(nodes, np.array([[0, 1]]), free, k)
    got = {tuple(e) for e in edges.tolist()}
    assert (0, 1) in got  # the given edges stay
    want = {(0, 1)}
    for i, p in enumerate(nodes):
        d = np.hypot(*(nodes - p).T)
        d[i] = np.inf
        for j in np.argsort(d, kind="stable")[:k]:
            if walk_clear(free, p, nodes[j]):
                want.add((min(i, j), max(i, j)))
    assert got == want
    assert all(walk_clear(free, nodes[i], nodes[j]) for i, j in got if (i, j) != (0, 1))


def test_corner_waypoints_sit_diagonal_to_convex_corners_only():
    from discmahn.waypoints import corner_waypoints

    free = np.ones((12, 16), bool)
    free[4:7, 5:9] = False  # a block: four convex corners
    free[0, :] = False  # a wall along the top edge: no corner of its own inside the view
    got = {tuple(p) for p in corner_waypoints(free).astype(int).tolist()}
    assert got == {(4, 3), (9, 3), (4, 7), (9, 7)}  # (x, y) diagonal to the block's corners


def test_corner_spacing_keeps_corners_apart_and_the_sharpest():
    from discmahn.waypoints import corner_waypoints

    free = np.ones((30, 40), bool)
    free[10:20, 8:10] = False  # a thin wall: sharp tips top and bottom
    free[12:15, 25:28] = False  # a small block
    every = corner_waypoints(free)
    spaced = corner_waypoints(free, spacing=5)
    assert {tuple(p) for p in spaced.tolist()} <= {tuple(p) for p in every.tolist()}
    d = np.abs(spaced[:, None, :] - spaced[None, :, :]).max(axis=2)
    assert (d[~np.eye(len(spaced), dtype=bool)] >= 5).all()
    assert len(spaced) < len(every)


def test_outline_corners_ring_a_round_pillar_each_seeing_the_next():
    """A round pillar: pixel corners two or three pixels apart do not see each other (the chord cuts
    the disc), so a route round it wanted many; the outline's corners ring it close by, each seeing
    its neighbours on the ring, and a block's stay diagonal to its corner pixels."""
    from discmahn.waypoints import corner_waypoints

    free = np.ones((12, 16), bool)
    free[4:7, 5:9] = False
    free[0, :] = False
    got = {tuple(p) for p in np.rint(corner_waypoints(free, tolerance=1.0)).astype(int).tolist()}
    assert got == {(4, 3), (9, 3), (4, 7), (9, 7)}
    free = np.ones((40, 40), bool)
    ys, xs = np.mgrid[:40, :40]
    free[(xs - 20) ** 2 + (ys - 20) ** 2 <= 36] = False  # a disc of radius 6: free from radius 7 out
    for tolerance, most in ((0.7, 12), (1.0, 10), (2.0, 6)):
        ring = corner_waypoints(free, tolerance=tolerance)
        assert 4 <= len(ring) <= most, tolerance
        ring = ring[np.argsort(np.arctan2(ring[:, 1] - 20, ring[:, 0] - 20))]
        assert all(walk_clear(free, p, p) for p in ring)
        assert all(walk_clear(free, a, b) for a, b in zip(ring, np.roll(ring, -1, axis=0))), tolerance
        assert (np.hypot(ring[:, 0] - 20, ring[:, 1] - 20) <= 7 + 1.5 * tolerance + 0.5).all(), tolerance
    spaced = corner_waypoints(free, spacing=3)
    spaced = spaced[np.argsort(np.arctan2(spaced[:, 1] - 20, spaced[:, 0] - 20))]
    assert not all(walk_clear(free, a, b) for a, b in zip(spaced, np.roll(spaced, -1, axis=0)))  # the why


def test_every_free_pixel_sees_a_waypoint_once_blind_spots_are_covered():
    from discmahn.waypoints import cover_blind_spots

    free = np.ones((22, 22), bool)
    free[:15, 11] = False  # a wall hanging from the top: the far side's top is out of sight of (3, 3)
    free[18, 4:20] = False  # and a low shelf with nooks under it
    nodes = cover_blind_spots(np.array([[3.0, 3.0]]), free)
    assert len(nodes) > 1 and all(free[int(y), int(x)] for x, y in nodes)
    for y, x in np.argwhere(free):
        assert any(walk_clear(free, (x, y), tuple(p)) for p in nodes), (x, y)


def test_trimmed_waypoints_keep_every_pixel_in_sight_and_one_piece_per_area():
    """trim_waypoints on a crowded graph (a waypoint every 3 px) of two rooms joined by a door, with
    a pillar, a shelf and a closed-off closet: most of the crowd goes, and still every free pixel
    sees a kept waypoint, every area is one piece, and the closet keeps its lone waypoint."""
    from discmahn.waypoints import add_sight_edges, cover_with_witnesses, join_pieces, trim_waypoints

    free = np.ones((40, 64), bool)
    free[:, 30:32] = False
    free[18:22, 30:32] = True  # the door
    free[8:14, 10:16] = False  # a pillar
    free[30, 36:60] = False  # a low shelf with nooks under it
    free[:12, 52:54] = free[12:14, 52:] = False  # the closet, top right
    free[:12, 54:] = True
    ys, xs = np.nonzero(free[::3, ::3])
    nodes = np.stack([xs * 3, ys * 3], axis=1).astype(float)
    nodes, witness = cover_with_witnesses(nodes, free)
    nodes, edges = join_pieces(nodes, add_sight_edges(nodes, np.zeros((0, 2), int), free, 8), free)
    closet = [i for i, (x, y) in enumerate(nodes) if x >= 54 and y < 12]
    removable = np.ones(len(nodes), bool)
    kept = trim_waypoints(nodes, edges, free, witness, removable, len(nodes))
    assert kept.sum() < 0.4 * len(nodes) and kept[closet].sum() >= 1
    local, index = nodes[kept], np.cumsum(kept) - 1
    graph = nx.Graph()
    graph.add_nodes_from(range(len(local)))
    graph.add_edges_from(map(tuple, index[edges[kept[edges].all(axis=1)]].tolist()))
    labels = areas(free)
    for comp in nx.connected_components(graph):
        assert len({labels[int(round(local[i, 1])), int(round(local[i, 0]))] for i in comp}) == 1
    assert nx.number_connected_components(graph) == len(set(labels[free].tolist()) - {0})
    for y, x in np.argwhere(free):
        nearest = local[np.argsort(np.hypot(local[:, 0] - x, local[:, 1] - y))]
        assert any(walk_clear(free, (x, y), tuple(p)) for p in nearest), (x, y)


def test_routes_through_two_cell_maze_corridors_stay_near_the_optimum(shared_dir):
    """maze-128-128-2's corridors at 4 px per cell, where routes along the GNG's own edges ran 9 %
    over the exact 8-connected optimum: sight edges and corner waypoints bring them under 5 %."""
    from discmahn.bench.scenarios import evaluate, map_cameras, random_queries

    free = occupancy.load_movingai(shared_dir / "movingai" / "maze-128-128-2.map", 4)[:200, :200]
    means = {}
    for name, opts in (("plain", MappingOptions(epochs=6, sight_k=0, corner_waypoints=False)),
                       ("full", MappingOptions(epochs=6))):
        safe, graphs = map_cameras(free, (1, 1), None, 20, opts, progress=False)
        doc = evaluate(Planners.from_cameras(graphs), safe, random_queries(safe, 15, 1), names=("flat",))
        assert doc["planners"]["flat"]["solved"] == 1.0
        means[name] = doc["planners"]["flat"]["mean_ratio"]
    assert means["full"] <= 1.05 < means["plain"], means
