"""Bad input on the command line: one line `discmahn-soc: error: ...`, exit 2, no traceback, no
large allocation, and a failed run leaves the previous results whole."""
from __future__ import annotations

import json
import resource

import numpy as np
import pytest

from discmahn.cli import main
from discmahn.graphfile import read_graphs, read_raw_occupancy


def _error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        code = main(argv)
        raise SystemExit(code)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert err.startswith("discmahn-soc: error: ") and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("option, message", [
    (["--clearance", "nan"], "finite"),
    (["--clearance", "inf"], "finite"),
    (["--gng-scale", "nan"], "finite"),
    (["--seed", "-1"], "seed must be an integer >= 0"),
    (["--epochs", "x"], "invalid int"),
])
def test_bad_numbers_fail_before_any_work(tmp_path, capsys, option, message):
    assert message in _error(capsys, ["map", "--builtin", "--out", str(tmp_path / "o")] + option)


def test_sizes_are_checked_before_allocating(tmp_path, capsys, shared_dir):
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, hard))  # the old code asked for 7 to 95 GiB here
    try:
        maze = str(shared_dir / "movingai" / "maze-32-32-4.map")
        assert "larger than the limit" in _error(capsys, ["map", "--movingai", maze, "--cell-px", "10000",
                                                          "--out", str(tmp_path / "o")])
        assert "larger than the limit" in _error(capsys, ["map", "--builtin", "--view", "20000x20000",
                                                          "--out", str(tmp_path / "o")])
        assert "larger than camera" in _error(capsys, ["map", "--builtin", "--clearance", "10000",
                                                       "--out", str(tmp_path / "o")])
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_out_that_cannot_be_a_folder_fails_at_once(tmp_path, capsys):
    file = tmp_path / "a_file"
    file.write_text("keep me")
    assert "not a folder" in _error(capsys, ["map", "--builtin", "--out", str(file)])
    assert file.read_text() == "keep me"


def test_failed_run_leaves_the_previous_result_whole(tmp_path, capsys, shared_dir):
    out = tmp_path / "run"
    maze = str(shared_dir / "movingai" / "maze-32-32-4.map")
    assert main(["map", "--movingai", maze, "--cell-px", "4", "--grid", "2x2", "--epochs", "2", "--out", str(out),
                 "--quiet"]) == 0
    (out / "left_over_from_an_older_run.txt").write_text("x")
    before = (out / "graph.json").read_bytes()
    assert "overlap" in _error(capsys, ["map", "--movingai", maze, "--cell-px", "4", "--grid", "2x2", "--overlap",
                                        "500", "--out", str(out)])
    assert (out / "graph.json").read_bytes() == before
    assert main(["map", "--movingai", maze, "--cell-px", "4", "--grid", "1x1", "--epochs", "2", "--out", str(out),
                 "--quiet"]) == 0
    assert not (out / "left_over_from_an_older_run.txt").exists()  # a new run replaces the folder whole
    assert len(json.loads((out / "graph.json").read_text())["cameras"]) == 1
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_bad_graph_files(tmp_path, capsys):
    listed = tmp_path / "list"
    listed.mkdir()
    (listed / "graph.json").write_text("[1, 2, 3]")
    assert "JSON list" in _error(capsys, ["plan", "--graph", str(listed), "--start", "1,1", "--goal", "2,2"])
    (listed / "graph.json").write_text('{"version": 99, "cameras": []}')
    assert "version 99" in _error(capsys, ["plan", "--graph", str(listed), "--start", "1,1", "--goal", "2,2"])


@pytest.mark.parametrize("point", ["nan,nan", "inf,30", "1,2,3", "a,b"])
def test_bad_points(tmp_path, capsys, point):
    assert "X,Y" in _error(capsys, ["plan", "--graph", str(tmp_path), "--start", point, "--goal", "2,2"])


def test_plan_out_is_checked_before_planning(tmp_path, capsys, shared_dir):
    out = tmp_path / "run"
    maze = str(shared_dir / "movingai" / "maze-32-32-4.map")
    assert main(["map", "--movingai", maze, "--cell-px", "4", "--grid", "1x1", "--epochs", "2", "--out", str(out),
                 "--quiet"]) == 0
    assert "is a folder" in _error(capsys, ["plan", "--graph", str(out), "--start", "6,6", "--goal", "120,120",
                                            "--out", str(tmp_path)])
    _, graphs, _ = read_graphs(out)
    (sx, sy), (gx, gy) = graphs[0].waypoints[0], graphs[0].waypoints[-1]
    png = tmp_path / "path.png"
    assert main(["plan", "--graph", str(out), "--start", f"{sx},{sy}", "--goal", f"{gx},{gy}", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_a_huge_image_is_refused_before_it_is_decoded(tmp_path, capsys):
    import cv2
    import numpy as np

    big = tmp_path / "big.png"
    cv2.imwrite(str(big), np.zeros((9000, 8000), np.uint8))  # 72 Mpx, above the 67 Mpx limit
    # without the header check this image would be decoded and segmented in nine 3000x2674 views
    assert "9000 px image is larger than the limit" in _error(
        capsys, ["map", "--image", str(big), "--out", str(tmp_path / "o")])


def test_plan_says_a_start_is_inside_the_clearance_not_on_an_obstacle(tmp_path, capsys, shared_dir):
    out = tmp_path / "run"
    maze = str(shared_dir / "movingai" / "maze-32-32-4.map")
    assert main(["map", "--movingai", maze, "--cell-px", "4", "--grid", "1x1", "--epochs", "1", "--clearance", "1.5",
                 "--out", str(out), "--quiet"]) == 0
    planning, graphs, doc = read_graphs(out)
    raw = read_raw_occupancy(out, doc)
    band_y, band_x = (v[0] for v in np.nonzero(raw & ~planning))
    wall_y, wall_x = (v[0] for v in np.nonzero(~raw))
    gx, gy = graphs[0].waypoints[0]
    err = _error(capsys, ["plan", "--graph", str(out), "--start", f"{band_x},{band_y}", "--goal", f"{gx},{gy}"])
    assert f"start ({band_x}, {band_y}) is free but within the robot's 1.5 px clearance of an obstacle" in err
    err = _error(capsys, ["plan", "--graph", str(out), "--start", f"{wall_x},{wall_y}", "--goal", f"{gx},{gy}"])
    assert err.rstrip().endswith(f"start ({wall_x}, {wall_y}) is on an obstacle")


@pytest.mark.parametrize("args, message", [
    ([], "needs --to X,Y"),
    (["--to", "5,5", "--judge", "tcp/127.0.0.1:7600"], "--judge drives an AGV"),
    (["--to", "5,5", "--id", "1"], "both --id M and --follow"),
    (["--id", "1", "--follow", "9,9", "--to", "5,5"], "--to and --watch are for path queries"),
    (["--id", "1", "--follow", "9,9", "--watch"], "--to and --watch are for path queries"),
])
def test_robot_is_a_path_query_or_a_driven_agv_never_both(args, message, capsys):
    """`robot` asks for a path (--to) or drives (--id --follow); a mix is refused before any file is read."""
    assert main(["robot", "--layout", "no-such-layout.toml", "--at", "1,1", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("discmahn-soc: error:") and message in err and "\n" not in err
