"""The world simulator and the frame sources: events read and checked, frames rendered and read back."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.frames import file_frames, simulated_frames
from discmahn.layout import builtin_layout
from discmahn.world import Event, World, load_events, parse_event

SIZE = (620, 240)  # a 1x2 grid of 320x240 views with 20 px overlap


@pytest.fixture(scope="module")
def hall() -> np.ndarray:
    return warehouse(1, 2, (320, 240), 20, seed=0)


@pytest.fixture(scope="module")
def layout():
    return builtin_layout(1, 2, (320, 240), 20)


def test_shipped_examples_parse():
    from discmahn.paths import REPO_ROOT

    for name in ("events-aisle-blocked.toml", "events-warehouse-day.toml"):
        events = load_events(REPO_ROOT / "examples" / name, (1880, 1400))
        assert len(events) >= 3 and {e.kind for e in events} & {"person", "forklift"}


@pytest.mark.parametrize("table, message", [
    ({"kind": "crate", "at": 1}, "field 'kind'"),
    ({"kind": "pallet", "at": 1}, "missing field 'rect'"),
    ({"kind": "pallet", "at": -1, "rect": [0, 0, 4, 4]}, "field 'at' must be >= 0"),
    ({"kind": "pallet", "at": "soon", "rect": [0, 0, 4, 4]}, "field 'at' must be a number"),
    ({"kind": "pallet", "at": 1, "rect": [600, 0, 40, 4]}, "field 'rect'"),
    ({"kind": "pallet", "at": 1, "rect": [0, 0, 4]}, "field 'rect' must be a list of 4 integers"),
    ({"kind": "pallet", "at": 2, "until": 1, "rect": [0, 0, 4, 4]}, "field 'until' must be later"),
    ({"kind": "pallet", "at": 1, "rect": [0, 0, 4, 4], "colour": 3}, "unknown field 'colour'"),
    ({"kind": "move", "at": 1, "rect": [0, 0, 4, 4], "to": [700, 0]}, "field 'to'"),
    ({"kind": "person", "at": 1, "path": [[0, 0]], "speed": 3}, "field 'path'"),
    ({"kind": "person", "at": 1, "path": [[0, 0], [5, 5]], "speed": 0}, "field 'speed' must be > 0"),
    ({"kind": "pallet", "at": 1, "rect": [0, 0, 4, 4], "size": [3, 3]}, "field 'size' is only"),
])
def test_bad_event_fields_name_the_field(table, message):
    with pytest.raises(InputError, match=message):
        parse_event(table, SIZE, "e")


def test_bad_events_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[event]]\nkind = 'pallet'\nat = 1\n")
    with pytest.raises(InputError, match=r"bad.toml: event 1 \(pallet\): missing field 'rect'"):
        load_events(bad, SIZE)
    bad.write_text("[event\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_events(bad, SIZE)
    with pytest.raises(InputError, match="no such events file"):
        load_events(tmp_path / "none.toml", SIZE)


def test_events_change_the_truth_at_their_times(hall):
    events = [Event("pallet", 1.0, 3.0, rect=(100, 100, 20, 20)), Event("remove", 2.0, rect=(0, 0, 620, 8)),
              Event("person", 0.0, path=((50.0, 50.0), (250.0, 50.0)), speed=100.0)]
    world = World(hall, events, seed=1)
    assert np.array_equal(world.static_free(0.5), hall)
    assert not world.static_free(1.0)[100:120, 100:120].any()
    assert world.static_free(2.5)[:8].all() and np.array_equal(world.static_free(3.0)[100:120, 100:120],
                                                               hall[100:120, 100:120])
    assert events[2].body(1.0) == (142, 42, 16, 16) and events[2].body(2.5) is None
    assert not world.truth(1.0)[50, 150] and world.static_free(1.0)[50, 150] == hall[50, 150]


def test_move_carries_the_object_and_its_colours(hall):
    ys, xs = np.nonzero(~hall[20:220, 20:600])
    x, y = int(xs[0]) + 20, int(ys[0]) + 20  # the top-left of some shelf
    world = World(hall, [Event("move", 1.0, rect=(x, y, 24, 12), to=(x, y + 60))], seed=2)
    before, after = world.static_free(0.0), world.static_free(1.0)
    moved = ~before[y : y + 12, x : x + 24]
    assert np.array_equal(~after[y + 60 : y + 72, x : x + 24] & moved, moved)
    a = world.render((0, 0, 620, 240), 0.0, 0).astype(float)[y : y + 12, x : x + 24]
    b = world.render((0, 0, 620, 240), 1.0, 1).astype(float)[y + 60 : y + 72, x : x + 24]
    assert np.abs(a - b)[moved].mean() < 25  # same object, lit a little differently


def test_frames_differ_only_by_noise_where_nothing_happens(hall, layout):
    world = World(hall, [Event("pallet", 0.25, rect=(100, 100, 20, 20))], seed=3)
    frames = list(simulated_frames(world, layout, fps=4, seconds=0.5))
    assert [f.index for f in frames] == [0, 1, 2] and frames[1].t == 0.25
    a, b = frames[0].views[0].astype(float), frames[1].views[0].astype(float)
    inside = np.zeros(hall.shape, bool)[:, :320]
    inside[100:120, 100:120] = True
    assert (a - b)[~inside].std() == pytest.approx(3 * np.sqrt(2), rel=0.2)
    assert np.abs(a - b)[inside].mean() > 30
    assert not np.array_equal(frames[0].views[0][:, 300:], frames[0].views[1][:, :20])  # own noise per camera


def test_folder_and_video_sources(tmp_path, hall, layout):
    world = World(hall, [], seed=4)
    folder = tmp_path / "frames"
    folder.mkdir()
    image = world.render((0, 0, 620, 240), 0.0, 0)
    for name in ("b.png", "a.png"):
        cv2.imwrite(str(folder / name), image)
    cv2.imwrite(str(folder / "c.png"), image[:100])
    (folder / "d.png").write_text("not an image")
    got = list(file_frames(folder, layout, fps=10))
    assert [f.problem is None for f in got] == [True, True, False, False]
    assert "c.png" in got[2].problem and "620x240" in got[2].problem and "cannot be read" in got[3].problem
    assert np.array_equal(got[0].views[1], image[:, 300:])
    video = tmp_path / "hall.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (620, 240))
    for _ in range(3):
        writer.write(image)
    writer.release()
    frames = list(file_frames(video, layout, fps=10))
    assert len(frames) == 3 and frames[1].t == pytest.approx(0.2) and frames[0].views[0].shape == (240, 320, 3)
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\0" * 100)
    with pytest.raises(InputError, match="cannot read it as a video"):
        file_frames(junk, layout, fps=10)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no image files"):
        file_frames(tmp_path / "empty", layout, fps=10)
