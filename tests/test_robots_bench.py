"""The fleet and MAPF benches: the JSON shapes scripts rely on, outcomes judged by the truth, and
bad arguments as one-line errors."""
from __future__ import annotations

import json

import pytest

from discmahn.cli import main


def run_json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_mapf_json_small_room(shared_dir, capsys):
    room = shared_dir / "movingai" / "room-32-32-4.map"
    scen = shared_dir / "movingai" / "room-32-32-4-random-1.scen"
    doc = run_json(capsys, ["bench", "mapf", "--movingai", str(room), "--scen", str(scen), "--agents", "6",
                            "--grid", "2x2", "--json"])
    (r,) = doc["runs"]
    assert {"agents", "success", "soc_ratio", "makespan_s"} <= set(r)
    assert r["agents"] == 6 and r["success"] == 1.0
    assert r["collisions"] == 0 and r["obstacle_touches"] == 0 and r["deadlocks_detected"] == 0
    assert 0.98 <= r["soc_ratio"] < 1.6 and r["makespan_s"] > 0


@pytest.mark.slow
def test_fleet_json_shape(capsys):
    doc = run_json(capsys, ["bench", "fleet", "--robots", "2", "--seconds", "10", "--drain", "60", "--json"])
    (r,) = doc["runs"]
    assert {"robots", "tasks_done", "tasks_per_hour", "mean_task_ratio", "collisions", "deadlocks_detected",
            "unfinished", "messages_per_task", "loc_err_p95_px"} <= set(r)
    assert r["robots"] == 2 and r["collisions"] == 0 and r["unfinished"] == 0 and r["obstacle_touches"] == 0
    assert r["loc_err_p95_px"] <= 2.0


@pytest.mark.parametrize("argv, text", [
    (["bench", "fleet", "--robots", "0"], "--robots: 0 is not between 1 and 50"),
    (["bench", "fleet", "--robots", "4,x"], "comma-separated integers"),
    (["bench", "fleet", "--seconds", "-3"], "--seconds must be a number > 0"),
    (["bench", "mapf", "--movingai", "nowhere.map", "--scen", "nowhere.scen", "--cell-px", "8"], "at least 24"),
    (["bench", "mapf", "--movingai", "nowhere.map", "--scen", "nowhere.scen", "--agents", "0"], "at least 1"),
])
def test_bad_bench_arguments(capsys, argv, text):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("discmahn-soc: error:") and text in err


def test_mapf_more_agents_than_the_scenario_has(shared_dir, tmp_path, capsys):
    room = shared_dir / "movingai" / "room-32-32-4.map"
    scen = tmp_path / "two.scen"
    lines = (shared_dir / "movingai" / "room-32-32-4-random-1.scen").read_text().splitlines()[:3]
    scen.write_text("\n".join(lines) + "\n")
    assert main(["bench", "mapf", "--movingai", str(room), "--scen", str(scen), "--agents", "5", "--grid", "2x2"]) == 2
    assert "has only 2 agents" in capsys.readouterr().err
