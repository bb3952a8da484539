"""`bench scenarios` on a shared Moving AI map, the scenario reader, and `plan` end to end."""
from __future__ import annotations

import argparse
import json

import cv2
import pytest

from discmahn.bench import scenarios
from discmahn.errors import InputError, PlanningError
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
            # any-angle paths can beat the octile optimum by at most 1 - 1/1.0824
            assert 0.92 <= f["mean_ratio_shortcut"] <= f["mean_ratio"]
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
