"""The whole mapping on real maps and the built-in warehouse, its outputs and its CLI errors."""
from __future__ import annotations

import json

import cv2
import networkx as nx
import numpy as np

from discmahn import occupancy
from discmahn.cli import main
from discmahn.layout import grid_layout
from discmahn.lineofsight import segment_clear
from discmahn.config import MappingOptions
from discmahn.graphfile import read_graphs
from discmahn.mapping import build_camera_graphs
from discmahn.waypoints import point_free

MIN_COMPONENT_PX = MappingOptions().min_component_px


def _real_maps(shared_dir) -> dict[str, np.ndarray]:
    maps = {p.stem: occupancy.load_movingai(p, 8) for p in sorted((shared_dir / "movingai").glob("*.map"))}
    for yaml in sorted((shared_dir / "rosmaps").glob("*/*.yaml")):
        free = occupancy.load_ros_map(yaml).free
        ys, xs = np.nonzero(free)  # cameras only where there is floor: crop to the mapped area
        maps[yaml.parent.name] = free[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]
    return maps


def check_camera(g) -> tuple[int, int]:
    """The issue's quality rules for one camera; returns (graph, free) component counts."""
    local = g.waypoints - np.array(g.subview[:2], dtype=float)
    assert all(point_free(g.free, x, y) for x, y in local), "waypoint on an occupied pixel"
    for i, j in g.edges:
        assert segment_clear(g.free, *local[i], *local[j]), "edge crosses an occupied pixel"
    n, labels, stats, _ = cv2.connectedComponentsWithStats(g.free.astype(np.uint8), connectivity=4)
    held = {labels[int(round(y)), int(round(x))] for x, y in local}
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] >= MIN_COMPONENT_PX:
            assert k in held, f"camera {g.id}: free component of {stats[k, cv2.CC_STAT_AREA]} px has no waypoint"
    for tp in g.transition_points:
        tx, ty = tp.point[0] - g.subview[0], tp.point[1] - g.subview[1]
        assert tp.attached, f"transition point {tp.key} sees no waypoint"
        assert all(segment_clear(g.free, tx, ty, *local[i]) for i in tp.attached)
    return len(set(_roots(len(local), g.edges))), n - 1


def _roots(n: int, edges: np.ndarray) -> list[int]:
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(map(tuple, edges))
    comp = {v: k for k, c in enumerate(nx.connected_components(g)) for v in c}
    return [comp[v] for v in range(n)]


def test_quality_on_every_shared_map(shared_dir, capsys):
    report = []
    for name, free in _real_maps(shared_dir).items():
        rows, cols = (2, 2) if min(free.shape) < 300 else (3, 3)
        layout = grid_layout((free.shape[1], free.shape[0]), rows, cols)
        graphs, transitions, _ = build_camera_graphs(free, layout, MappingOptions(epochs=8))
        assert sum(len(t) for t in transitions.values()) > 0
        counts = [check_camera(g) for g in graphs]
        report.append(f"{name}: graph/free components per camera {counts}")
    with capsys.disabled():
        print("\n" + "\n".join(report))


def test_builtin_map_command_outputs(tmp_path):
    out = tmp_path / "run"
    assert main(["map", "--builtin", "--ground-truth", "--seed", "3", "--epochs", "6", "--out", str(out),
                 "--quiet"]) == 0
    doc = json.loads((out / "graph.json").read_text())
    assert doc["occupancy"] == "occupancy.png" and (out / doc["occupancy"]).exists()
    assert [c["id"] for c in doc["cameras"]] == list(range(9))
    cam4 = doc["cameras"][4]
    assert cam4["subview"] == [620, 460, 640, 480] and cam4["neighbours"] == [1, 3, 5, 7]
    assert {tp["neighbour"] for tp in cam4["transition_points"]} == {1, 3, 5, 7}
    x0, y0, w, h = cam4["subview"]
    wp = np.array(cam4["waypoints"])
    assert (wp[:, 0] >= x0 - 0.5).all() and (wp[:, 0] < x0 + w).all() and (wp[:, 1] >= y0 - 0.5).all()
    assert np.array(cam4["edges"]).max() < len(wp)
    g = nx.read_graphml(out / "camera_4.graphml")
    assert sum(1 for _, d in g.nodes(data=True) if d["kind"] == "waypoint") == len(wp)
    assert (out / "map.png").stat().st_size > 10_000
    _, graphs, _ = read_graphs(out)
    assert len(graphs) == 9 and np.allclose(graphs[4].waypoints, wp)
    for gr in graphs:
        check_camera(gr)


def test_map_is_reproducible(tmp_path):
    args = ["map", "--movingai", None, "--cell-px", "8", "--grid", "2x2", "--epochs", "3", "--quiet"]
    outs = []
    for k in range(2):
        a = list(args)
        a[2] = str(__import__("discmahn.paths", fromlist=["x"]).shared_data() / "movingai" / "maze-32-32-4.map")
        outs.append(tmp_path / str(k))
        assert main(a + ["--out", str(outs[-1])]) == 0
    assert (outs[0] / "graph.json").read_bytes() == (outs[1] / "graph.json").read_bytes()


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_cli_bad_input(tmp_path, capsys, shared_dir):
    assert "no such file" in _error(capsys, ["map", "--image", str(tmp_path / "nope.png"), "--out", str(tmp_path)])
    junk = tmp_path / "junk.png"
    junk.write_text("not an image")
    assert "cannot read" in _error(capsys, ["map", "--image", str(junk), "--out", str(tmp_path)])
    yaml = tmp_path / "m.yaml"
    yaml.write_text("image: m.pgm\nresolution: 0.05\n")
    assert "missing" in _error(capsys, ["map", "--ros-map", str(yaml), "--out", str(tmp_path)])
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.full((100, 100), 255, np.uint8))
    lay = tmp_path / "lay.toml"
    lay.write_text("[map]\nwidth = 200\nheight = 100\n[[camera]]\nid = 0\nrect = [0, 0, 200, 100]\n")
    assert "layout covers" in _error(capsys, ["map", "--image", str(small), "--layout", str(lay), "--out", str(tmp_path)])
    black = tmp_path / "black.png"
    cv2.imwrite(str(black), np.zeros((100, 200), np.uint8))
    assert "all narrower than the robot" in _error(capsys, ["map", "--image", str(black), "--grid", "1x3",
                                                            "--overlap", "10", "--out", str(tmp_path)])
    assert "overlap" in _error(capsys, ["map", "--image", str(small), "--grid", "2x2", "--view", "60x60",
                                        "--overlap", "80", "--out", str(tmp_path)])
    # bad options are refused before any source is read (the file here does not even exist)
    for option, message in ((["--epochs", "-1"], "epochs must be at least 0"),
                            (["--max-nodes", "1"], "max_nodes must be at least n_start_nodes"),
                            (["--clearance", "-2"], "clearance must be a finite number of pixels >= 0"),
                            (["--border", "0"], "border must be at least 1"),
                            (["--gng-scale", "0"], "gng_scale must be in (0, 1]")):
        assert message in _error(capsys, ["map", "--image", str(tmp_path / "nope.png"), "--out", str(tmp_path)]
                                 + option)


def test_irregular_layout_file(tmp_path, shared_dir):
    lay = tmp_path / "irregular.toml"
    lay.write_text("[map]\nwidth = 256\nheight = 256\n"
                   "[[camera]]\nid = 0\nrect = [0, 0, 150, 256]\n"
                   "[[camera]]\nid = 1\nrect = [130, 0, 126, 140]\n"
                   "[[camera]]\nid = 2\nrect = [130, 120, 126, 136]\n")
    out = tmp_path / "out"
    assert main(["map", "--movingai", str(shared_dir / "movingai" / "maze-32-32-4.map"), "--cell-px", "8",
                 "--layout", str(lay), "--epochs", "4", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "graph.json").read_text())
    pairs = {tuple(t["cameras"]) for t in doc["transitions"]}
    assert pairs == {(0, 1), (0, 2), (1, 2)}
    _, graphs, _ = read_graphs(out)
    for g in graphs:
        check_camera(g)


def test_clearance_keeps_the_robot_radius(tmp_path, shared_dir):
    out = tmp_path / "clear"
    assert main(["map", "--movingai", str(shared_dir / "movingai" / "room-64-64-8.map"), "--cell-px", "8",
                 "--grid", "2x2", "--clearance", "3", "--epochs", "4", "--out", str(out), "--quiet"]) == 0
    planning, graphs, doc = read_graphs(out)
    assert doc["clearance"] == 3.0 and doc["planning_occupancy"] == "planning.png"
    free = cv2.imread(str(out / "occupancy.png"), cv2.IMREAD_GRAYSCALE) > 127
    assert (planning <= free).all() and planning.sum() < free.sum()
    depth = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, 5)
    for g in graphs:
        for x, y in g.waypoints:
            assert depth[int(round(y)), int(round(x))] > 3.0 - 1e-6, (g.id, x, y)


def test_graph_shape_flags_reach_the_mapping_options():
    from discmahn.cli import build_parser
    from discmahn.config import MappingOptions
    from discmahn.map_command import options_of

    parse = build_parser().parse_args
    default = options_of(parse(["map", "--builtin"]))
    assert (default.sight_k, default.corner_waypoints, default.corner_spacing) == \
        (MappingOptions().sight_k, MappingOptions().corner_waypoints, MappingOptions().corner_spacing)
    opts = options_of(parse(["map", "--builtin", "--sight-k", "0", "--no-corner-waypoints", "--corner-spacing", "5",
                             "--corner-tolerance", "1.5"]))
    assert (opts.sight_k, opts.corner_waypoints, opts.corner_spacing, opts.corner_tolerance) == (0, False, 5, 1.5)
    assert default.corner_tolerance == MappingOptions().corner_tolerance == 0.0  # pixel corners unless asked
    bench = parse(["bench", "graphs", "--sight-k", "4", "--corner-spacing", "2"])
    assert (bench.sight_k, bench.corner_waypoints, bench.corner_spacing) == (4, MappingOptions().corner_waypoints, 2)


def test_training_stops_once_the_nodes_are_grown_and_settled():
    from discmahn.config import GngParams, MappingOptions
    from discmahn.mapping import training_epochs

    assert training_epochs(MappingOptions(), 12576) == 20  # the paper's 1000 nodes on 160x120: all 20 epochs
    small = MappingOptions(params=GngParams(max_nodes=30))
    assert training_epochs(small, 3000) == MappingOptions().growth_rounds * 30 * 100 // 3000 == 4
    assert training_epochs(small, 10 ** 6) == 1 and training_epochs(MappingOptions(epochs=2), 100) == 2


def test_growth_rounds_zero_trains_every_epoch(tmp_path, capsys):
    """`--growth-rounds 0` keeps the epochs asked for: a small node budget on a large view trains
    all of them (and the default ends early)."""
    from discmahn.config import GngParams, MappingOptions
    from discmahn.mapping import training_epochs

    small = MappingOptions(params=GngParams(max_nodes=30), growth_rounds=0)
    assert training_epochs(small, 10 ** 6) == small.epochs == 20
    assert main(["map", "--builtin", "--ground-truth", "--epochs", "1", "--growth-rounds", "-1", "--quiet",
                 "--out", str(tmp_path / "o")]) == 2
    assert "growth_rounds must be at least 0" in capsys.readouterr().err


def test_waypoint_budget_is_kept_in_the_build(shared_dir):
    """max_waypoints caps each camera's waypoints (the GNG gets what the corners leave, the joined
    graph trimmed back when it overflows), and the graphs still keep every promise: one piece per
    free area."""
    free = _real_maps(shared_dir)["aws_small_warehouse_005"]
    layout = grid_layout((free.shape[1], free.shape[0]), 1, 2)
    free_graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(clearance=3, corner_tolerance=1.5), "cpu",
                                            progress=False)
    graphs, _, _ = build_camera_graphs(free, layout, MappingOptions(clearance=3, corner_tolerance=1.5,
                                                                    max_waypoints=200), "cpu", progress=False)
    for g, uncapped in zip(graphs, free_graphs):
        assert len(uncapped.waypoints) > 200 >= len(g.waypoints) > 150
        pieces, areas = check_camera(g)
        assert pieces <= areas


def test_pocket_centres_keep_a_budget_the_corners_overflow(shared_dir):
    """The turtlebot3 world at clearance 6: pillars grown until only narrow gaps join the pockets
    between them. At 47 waypoints (SWAGGER's count there) corners and the join alone overflow the
    budget, so the camera puts its waypoints at the pockets' centres instead, and still keeps one
    piece per free area, every waypoint and edge clear."""
    free = _real_maps(shared_dir)["nav2_turtlebot3_world"]
    layout = grid_layout((free.shape[1], free.shape[0]), 1, 1)
    opts = MappingOptions(clearance=6, corner_tolerance=1.5)
    (uncapped,), _, _ = build_camera_graphs(free, layout, opts, "cpu", progress=False)
    (g,), _, _ = build_camera_graphs(free, layout, MappingOptions(clearance=6, corner_tolerance=1.5, max_waypoints=47),
                                     "cpu", progress=False)
    assert len(uncapped.waypoints) > 60 and 30 < len(g.waypoints) <= 47
    assert check_camera(g) == (1, 1)
