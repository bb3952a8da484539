"""`bench scenarios` on a shared Moving AI map, the scenario reader, and `plan` end to end."""
from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import pytest

from discmahn.bench import scenarios
from discmahn.clearance import corridor_clearance, corridor_half_widths
from discmahn.errors import InputError, PlanningError
from discmahn.lineofsight import inflate_obstacles
from discmahn.planning import command


def run(module, name: str, argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    module.register(parser.add_subparsers())
    args = parser.parse_args([name, *argv])
    return args.func(args)


def test_scenario_rows_are_read_in_cells(shared_dir):
    rows = scenarios.load_scenarios(shared_dir / "movingai" / "maze-32-32-4-random-1.scen", (32, 32))
    assert len(rows) == 395
    assert rows[0] == scenarios.Scenario((28, 13), (27, 15), 2.41421356)
    assert scenarios.cell_centre((28, 13), 8) == (227.5, 107.5)
    assert len(scenarios.spread(rows, 10)) == 10 and scenarios.spread(rows, 10)[-1] == rows[-1]


def test_bad_scenario_files_are_input_errors(tmp_path, shared_dir):
    bad = tmp_path / "bad.scen"
    bad.write_text("version 1\n0\tm.map\t32\t32\t1\t1\n")
    with pytest.raises(InputError, match="bad.scen:2: malformed"):
        scenarios.load_scenarios(bad)
    with pytest.raises(InputError, match="is for a 32x32 map"):
        scenarios.load_scenarios(shared_dir / "movingai" / "maze-32-32-4-random-1.scen", (64, 64))
    with pytest.raises(InputError, match="not a Moving AI scenario"):
        scenarios.load_scenarios(shared_dir / "movingai" / "maze-32-32-4.map")


def test_scenario_bench_json(capsys, shared_dir):
    d = shared_dir / "movingai"
    assert run(scenarios, "scenarios", ["--movingai", str(d / "maze-32-32-4.map"), "--scen",
                                        str(d / "maze-32-32-4-random-1.scen"), "--cell-px", "8", "--grid", "2x2",
                                        "--limit", "25", "--epochs", "5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenarios"] == 25 and set(doc["planners"]) == {"greedy", "dastar", "cached", "flat"}
    flat, cached, dastar = (doc["planners"][n] for n in ("flat", "cached", "dastar"))
    assert flat["solved"] > 0.5
    assert cached["solved"] == flat["solved"] and cached["mean_ratio"] == pytest.approx(flat["mean_ratio"])
    assert dastar["solved"] == flat["solved"]
    for f in doc["planners"].values():
        if f["solved"]:
            # The scenario's optimum runs through cell centres (8-connected, no corner cutting); a path
            # on the pixels may turn right at a wall's corner, which beats it by more than the
            # 8-connected/any-angle factor of 1.0824 (0.91 here at 8 px per cell): only the order and
            # a loose floor are checked, the paths' validity by the segment walks of test_graph_shapes.
            assert 0.85 <= f["mean_ratio_shortcut"] <= f["mean_ratio"]
            assert f["max_ratio"] >= f["mean_ratio"]


@pytest.fixture(scope="module")
def mapped(tmp_path_factory, shared_dir):
    from discmahn.cli import main

    out = tmp_path_factory.mktemp("map")
    assert main(["map", "--movingai", str(shared_dir / "movingai" / "room-64-64-8.map"), "--cell-px", "4",
                 "--grid", "2x2", "--epochs", "4", "--out", str(out), "--quiet"]) == 0
    return out


def test_plan_draws_the_path_on_the_map(mapped, capsys):
    png = mapped / "p.png"
    assert run(command, "plan", ["--graph", str(mapped), "--start", "6,6", "--goal", "250,250",
                                 "--out", str(png), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["length_shortcut"] <= doc["length"] <= doc["cost"] + 1e-9
    assert doc["waypoints"][0] == [6.0, 6.0] and doc["waypoints"][-1] == [250.0, 250.0]
    image = cv2.imread(str(png))
    assert image is not None and image.shape[0] > 100


def test_plan_rejects_bad_points(mapped, capsys):
    with pytest.raises(PlanningError, match="outside the 256x256 map"):
        run(command, "plan", ["--graph", str(mapped), "--start", "6,6", "--goal", "900,5"])
    with pytest.raises(SystemExit):
        run(command, "plan", ["--graph", str(mapped), "--start", "six", "--goal", "5,5"])
    assert "expected X,Y" in capsys.readouterr().err


def test_plan_draws_only_when_asked_and_times_the_query_apart(mapped, capsys):
    before = sorted(p.name for p in mapped.iterdir())
    assert run(command, "plan", ["--graph", str(mapped), "--start", "6,6", "--goal", "250,250"]) == 0
    line = capsys.readouterr().out
    assert "planned in" in line and "ms (loading" in line and "wrote" not in line
    assert sorted(p.name for p in mapped.iterdir()) == before  # no PNG
    assert run(command, "plan", ["--graph", str(mapped), "--start", "6,6", "--goal", "250,250", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["png"] is None and 0 < doc["plan_s"] and 0 < doc["load_s"]


def test_graph_bench_json(capsys, shared_dir):
    from discmahn.bench import graphs

    yaml = shared_dir / "rosmaps" / "nav2_turtlebot3_world" / "turtlebot3_world.yaml"
    assert run(graphs, "graphs", ["--movingai", "--ros-map", str(yaml), "--pairs", "6", "--epochs", "3",
                                  "--nodes", "900", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (row,) = doc["maps"]
    assert doc["nodes"] == 900 and row["corner_tolerance"] == graphs.NODES_TOLERANCE and row["max_waypoints_per_camera"] == 100
    assert 0 <= row["choose_s"] < row["build_s"] <= row["build_choose_s"]
    assert row["map"] == "turtlebot3_world" and row["pairs"] == 6 and 0 < row["nodes"] <= 900 and row["edges"] > 0
    assert row["max_pieces_per_area"] == 1 and row["solved_dastar"] == row["solved_cached"] == 1.0
    assert 0.92 <= row["mean_ratio_shortcut"] <= row["mean_ratio"] <= row["p95_ratio"]
    assert row["build_s"] > row["gng_s"] > 0


def _widest_way_brute(free, start, goal):
    """The largest d with start and goal 4-joined through pixels at least d from every obstacle
    centre, by trying every distance that occurs (brute-force distances, plain flood fill)."""
    obstacles = np.argwhere(~free)
    ys, xs = np.mgrid[: free.shape[0], : free.shape[1]]
    dist = np.sqrt(((ys[..., None] - obstacles[:, 0]) ** 2 + (xs[..., None] - obstacles[:, 1]) ** 2).min(axis=-1))
    best = 0.0
    for d in np.unique(dist[free]):
        reach, todo = {start[::-1]}, [start[::-1]]
        if dist[start[::-1]] < d:
            continue
        while todo:
            y, x = todo.pop()
            for q in ((y + 1, x), (y - 1, x), (y, x + 1), (y, x - 1)):
                if 0 <= q[0] < free.shape[0] and 0 <= q[1] < free.shape[1] and q not in reach and dist[q] >= d:
                    reach.add(q)
                    todo.append(q)
        if goal[::-1] in reach:
            best = max(best, float(d))
    return best


def test_corridor_widths_are_the_widest_ways_narrowest_points():
    free = np.zeros((22, 40), bool)
    free[1:10, 1:39] = True  # a 9-pixel hall
    free[10:14, 6:10] = True  # a 4-pixel corridor down to a second hall ...
    free[10:12, 30:32] = True  # ... and a 2-pixel one beside it
    free[14:21, 1:39] = True
    free[3:6, 15:18] = False  # a pillar in the first hall
    pairs = [((3, 5), (35, 5)), ((3, 5), (35, 17)), ((20, 18), (33, 3)), ((5, 5), (5, 5))]
    got = corridor_half_widths(free, pairs)
    assert got.tolist() == pytest.approx([_widest_way_brute(free, s, g) for s, g in pairs])
    assert got[1] == 2.0  # through the 4-pixel corridor: 2 px from its walls' centres
    assert corridor_clearance(free, pairs) == 1.5
    safe = inflate_obstacles(free, 1.5)
    labels = cv2.connectedComponents(safe.astype(np.uint8), connectivity=4)[1]
    assert labels[5, 3] == labels[17, 35] != 0  # the robot still fits through
    assert cv2.connectedComponents(inflate_obstacles(free, 2.0).astype(np.uint8), connectivity=4)[1][17, 35] != \
        cv2.connectedComponents(inflate_obstacles(free, 2.0).astype(np.uint8), connectivity=4)[1][5, 3]


def test_scenarios_at_the_corridor_clearance_all_keep_their_path(capsys, shared_dir):
    d = shared_dir / "movingai"
    argv = ["--movingai", str(d / "maze-32-32-4.map"), "--scen", str(d / "maze-32-32-4-random-1.scen"),
            "--cell-px", "2", "--grid", "1x1", "--limit", "10", "--epochs", "2", "--json"]
    assert run(scenarios, "scenarios", [*argv, "--clearance", "corridor"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["clearance"] == 0.5 and doc["feasible"] == doc["scenarios"] == 10
    assert doc["planners"]["dastar"]["solved"] == 1.0
    with pytest.raises(InputError, match="--clearance corridor measures the corridors of a --scen file"):
        run(scenarios, "scenarios", ["--ros-map", str(shared_dir / "rosmaps" / "nav2_depot" / "depot.yaml"),
                                     "--clearance", "corridor"])
