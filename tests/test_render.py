"""Synthetic camera images: what they look like, and the image path recovering the map from them."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from discmahn.envgen import warehouse
from discmahn.errors import InputError
from discmahn.occupancy import from_image, iou, load_movingai, load_ros_map
from discmahn.render import render_camera_image


@pytest.fixture(scope="module")
def hall() -> np.ndarray:
    return warehouse(seed=0)


def _view(free: np.ndarray, r: int, c: int) -> np.ndarray:
    return free[r * 460 : r * 460 + 480, c * 620 : c * 620 + 640]


def test_image_shape_and_seed(hall: np.ndarray) -> None:
    free = _view(hall, 1, 1)
    image = render_camera_image(free, seed=5)
    assert image.dtype == np.uint8 and image.shape == (480, 640, 3)
    assert np.array_equal(image, render_camera_image(free, seed=5))
    assert not np.array_equal(image, render_camera_image(free, seed=6))


def test_obstacles_coloured_floor_grey_and_textured(hall: np.ndarray) -> None:
    free = _view(hall, 0, 0)
    image = render_camera_image(free, seed=1)
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    inner_free = cv2.erode(free.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    floor = image[inner_free].astype(float)
    assert np.median(hsv[..., 1][inner_free]) < 40  # concrete is nearly grey
    assert floor.std(axis=0).min() > 4  # and not flat: mottling, joints, light, noise
    # at least one obstacle is strongly coloured
    assert np.percentile(hsv[..., 1][~free], 75) > 100


def test_lighting_and_noise_are_what_the_parameters_say() -> None:
    free = np.ones((240, 320), dtype=bool)
    flat = render_camera_image(free, 2, illumination=0.0, vignette=0.0, noise_sigma=0.0)
    lit = render_camera_image(free, 2, illumination=0.0, vignette=0.3, noise_sigma=0.0)
    centre, corner = (slice(100, 140), slice(140, 180)), (slice(0, 30), slice(0, 40))
    flat_ratio = flat[corner].mean() / flat[centre].mean()
    lit_ratio = lit[corner].mean() / lit[centre].mean()
    assert abs(flat_ratio - 1) < 0.05
    assert lit_ratio < flat_ratio - 0.15
    noisy = render_camera_image(free, 2, illumination=0.0, vignette=0.0, noise_sigma=6.0)
    assert (noisy.astype(float) - flat).std() == pytest.approx(6.0, rel=0.15)


@pytest.mark.parametrize(
    "free", [np.ones((4, 4), np.uint8), np.ones((4, 4, 3), bool), np.ones((0, 4), bool)]
)
def test_bad_mask(free: np.ndarray) -> None:
    with pytest.raises(InputError, match="bool free mask"):
        render_camera_image(free, seed=0)


# ---------------------------------------------------------------- the image path end to end


@pytest.mark.parametrize("r, c", [(0, 0), (1, 1), (2, 2)])
def test_builtin_views_are_recovered(hall: np.ndarray, r: int, c: int) -> None:
    # each camera photographs its own view
    free = _view(hall, r, c)
    recovered = from_image(render_camera_image(free, seed=3 * r + c))
    assert iou(recovered, free) > 0.98


def test_builtin_hall_image_cropped_per_camera(hall: np.ndarray) -> None:
    # one image of the whole hall, each camera segmenting its own crop of it
    image = render_camera_image(hall, seed=11)
    assert image.shape == hall.shape + (3,)
    composed = np.ones_like(hall)
    for r in range(3):
        for c in range(3):
            view = (slice(r * 460, r * 460 + 480), slice(c * 620, c * 620 + 640))
            recovered = from_image(image[view])
            assert iou(recovered, hall[view]) > 0.98
            composed[view] &= recovered
    assert iou(composed, hall) > 0.99


@pytest.mark.parametrize(
    "name, cell_px", [("room-64-64-8", 8), ("maze-32-32-4", 16), ("warehouse-10-20-10-2-1", 8)]
)
def test_movingai_maps_are_recovered(shared_dir: Path, name: str, cell_px: int) -> None:
    free = load_movingai(shared_dir / "movingai" / f"{name}.map", cell_px)
    assert iou(from_image(render_camera_image(free, seed=0)), free) > 0.985


@pytest.mark.parametrize(
    "name", ["nav2_depot/depot.yaml", "aws_small_warehouse_005/map.yaml"]
)
def test_ros_maps_are_recovered(shared_dir: Path, name: str) -> None:
    free = load_ros_map(shared_dir / "rosmaps" / name).free
    assert iou(from_image(render_camera_image(free, seed=0)), free) > 0.97


def test_segmentation_beats_plain_thresholding(hall: np.ndarray) -> None:
    # the baseline a camera without mean shift + floor mode would use: Otsu on grey levels
    free = _view(hall, 1, 0)
    image = render_camera_image(free, seed=3)
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    _, otsu = cv2.threshold(grey, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    baseline = max(iou(otsu.astype(bool), free), iou(~otsu.astype(bool), free))
    assert iou(from_image(image), free) > baseline + 0.1


@pytest.mark.parametrize("rect", [(0, 0, 640, 480), (620, 460, 640, 480), (1240, 920, 640, 480), (5, 700, 33, 17)])
def test_a_window_renders_as_the_crop_of_the_whole_image(rect):
    """A networked camera renders only its own view; it must be exactly what the whole image shows."""
    free = warehouse(seed=2)
    whole = render_camera_image(free, seed=4)
    x, y, w, h = rect
    assert np.array_equal(render_camera_image(free, seed=4, rect=rect), whole[y : y + h, x : x + w])


def test_a_window_outside_the_map_is_refused():
    with pytest.raises(InputError, match="leaves"):
        render_camera_image(warehouse(seed=2), seed=4, rect=(1800, 0, 640, 480))
