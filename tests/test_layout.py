"""Camera layouts: grids, TOML files, neighbours and their errors."""
from __future__ import annotations

import pytest

from discmahn.errors import InputError
from discmahn.layout import builtin_layout, dump_layout, grid_layout, load_layout


def test_builtin_is_the_papers_grid():
    lay = builtin_layout()
    assert lay.map_size == (1880, 1400)
    assert [c.rect for c in lay.cameras[:3]] == [(0, 0, 640, 480), (620, 0, 640, 480), (1240, 0, 640, 480)]
    assert lay.camera(4).neighbours == (1, 3, 5, 7)
    assert lay.camera(0).neighbours == (1, 3)
    assert lay.overlap(0, 1) == (620, 0, 20, 480)
    assert lay.overlap(0, 4) is not None and 4 not in lay.camera(0).neighbours  # corners are not neighbours


def test_grid_sized_to_cover_a_map():
    lay = grid_layout((1000, 500), 2, 3)
    xs = sorted({c.rect[0] for c in lay.cameras})
    w = lay.cameras[0].rect[2]
    assert xs[0] == 0 and xs[-1] + w == 1000
    assert all(b - a <= w - 20 for a, b in zip(xs, xs[1:]))  # overlaps of at least 20 px


def test_toml_round_trip_and_irregular_views(tmp_path):
    text = """
site = "lab"
[map]
width = 300
height = 200
[[camera]]
id = 0
rect = [0, 0, 170, 200]
[[camera]]
id = 1
rect = [150, 0, 150, 120]
[[camera]]
id = 2
rect = [150, 100, 150, 100]
"""
    path = tmp_path / "lay.toml"
    path.write_text(text)
    lay = load_layout(path)
    assert lay.site == "lab"
    assert lay.camera(0).neighbours == (1, 2) and lay.camera(1).neighbours == (0, 2)
    again = tmp_path / "again.toml"
    again.write_text(dump_layout(lay))
    assert load_layout(again) == lay


@pytest.mark.parametrize("body, message", [
    ("[map]\nwidth = 10\n", "width/height"),
    ("[map]\nwidth = 100\nheight = 100\n[[camera]]\nid = 0\nrect = [0, 0, 120, 50]\n", "leaves"),
    ("[map]\nwidth = 100\nheight = 100\n[[camera]]\nid = 0\nrect = [0, 0, 60, 100]\nneighbours = [1]\n"
     "[[camera]]\nid = 1\nrect = [50, 0, 50, 100]\nneighbours = []\n", "not the other way"),
    ("not toml = = =", "TOML"),
])
def test_bad_layout_files(tmp_path, body, message):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(InputError, match=message):
        load_layout(path)


def test_bad_grids(tmp_path):
    with pytest.raises(InputError, match="no such layout"):
        load_layout(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="overlap"):
        grid_layout((1000, 1000), 2, 2, (100, 100), 120)
    with pytest.raises(InputError, match="covers"):
        grid_layout((1000, 1000), 2, 2, (300, 300), 20)
    with pytest.raises(InputError, match="map is"):
        builtin_layout().check_map(640, 480)


_TWO = ('[map]\nwidth = 100\nheight = 100\n[[camera]]\nid = 0\nrect = [0, 0, 60, 100]\n'
        '[[camera]]\nid = 1\nrect = [50, 0, 50, 100]\n')


@pytest.mark.parametrize("body, message", [
    (_TWO.replace("id = 1", "id = 0"), "camera id 0 appears twice"),
    (_TWO + "", None),
    (_TWO.replace("rect = [0, 0, 60, 100]", "rect = [0, 0, 60, 100]\nneighbours = [0, 1]"), "lists itself"),
    (_TWO.replace("id = 1", 'id = "1"'), "id must be an integer"),
    (_TWO.replace("id = 1", "id = true"), "id must be an integer"),
    (_TWO.replace("width = 100", 'width = "100"'), "width must be an integer"),
    (_TWO.replace("width = 100", "width = 100.0"), "width must be an integer"),
    (_TWO.replace("[0, 0, 60, 100]", '[0, 0, "60", 100]'), "rect must be a list of integers"),
    (_TWO.replace("[0, 0, 60, 100]", "[0, 0, true, 100]"), "rect must be a list of integers"),
    (_TWO.replace("rect = [50, 0, 50, 100]", 'rect = [50, 0, 50, 100]\nneighbours = "0"'), "neighbours must be a list"),
    (_TWO.replace("rect = [50, 0, 50, 100]", "rect = [50, 0, 50, 100]\nendpoint = 7447"), "endpoint must be a string"),
    ('site = "a*"\n' + _TWO, "site must be"),
    ('site = "a/b"\n' + _TWO, "site must be"),
    ('site = "$x"\n' + _TWO, "site must be"),
    ("site = 3\n" + _TWO, "site must be"),
    ("map = 3\n[[camera]]\nid = 0\nrect = [0, 0, 1, 1]\n", "layout needs"),
])
def test_every_layout_field_is_type_checked(tmp_path, body, message):
    path = tmp_path / "lay.toml"
    path.write_text(body)
    if message is None:
        assert [c.neighbours for c in load_layout(path).cameras] == [(1,), (0,)]
        return
    with pytest.raises(InputError, match=message):
        load_layout(path)
