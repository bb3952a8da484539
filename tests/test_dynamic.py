"""bench dynamic on a small 2x2 hall (the built-in run takes minutes), and the simulate command's
bad input: every figure the issue asks for is there, the updated graphs are valid, and paths on
them are within 2 % of a full rebuild's."""
from __future__ import annotations

import pytest

from discmahn.bench.dynamic import run_bench
from discmahn.cli import main
from discmahn.config import LiveOptions, MappingOptions
from discmahn.envgen import warehouse
from discmahn.layout import builtin_layout
from discmahn.world import Event

EVENTS = [("view middle", [Event("pallet", 0.0, rect=(60, 95, 30, 20))]),
          ("four cameras meet", [Event("pallet", 0.0, rect=(295, 205, 30, 30))]),
          ("undone a frame later", [Event("pallet", 0.0, until=0.1, rect=(500, 330, 30, 30))])]


def test_bench_dynamic_small_hall():
    hall = warehouse(2, 2, (320, 240), 20, seed=0)
    result = run_bench(hall, builtin_layout(2, 2, (320, 240), 20), EVENTS, MappingOptions(epochs=4),
                       LiveOptions(persist_s=0.0), pairs=20, seed=0)
    rows = result["events"]
    assert [r["kind"] for r in rows] == ["view middle", "four cameras meet", "undone a frame later",
                                         "undone a frame later (undone)"]
    for r in rows:
        assert {"kind", "area_px", "total_ms", "rebuild_ms", "valid", "path_ratio", "detection_ms",
                "segmentation_ms", "repair_ms", "transition_ms", "waypoints_changed", "cpu_ms", "rebuild_cpu_ms",
                "replan_ms", "robot_ms"} <= set(r)
        assert r["valid"] and r["paths_missing"] == 0 and abs(r["path_ratio"] - 1) <= 0.02, r
        assert r["total_ms"] >= r["repair_ms"] > 0 and r["rebuild_ms"] > 0 and r["area_px"] > 0
        assert r["cpu_ms"] > 0 and r["robot_ms"] == pytest.approx(r["total_ms"] + r["replan_ms"], abs=0.01)
    assert rows[1]["cameras"] == [0, 1, 2, 3] and rows[1]["transitions_changed"]
    s = result["summary"]
    assert {"p50_ms", "p95_ms", "rebuild_p50_ms"} <= set(s) and s["all_valid"]
    assert s["dominant"] in s["mean_ms"]


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_simulate_bad_input(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[event]]\nkind = 'pallet'\nat = 1\nrect = [0, 0, 4000, 4]\n")
    out = ["--out", str(tmp_path / "out")]
    assert "event 1 (pallet): field 'rect'" in _error(capsys, ["simulate", "--builtin", "--events", str(bad)] + out)
    assert "no such events file" in _error(capsys, ["simulate", "--builtin", "--events", str(tmp_path / "x")] + out)
    assert "no such video file" in _error(capsys, ["simulate", "--builtin", "--frames", str(tmp_path / "x.mp4")] + out)
    assert "persist_s must be" in _error(capsys, ["simulate", "--builtin", "--events", str(bad), "--persist", "-1"] + out)
    assert "fps must be" in _error(capsys, ["simulate", "--builtin", "--events", str(bad), "--fps", "0"] + out)
    assert "stall_s must be" in _error(capsys, ["simulate", "--builtin", "--events", str(bad), "--stall", "0"] + out)
    (tmp_path / "file").write_text("")
    assert "is not a folder" in _error(capsys, ["simulate", "--builtin", "--events", str(bad), "--out",
                                                str(tmp_path / "file")])


@pytest.mark.slow
def test_simulate_writes_video_still_and_log(tmp_path, capsys):
    import json

    import cv2
    import numpy as np

    from discmahn.paths import REPO_ROOT
    from discmahn.world import World

    out = tmp_path / "sim"
    events = REPO_ROOT / "examples" / "events-aisle-blocked.toml"
    assert main(["simulate", "--builtin", "--events", str(events), "--seconds", "1.2", "--persist", "0.2",
                 "--epochs", "2", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "log.json").read_text())
    assert doc["summary"]["frames"] == 13 and doc["fps"] == 10.0
    statics = [u for u in doc["updates"] if u["kind"] == "static"]
    assert any(u["camera"] == 4 and u["rect"][0] <= 1010 <= u["rect"][0] + u["rect"][2] for u in statics)
    assert doc["summary"]["versions"]["4"] >= 1
    video = cv2.VideoCapture(str(out / "simulation.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 13 and video.read()[1].shape == (700, 940, 3)
    video.release()
    assert cv2.imread(str(out / "frame.png")).shape == (1400, 1880, 3)
    # the same hall from a folder of images: one of the wrong size is a warning, the run goes on
    folder = tmp_path / "frames"
    folder.mkdir()
    world = World(warehouse(seed=0), [], seed=0)
    hall = world.render((0, 0, 1880, 1400), 0.0, 0)
    for k in range(3):
        cv2.imwrite(str(folder / f"{k:03d}.png"), hall if k != 1 else hall[:100])
    capsys.readouterr()
    assert main(["simulate", "--builtin", "--frames", str(folder), "--epochs", "2", "--out", str(tmp_path / "f"),
                 "--quiet", "--video", "gif"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("discmahn-soc: warning: frame 1 (001.png) is 1880x100 px")
    assert json.loads((tmp_path / "f" / "log.json").read_text())["summary"]["static_updates"] == 0
    assert (tmp_path / "f" / "simulation.gif").stat().st_size > 0 and not (tmp_path / "f" / "simulation.mp4").exists()
    assert np.array_equal(cv2.imread(str(folder / "000.png")), hall)
