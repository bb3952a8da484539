"""Gateways, largest rectangles and transition points two neighbours agree on."""
from __future__ import annotations

import json

import numpy as np
import pytest

from discmahn import occupancy
from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.gateways import Gateway, camera_gateways, largest_rectangle, transitions_between
from discmahn.layout import builtin_layout, grid_layout
from discmahn.config import MappingOptions
from discmahn.mapping import exchange_gateways
from discmahn.sources import crop, views_from_image, views_from_map
from discmahn.render import render_camera_image


def _brute_largest(mask: np.ndarray) -> int:
    h, w = mask.shape
    best = 0
    for y0 in range(h):
        for x0 in range(w):
            for y1 in range(y0, h):
                for x1 in range(x0, w):
                    if mask[y0 : y1 + 1, x0 : x1 + 1].all():
                        best = max(best, (y1 - y0 + 1) * (x1 - x0 + 1))
    return best


def test_largest_rectangle_is_largest():
    rng = np.random.default_rng(5)
    for _ in range(150):
        mask = rng.random((rng.integers(1, 8), rng.integers(1, 8))) > 0.3
        x, y, w, h = largest_rectangle(mask)
        assert w * h == _brute_largest(mask)
        if w * h:
            assert mask[y : y + h, x : x + w].all()


def _message(gws: list[Gateway]) -> list[Gateway]:
    """What crosses the wire between two cameras: the rectangles as JSON, and back."""
    wire = json.dumps([{"side": g.side, "rect": g.rect, "pixels": g.pixels} for g in gws])
    return [Gateway(d["side"], tuple(d["rect"]), d["pixels"]) for d in json.loads(wire)]


def _agree_on_every_pair(views: dict, layout) -> int:
    """Each camera computes the transitions from its own view and its neighbour's message."""
    gws = exchange_gateways(views, layout, MappingOptions())
    count = 0
    for cam in layout.cameras:
        for nb in cam.neighbours:
            overlap = layout.overlap(cam.id, nb)
            mine = transitions_between(cam.id, gws[cam.id][nb], nb, _message(gws[nb][cam.id]), overlap)
            theirs = transitions_between(nb, gws[nb][cam.id], cam.id, _message(gws[cam.id][nb]), overlap)
            assert [(t.key, t.point) for t in mine] == [(t.key, t.point) for t in theirs]
            for t in mine:  # a transition region is free in both cameras' own views
                for c in (cam.id, nb):
                    x0, y0 = layout.camera(c).rect[:2]
                    x, y, w, h = t.region
                    assert views[c][y - y0 : y - y0 + h, x - x0 : x - x0 + w].all()
            count += len(mine)
    return count


def test_builtin_pairs_agree():
    layout = builtin_layout()
    free = warehouse(seed=0)
    assert _agree_on_every_pair(views_from_map(free, layout), layout) >= 2 * 12  # every pair has one
    for cam in layout.cameras:
        gws = camera_gateways(crop(free, cam.rect), layout, cam.id, 20)
        assert all(len(g) > 0 for g in gws.values())


def test_pairs_agree_when_each_camera_segments_its_own_image():
    layout = builtin_layout()
    truth = warehouse(seed=1)
    views = views_from_image(render_camera_image(truth, seed=1), layout)
    assert _agree_on_every_pair(views, layout) > 0


@pytest.mark.parametrize("name, cell_px", [("warehouse-10-20-10-2-1", 8), ("room-64-64-8", 8), ("den312d", 8)])
def test_real_movingai_pairs_agree(shared_dir, name, cell_px):
    free = occupancy.load_movingai(shared_dir / "movingai" / f"{name}.map", cell_px)
    layout = grid_layout((free.shape[1], free.shape[0]), 3, 3)
    assert _agree_on_every_pair(views_from_map(free, layout), layout) > 0


@pytest.mark.parametrize("folder", ["nav2_depot", "aws_small_warehouse_005"])
def test_real_ros_pairs_agree(shared_dir, folder):
    yaml = next((shared_dir / "rosmaps" / folder).glob("*.yaml"))
    free = occupancy.load_ros_map(yaml).free
    layout = grid_layout((free.shape[1], free.shape[0]), 2, 3)
    assert _agree_on_every_pair(views_from_map(free, layout), layout) > 0


def test_border_narrower_than_overlap_is_refused():
    layout = builtin_layout()
    with pytest.raises(InputError, match="narrower"):
        camera_gateways(np.ones((480, 640), bool), layout, 0, 10)
