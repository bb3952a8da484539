"""Every map input to a free mask: map images, ROS map_server maps, Moving AI grids, bad input."""
from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from discmahn.errors import InputError
from discmahn.occupancy import (
    from_image,
    iou,
    load_image,
    load_movingai,
    load_movingai_cells,
    load_ros_map,
)

ROS_MAPS = [
    "nav2_depot/depot.yaml",
    "nav2_turtlebot3_world/turtlebot3_world.yaml",
    "aws_small_warehouse_005/map.yaml",
]


# ---------------------------------------------------------------- map images


def test_binary_map_image_is_thresholded_exactly(shared_dir: Path) -> None:
    path = shared_dir / "paper_subview_160x120.png"
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    free = load_image(path)
    assert free.shape == (120, 160)
    assert np.array_equal(free, grey > 127)
    assert np.count_nonzero(free) == 12576
    assert np.array_equal(from_image(grey), grey > 127)


def test_jpeg_compressed_map_image_is_thresholded(shared_dir: Path, tmp_path: Path) -> None:
    grey = cv2.imread(str(shared_dir / "paper_subview_160x120.png"), cv2.IMREAD_GRAYSCALE)
    path = tmp_path / "map.jpg"
    cv2.imwrite(str(path), grey, [cv2.IMWRITE_JPEG_QUALITY, 90])
    decoded = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert not np.array_equal(decoded, grey)  # JPEG really did blur the edges
    assert np.array_equal(load_image(path), decoded >= 128)


def test_floor_majority_decides_which_colour_is_free() -> None:
    # a grey-green floor with an orange and a blue block: the floor is the free part whichever
    # colour it has, and the blocks are not
    rng = np.random.default_rng(3)
    truth = np.ones((120, 160), dtype=bool)
    truth[20:50, 30:90] = False
    truth[70:100, 100:140] = False
    image = np.empty((120, 160, 3), np.uint8)
    image[:] = (120, 150, 130)
    image[20:50, 30:90] = (20, 110, 230)
    image[70:100, 100:140] = (170, 90, 30)
    noisy = np.clip(image + rng.normal(0, 4, image.shape), 0, 255).astype(np.uint8)
    assert iou(from_image(noisy), truth) > 0.98
    # swap the roles: orange floor with a green-grey block
    swapped = np.empty_like(image)
    swapped[:] = (20, 110, 230)
    swapped[20:50, 30:90] = (120, 150, 130)
    expected = np.ones_like(truth)
    expected[20:50, 30:90] = False
    assert iou(from_image(swapped), expected) > 0.98


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((10, 10), np.float32), "uint8"),
        (np.zeros((0, 10), np.uint8), "non-empty"),
        (np.zeros((10, 10, 2), np.uint8), "grey, BGR or BGRA"),
        ([[0, 255]], "uint8"),
    ],
)
def test_from_image_bad_input(image, message) -> None:
    with pytest.raises(InputError, match=message):
        from_image(image)


def test_load_image_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_image(tmp_path / "missing.png")
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"not a png at all")
    with pytest.raises(InputError, match="cannot read image"):
        load_image(garbage)


def test_iou() -> None:
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2] = True  # 8 pixels
    b[1:3] = True  # 8 pixels, 4 shared
    assert iou(a, b) == pytest.approx(4 / 12)
    assert iou(a, a) == 1.0
    assert iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool)) == 1.0
    with pytest.raises(InputError, match="shapes"):
        iou(a, np.zeros((3, 4), bool))


# ---------------------------------------------------------------- ROS maps


def _yaml_number(text: str, key: str) -> float:
    return float(re.search(rf"^{key}:\s*([-0-9.]+)", text, re.M).group(1))


@pytest.mark.parametrize("name", ROS_MAPS)
def test_shared_ros_maps_match_the_map_server_formula(shared_dir: Path, name: str) -> None:
    yaml_path = shared_dir / "rosmaps" / name
    text = yaml_path.read_text()
    occ_th, free_th = _yaml_number(text, "occupied_thresh"), _yaml_number(text, "free_thresh")
    image_name = re.search(r"^image:\s*(\S+)", text, re.M).group(1)
    pixels = cv2.imread(str(yaml_path.parent / image_name), cv2.IMREAD_UNCHANGED).astype(float)
    v = pixels if pixels.ndim == 2 else pixels.mean(axis=2)
    p = (255 - v) / 255
    ros = load_ros_map(yaml_path)
    assert ros.free.shape == v.shape
    assert np.array_equal(ros.free, p < free_th)
    assert np.count_nonzero(ros.occupied) == np.count_nonzero(p > occ_th)
    assert np.count_nonzero(ros.unknown) == np.count_nonzero((p >= free_th) & (p <= occ_th))
    assert ros.resolution == pytest.approx(0.05)
    assert ros.mode == "trinary" and ros.negate is False
    assert 0 < np.count_nonzero(ros.free) < v.size


def test_ros_map_fields(shared_dir: Path) -> None:
    ros = load_ros_map(shared_dir / "rosmaps" / "aws_small_warehouse_005" / "map.yaml")
    assert ros.origin == (-7.0, -10.5, 0.0)
    assert ros.free_thresh == 0.196 and ros.occupied_thresh == 0.65
    assert ros.image.name == "map_rotated.png"


def _write_ros_map(tmp_path: Path, pixels: np.ndarray, yaml_text: str, name="m.pgm") -> Path:
    cv2.imwrite(str(tmp_path / name), pixels)
    path = tmp_path / "m.yaml"
    path.write_text(yaml_text)
    return path


# one row of pixel values spanning the thresholds: p = (255 - v) / 255
RAMP = np.array([[0, 50, 100, 150, 200, 230, 254, 255]], np.uint8)
BASE_YAML = (
    "image: m.pgm   # relative to this file\n"
    "resolution: 0.1\n"
    "origin: [1.0, -2.5, 0.25]\n"
    "occupied_thresh: 0.65\n"
    "free_thresh: 0.2\n"
)


def test_ros_trinary_thresholds_and_default_negate(tmp_path: Path) -> None:
    ros = load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML))
    # p: 1.0, .80, .61, .41, .22, .10, .004, 0
    assert ros.values.tolist() == [[100, 100, -1, -1, -1, 0, 0, 0]]
    assert ros.free.tolist() == [[False] * 5 + [True] * 3]
    assert ros.origin == (1.0, -2.5, 0.25) and ros.resolution == 0.1 and not ros.negate


def test_ros_negate_flips_the_shade(tmp_path: Path) -> None:
    ros = load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML + "negate: 1\n"))
    # p = v / 255: 0, .20, .39, .59, .78, .90, .996, 1
    assert ros.values.tolist() == [[0, 0, -1, -1, 100, 100, 100, 100]]
    assert ros.negate


def test_ros_scale_and_raw_modes(tmp_path: Path) -> None:
    ros = load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML + "mode: scale\n"))
    p = (255 - RAMP[0].astype(float)) / 255
    ramp = np.rint((p - 0.2) / 0.45 * 100)
    expected = np.where(p > 0.65, 100, np.where(p < 0.2, 0, ramp))
    assert ros.values[0].tolist() == expected.astype(int).tolist()
    raw = load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML + "mode: raw\n"))
    assert raw.values.tolist() == [[0, 50, 100, -1, -1, -1, -1, -1]]
    assert raw.free.tolist() == [[True] + [False] * 7]


def test_ros_colour_image_uses_channel_mean(tmp_path: Path) -> None:
    colour = np.zeros((1, 3, 3), np.uint8)
    colour[0, 0] = (255, 255, 255)  # free
    colour[0, 1] = (255, 255, 0)  # mean 170, p = .33: unknown
    colour[0, 2] = (60, 0, 0)  # mean 20, p = .92: occupied
    png_yaml = BASE_YAML.replace("m.pgm", "m.png")
    ros = load_ros_map(_write_ros_map(tmp_path, colour, png_yaml, "m.png"))
    assert ros.values.tolist() == [[0, -1, 100]]


def test_ros_alpha_channel_as_nav2_reads_it(tmp_path: Path) -> None:
    pixels = np.array([[[255, 255, 255, 255], [255, 255, 255, 0]]], np.uint8)
    png_yaml = BASE_YAML.replace("m.pgm", "m.png")
    # trinary averages alpha in: (255 * 3 + 0) / 4 gives p = 0.25, unknown
    ros = load_ros_map(_write_ros_map(tmp_path, pixels, png_yaml, "m.png"))
    assert ros.values.tolist() == [[0, -1]]
    # scale marks every pixel that is not opaque unknown
    ros = load_ros_map(_write_ros_map(tmp_path, pixels, png_yaml + "mode: scale\n", "m.png"))
    assert ros.values.tolist() == [[0, -1]]


def test_ros_16_bit_image_and_bad_depth(tmp_path: Path) -> None:
    png_yaml = BASE_YAML.replace("m.pgm", "m.png")
    deep = RAMP.astype(np.uint16) * 257
    ros = load_ros_map(_write_ros_map(tmp_path, deep, png_yaml, "m.png"))
    assert ros.values.tolist() == [[100, 100, -1, -1, -1, 0, 0, 0]]
    tif_yaml = BASE_YAML.replace("m.pgm", "m.tif")
    with pytest.raises(InputError, match="8 or 16 bits"):
        load_ros_map(_write_ros_map(tmp_path, RAMP.astype(np.float32), tif_yaml, "m.tif"))


@pytest.mark.parametrize(
    "field", ["image", "resolution", "origin", "occupied_thresh", "free_thresh"]
)
def test_ros_missing_field_is_named(tmp_path: Path, field: str) -> None:
    text = "".join(line + "\n" for line in BASE_YAML.splitlines() if not line.startswith(field))
    with pytest.raises(InputError, match=f"missing field '{field}'"):
        load_ros_map(_write_ros_map(tmp_path, RAMP, text))


@pytest.mark.parametrize(
    "extra, message",
    [
        ("negate: 2\n", "negate"),
        ("mode: fancy\n", "mode must be one of"),
        ("  nested: 1\n", r"m.yaml:6: not valid YAML"),
        ("- a list\n", r"not valid YAML"),
    ],
)
def test_ros_bad_values(tmp_path: Path, extra: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML + extra))


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("resolution: 0.1", "resolution: fine", "'resolution' is not a number"),
        ("resolution: 0.1", "resolution: -0.1", "resolution must be positive"),
        ("origin: [1.0, -2.5, 0.25]", "origin: [1.0, -2.5]", "3 elements"),
        ("origin: [1.0, -2.5, 0.25]", "origin: 1.0", "must be a list"),
        ("free_thresh: 0.2", "free_thresh: 0.7", "free_thresh < occupied_thresh"),
    ],
)
def test_ros_bad_fields(tmp_path: Path, old: str, new: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        load_ros_map(_write_ros_map(tmp_path, RAMP, BASE_YAML.replace(old, new)))


def test_ros_missing_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_ros_map(tmp_path / "absent.yaml")
    path = tmp_path / "m.yaml"
    path.write_text(BASE_YAML)
    with pytest.raises(InputError, match="m.pgm: no such file"):
        load_ros_map(path)
    (tmp_path / "m.pgm").write_bytes(b"P5 garbage")
    with pytest.raises(InputError, match="cannot read image"):
        load_ros_map(path)


# ---------------------------------------------------------------- Moving AI maps


def test_movingai_cells_follow_the_characters(shared_dir: Path) -> None:
    path = shared_dir / "movingai" / "maze-32-32-4.map"
    rows = path.read_text().splitlines()[4:]
    expected = np.array([[ch in ".GS" for ch in row] for row in rows])
    cells = load_movingai_cells(path)
    assert cells.shape == (32, 32)
    assert np.array_equal(cells, expected)


@pytest.mark.parametrize(
    "name, shape", [("warehouse-10-20-10-2-1", (63, 161)), ("den312d", (81, 65))]
)
def test_movingai_scaled(shared_dir: Path, name: str, shape: tuple[int, int]) -> None:
    cells = load_movingai_cells(shared_dir / "movingai" / f"{name}.map")
    assert cells.shape == shape
    free = load_movingai(shared_dir / "movingai" / f"{name}.map", 8)
    assert free.shape == (shape[0] * 8, shape[1] * 8)
    assert np.array_equal(free[::8, ::8], cells) and np.array_equal(free[7::8, 7::8], cells)
    assert np.count_nonzero(free) == 64 * np.count_nonzero(cells)


def test_movingai_all_terrain_letters(tmp_path: Path) -> None:
    path = tmp_path / "t.map"
    path.write_text("type octile\nwidth 7\nheight 1\nmap\n.GS@OTW\n\n")
    assert load_movingai_cells(path).tolist() == [[True, True, True, False, False, False, False]]


MAP_OK = "type octile\nheight 2\nwidth 3\nmap\n..@\n.@.\n"


@pytest.mark.parametrize(
    "text, message",
    [
        ("type octile\nheight 2\n", "truncated header"),
        (MAP_OK.replace("type octile", "octile"), r"t.map:1: expected 'type octile'"),
        (MAP_OK.replace("height 2", "height two"), r"t.map:2: expected 'height N'"),
        (MAP_OK.replace("width 3", "height 3"), r"t.map:3: expected 'height N'"),
        (MAP_OK.replace("\nmap\n", "\nmapp\n"), r"t.map:4: expected 'map'"),
        (MAP_OK + ".@.\n", "header says 2 rows, found 3"),
        (MAP_OK.replace(".@.\n", ""), "header says 2 rows, found 1"),
        (MAP_OK.replace(".@.", ".@"), r"t.map:6: row has 2 cells, header says 3"),
        (MAP_OK.replace("..@", "..X"), r"t.map:5: unknown terrain 'X'"),
        (MAP_OK.replace("height 2", "height 0"), "size must be positive"),
    ],
)
def test_movingai_malformed(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "t.map"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_movingai_cells(path)


def test_movingai_bad_args(tmp_path: Path, shared_dir: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_movingai_cells(tmp_path / "absent.map")
    with pytest.raises(InputError, match="cell_px"):
        load_movingai(shared_dir / "movingai" / "maze-32-32-4.map", 0)
    binary = tmp_path / "b.map"
    binary.write_bytes(MAP_OK.replace(".@.", ".\xff.").encode("latin-1"))
    with pytest.raises(InputError, match=r"b.map:6: unknown terrain"):
        load_movingai_cells(binary)
