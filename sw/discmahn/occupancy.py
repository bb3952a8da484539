"""Every map input the cameras accept, turned into one bool free mask (rows, cols; True = free).

Three sources: a camera image (the paper's mean shift + histogram floor segmentation), a ROS
map_server map (YAML + PGM/PNG, read as map_server reads it) and a Moving AI `.map` grid.
"""
from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml
from PIL import Image

from discmahn.config import MAX_MAP_PX
from discmahn.errors import InputError

MOVINGAI_PASSABLE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")
PASSABLE_CODES = np.array([ord(ch) for ch in sorted(MOVINGAI_PASSABLE)], dtype=np.uint8)
ROS_MODES = ("trinary", "scale", "raw")
ROS_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")


# ---------------------------------------------------------------- camera images


def read_image(path: str | Path) -> np.ndarray:
    """The image at `path` as uint8 BGR, for cameras that each segment their own crop of it."""
    return _read_image(path, cv2.IMREAD_COLOR)


def load_image(path: str | Path, **kwargs: float) -> np.ndarray:
    """Free mask of the camera (or map) image at `path`; keyword arguments go to `from_image`."""
    return from_image(read_image(path), **kwargs)


def from_image(
    image: np.ndarray,
    *,
    spatial_radius: int = 8,
    colour_radius: int = 16,
    chroma_tol: float = 12.0,
    lightness_tol: float = 0.15,
    min_blob: int = 12,
) -> np.ndarray:
    """Free mask of an overhead image: floor pixels are free, everything else occupied.

    A grey image that is (nearly) black and white is already a map: it is thresholded at 128
    (white = free). Anything else is a camera image, segmented as in the paper:
    1. mean shift filtering (`cv2.pyrMeanShiftFiltering`, `spatial_radius`, `colour_radius`)
       flattens texture and noise into regions of near-constant colour;
    2. a coarse joint CIELAB histogram (L* in 8 bins, a* and b* in 32 each) of the filtered image
       picks the floor mode: the floor is assumed to be the relative majority of pixels. Lab
       separates what makes an object an object (hue and saturation, in a*b*) from what
       illumination changes (L*), so a coloured shelf never shares the floor's bin;
    3. the floor's lightness is not constant (light gradient, vignetting, soft shadows), so
       the floor's L* is estimated locally, as a Gaussian-weighted mean (sigma ~48 px) over
       nearby floor pixels, refined twice (first band +-40%, then `lightness_tol`). Free
       pixels are within `chroma_tol` (8-bit Lab units) of the mode's a*b* and within
       `lightness_tol` (relative) of the local floor lightness: grey objects much darker or
       brighter than the floor (steel, shrink-wrap) and deep shadows fall outside the band;
    4. a 3x3 opening drops free speckles inside obstacles, and occupied specks smaller than
       `min_blob` pixels (sensor noise, floor marks) become floor.
    """
    return segment_view(image, spatial_radius=spatial_radius, colour_radius=colour_radius, chroma_tol=chroma_tol,
                        lightness_tol=lightness_tol, min_blob=min_blob)[0]


@dataclass(frozen=True)
class FloorModel:
    """What segmenting a whole view learnt of its floor: the floor mode's a*b* and the local floor
    lightness at every pixel (None for a drawn map, which is thresholded). Kept so that a part of
    the view that changed can be segmented again alone (`segment_part`): a small crop has too
    little floor to find the mode itself, and mean shift of the whole view is too slow per frame."""

    a: float
    b: float
    lightness: np.ndarray | None
    spatial_radius: int
    colour_radius: int
    chroma_tol: float
    lightness_tol: float
    min_blob: int


def segment_view(image: np.ndarray, *, spatial_radius: int = 8, colour_radius: int = 16, chroma_tol: float = 12.0,
                 lightness_tol: float = 0.15, min_blob: int = 12) -> tuple[np.ndarray, FloorModel]:
    """`from_image`'s free mask and the floor model it found (see `from_image` for the steps)."""
    bgr = _as_bgr(image)
    args = (spatial_radius, colour_radius, chroma_tol, lightness_tol, min_blob)
    if _is_map_image(bgr):
        return bgr[..., 0] >= 128, FloorModel(0.0, 0.0, None, *args)
    filtered = cv2.pyrMeanShiftFiltering(bgr, spatial_radius, colour_radius)
    lab = cv2.cvtColor(filtered, cv2.COLOR_BGR2LAB).astype(np.float32)
    lightness = lab[..., 0]
    l0, a0, b0 = _floor_mode(lab)
    chroma_ok = (np.abs(lab[..., 1] - a0) <= chroma_tol) & (np.abs(lab[..., 2] - b0) <= chroma_tol)
    floor_l = np.full(lightness.shape, l0, dtype=np.float32)
    for band in (0.4, lightness_tol):
        free = chroma_ok & (np.abs(lightness - floor_l) <= band * floor_l)
        floor_l = _local_floor_lightness(lightness, free, l0)
    free = chroma_ok & (np.abs(lightness - floor_l) <= lightness_tol * floor_l)
    return _clean(free, min_blob), FloorModel(a0, b0, floor_l, *args)


def segment_part(image: np.ndarray, model: FloorModel, offset: tuple[int, int]) -> np.ndarray:
    """Free mask of a crop of the view (its top-left at `offset` in the view) against the view's
    floor model: mean shift of the crop alone, then the same colour and lightness bands."""
    bgr = _as_bgr(image)
    if model.lightness is None:
        return bgr[..., 0] >= 128
    filtered = cv2.pyrMeanShiftFiltering(bgr, model.spatial_radius, model.colour_radius)
    lab = cv2.cvtColor(filtered, cv2.COLOR_BGR2LAB).astype(np.float32)
    x, y = offset
    floor_l = model.lightness[y : y + bgr.shape[0], x : x + bgr.shape[1]]
    free = (np.abs(lab[..., 1] - model.a) <= model.chroma_tol) & (np.abs(lab[..., 2] - model.b) <= model.chroma_tol)
    free &= np.abs(lab[..., 0] - floor_l) <= model.lightness_tol * floor_l
    return _clean(free, model.min_blob)


def _as_bgr(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.size == 0:
        raise InputError("image must be a non-empty uint8 array")
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim == 3 and image.shape[2] == 3:
        return image
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    raise InputError(f"image must be grey, BGR or BGRA, got shape {image.shape}")


def _is_map_image(bgr: np.ndarray) -> bool:
    """Grey with at least 98% of pixels near black or white: a drawn map, not a photograph."""
    grey = bgr[..., 0]
    if not (np.array_equal(grey, bgr[..., 1]) and np.array_equal(grey, bgr[..., 2])):
        return False
    near = np.count_nonzero((grey <= 32) | (grey >= 223))
    return near >= 0.98 * grey.size


def _floor_mode(lab: np.ndarray) -> tuple[float, float, float]:
    """Mean L*, a*, b* of the most populated bin of a coarse joint Lab histogram."""
    q = (lab // np.array([32.0, 8.0, 8.0], dtype=np.float32)).astype(np.int64)
    index = (q[..., 0] * 32 + q[..., 1]) * 32 + q[..., 2]
    mode = int(np.argmax(np.bincount(index.ravel())))
    l0, a0, b0 = lab[index == mode].mean(axis=0)
    return float(l0), float(a0), float(b0)


def _local_floor_lightness(lightness: np.ndarray, floor: np.ndarray, fallback: float) -> np.ndarray:
    """Floor L* at every pixel: Gaussian-weighted mean over nearby floor pixels.

    Normalised convolution at a quarter of the resolution (sigma 48 px at full size) follows
    smooth light falloff; where no floor is near, the global mode's lightness stands in.
    """
    h, w = lightness.shape
    small = (max(1, w // 4), max(1, h // 4))
    weight = cv2.resize(floor.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    value = cv2.resize(lightness * floor, small, interpolation=cv2.INTER_AREA)
    weight = cv2.GaussianBlur(weight, (0, 0), 12.0)
    value = cv2.GaussianBlur(value, (0, 0), 12.0)
    prior = 1e-3
    local = (value + prior * fallback) / (weight + prior)
    return cv2.resize(local, (w, h), interpolation=cv2.INTER_LINEAR)


def _clean(free: np.ndarray, min_blob: int) -> np.ndarray:
    """A 3x3 opening, then occupied specks smaller than `min_blob` pixels become floor."""
    mask = cv2.morphologyEx(free.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    _, labels, stats, _ = cv2.connectedComponentsWithStats(1 - mask, connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] < min_blob
    small[0] = False  # label 0 is the floor itself
    return mask.astype(bool) | small[labels]


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of the free space of two masks of the same shape."""
    if a.shape != b.shape:
        raise InputError(f"cannot compare masks of shapes {a.shape} and {b.shape}")
    a, b = a.astype(bool), b.astype(bool)
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def _read_image(path: str | Path, flags: int) -> np.ndarray:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    _check_image_size(path)
    image = cv2.imread(str(path), flags)
    if image is None:
        raise InputError(f"cannot read image {path}")
    return image


def _check_image_size(path: Path) -> None:
    """Refuse an image larger than MAX_MAP_PX before decoding it: Pillow reads only the header."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        try:
            with Image.open(path) as header:
                width, height = header.size
        except Image.DecompressionBombError:  # Pillow's own limit, far above ours
            raise InputError(f"{path}: the image is larger than the limit of {MAX_MAP_PX} px") from None
        except (OSError, ValueError):
            return  # not a format Pillow knows: OpenCV decides
    if width * height > MAX_MAP_PX:
        side = math.isqrt(MAX_MAP_PX)
        raise InputError(f"{path}: a {width}x{height} px image is larger than the limit of {MAX_MAP_PX} px "
                         f"({side}x{side})")


# ---------------------------------------------------------------- ROS map_server maps


@dataclass
class RosMap:
    """A map_server map: the free mask plus what the YAML says and the cell values it publishes.

    `values` holds the OccupancyGrid cell values map_server would publish (-1 unknown, 0 free,
    100 occupied, 1..99 in scale mode) in image row order (row 0 = top of the image; ROS
    messages store the bottom row first). `free` is `values == 0`: unknown is not free.
    """

    free: np.ndarray
    values: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    image: Path
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str

    @property
    def unknown(self) -> np.ndarray:
        return self.values < 0

    @property
    def occupied(self) -> np.ndarray:
        return self.values == 100


def load_ros_map(yaml_path: str | Path) -> RosMap:
    """Read a ROS map_server YAML and its image the way map_server (ROS 2 nav2) does.

    The image path is relative to the YAML. `mode` defaults to trinary and `negate` to 0. The
    pixel shade is the mean of the colour channels (plus alpha in trinary mode, as nav2 does);
    p = 1 - shade (shade itself when negate is 1); p > occupied_thresh is occupied,
    p < free_thresh free, and in between unknown (trinary) or a scaled cost (scale). Raw mode
    publishes the pixel value itself when it is 0..100 and unknown otherwise.
    """
    yaml_path = Path(yaml_path)
    fields = _read_yaml(yaml_path)
    for key in ROS_REQUIRED:
        if key not in fields:
            raise InputError(f"{yaml_path}: missing field '{key}'")
    image_path = Path(_as_str(fields["image"], "image", yaml_path))
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    meta = dict(
        resolution=_as_float(fields["resolution"], "resolution", yaml_path),
        origin=_as_origin(fields["origin"], yaml_path),
        negate=_as_negate(fields.get("negate", 0), yaml_path),
        occupied_thresh=_as_float(fields["occupied_thresh"], "occupied_thresh", yaml_path),
        free_thresh=_as_float(fields["free_thresh"], "free_thresh", yaml_path),
        mode=_as_str(fields.get("mode", "trinary"), "mode", yaml_path).lower(),
    )
    _check_ros_meta(meta, yaml_path)
    values = _ros_cell_values(_read_image(image_path, cv2.IMREAD_UNCHANGED), **_cell_args(meta))
    return RosMap(free=values == 0, values=values, image=image_path, **meta)


def _cell_args(meta: dict) -> dict:
    return {k: meta[k] for k in ("negate", "occupied_thresh", "free_thresh", "mode")}


def _check_ros_meta(meta: dict, yaml_path: Path) -> None:
    if meta["mode"] not in ROS_MODES:
        raise InputError(f"{yaml_path}: mode must be one of {', '.join(ROS_MODES)}")
    if not meta["resolution"] > 0:
        raise InputError(f"{yaml_path}: resolution must be positive")
    fr, oc = meta["free_thresh"], meta["occupied_thresh"]
    if not (0.0 <= fr < oc <= 1.0):
        raise InputError(f"{yaml_path}: need 0 <= free_thresh < occupied_thresh <= 1")


def _ros_cell_values(
    image: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float, mode: str
) -> np.ndarray:
    """OccupancyGrid values (int8) of every pixel, as nav2's map_io computes them."""
    if image.dtype not in (np.uint8, np.uint16):
        raise InputError(f"map image must be 8 or 16 bits per channel, not {image.dtype}")
    full = 65535.0 if image.dtype == np.uint16 else 255.0
    pixels = image.astype(np.float64)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    has_alpha = pixels.shape[2] == 4
    channels = pixels if (mode == "trinary" and has_alpha) else pixels[..., :3]
    mean = channels.mean(axis=2)
    if mode == "raw":
        level = np.round(mean / full * 255)
        return np.where(level <= 100, level, -1).astype(np.int8)
    p = mean / full if negate else (full - mean) / full
    if mode == "scale":
        ramp = np.rint((p - free_thresh) / (occupied_thresh - free_thresh) * 100)
        values = np.clip(ramp, 0, 100).astype(np.int8)
    else:
        values = np.full(p.shape, -1, dtype=np.int8)
    values[p < free_thresh] = 0
    values[p > occupied_thresh] = 100
    if mode == "scale" and has_alpha:
        values[pixels[..., 3] < full] = -1
    return values


def _read_yaml(path: Path) -> dict:
    """The YAML mapping at `path` (PyYAML's safe loader: no objects, just data)."""
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise InputError(f"{where}: not valid YAML ({getattr(exc, 'problem', None) or exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected 'key: value' fields, got {type(doc).__name__}")
    return doc


def _as_str(raw: object, key: str, path: Path) -> str:
    if not isinstance(raw, str) or not raw:
        raise InputError(f"{path}: field '{key}' must be a non-empty string, got {raw!r}")
    return raw


def _as_float(raw: object, key: str, path: Path) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise InputError(f"{path}: field '{key}' is not a number: {raw!r}")
    if not math.isfinite(raw):
        raise InputError(f"{path}: field '{key}' is not finite: {raw!r}")
    return float(raw)


def _as_origin(raw: object, path: Path) -> tuple[float, float, float]:
    if not isinstance(raw, list):
        raise InputError(f"{path}: field 'origin' must be a list [x, y, yaw], got {raw!r}")
    if len(raw) != 3:
        raise InputError(f"{path}: field 'origin' must have 3 elements, got {len(raw)}")
    x, y, yaw = (_as_float(v, "origin", path) for v in raw)
    return x, y, yaw


def _as_negate(raw: object, path: Path) -> bool:
    if raw in (0, 1) and not isinstance(raw, float):  # YAML's true/false load as bools, which equal 1/0
        return bool(raw)
    raise InputError(f"{path}: field 'negate' must be 0 or 1, got {raw!r}")


# ---------------------------------------------------------------- Moving AI grids


def load_movingai_cells(path: str | Path) -> np.ndarray:
    """Passable cells (height, width) of a Moving AI `.map` file, one element per cell."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:  # latin-1 decodes any byte, so a stray one is reported with its line number
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror}") from None
    height, width = _movingai_header(lines, path)
    body = lines[4:]
    while body and not body[-1].strip():
        body.pop()
    if len(body) != height:
        raise InputError(f"{path}: header says {height} rows, found {len(body)}")
    cells = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(body):
        cells[r] = _movingai_row(row, width, path, number=r + 5)
    return cells


def load_movingai(path: str | Path, cell_px: int) -> np.ndarray:
    """Free mask of a Moving AI map with every cell drawn as cell_px x cell_px pixels."""
    if not isinstance(cell_px, (int, np.integer)) or cell_px < 1:
        raise InputError(f"cell_px must be a positive integer, got {cell_px}")
    return scale_cells(load_movingai_cells(path), cell_px)


def scale_cells(cells: np.ndarray, cell_px: int) -> np.ndarray:
    """A cell grid drawn with every cell as cell_px x cell_px pixels."""
    return np.repeat(np.repeat(cells, cell_px, axis=0), cell_px, axis=1)


def _movingai_header(lines: list[str], path: Path) -> tuple[int, int]:
    """(height, width) from the four header lines: type, height, width (either order), map."""
    if len(lines) < 4:
        raise InputError(f"{path}: truncated header ({len(lines)} lines)")
    if re.fullmatch(r"type\s+\S+", lines[0].strip()) is None:
        raise InputError(f"{path}:1: expected 'type octile', got {lines[0].strip()!r}")
    sizes = {}
    for number in (2, 3):
        match = re.fullmatch(r"(height|width)\s+(\d+)", lines[number - 1].strip())
        if match is None or match.group(1) in sizes:
            raise InputError(f"{path}:{number}: expected 'height N' or 'width N'")
        sizes[match.group(1)] = int(match.group(2))
    if lines[3].strip() != "map":
        raise InputError(f"{path}:4: expected 'map', got {lines[3].strip()!r}")
    if sizes["height"] < 1 or sizes["width"] < 1:
        raise InputError(f"{path}: map size must be positive")
    return sizes["height"], sizes["width"]


def _movingai_row(row: str, width: int, path: Path, number: int) -> np.ndarray:
    row = row.rstrip("\r")
    if len(row) != width:
        raise InputError(f"{path}:{number}: row has {len(row)} cells, header says {width}")
    unknown = set(row) - MOVINGAI_PASSABLE - MOVINGAI_BLOCKED
    if unknown:
        raise InputError(f"{path}:{number}: unknown terrain {''.join(sorted(unknown))!r}")
    return np.isin(np.frombuffer(row.encode("ascii"), dtype=np.uint8), PASSABLE_CODES)
