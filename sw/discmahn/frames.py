"""Where the cameras' frames come from: the world simulator, a folder of images, or a video file.

Every source yields `Frame`s: a number, a time in seconds and each camera's own view of the hall
(a crop of a whole-hall image, or the simulator's rendering of that camera's view). A frame that
cannot be used (unreadable, or not the size of the hall) comes with a `problem` and no views: the
cameras keep the map they have and the run goes on. A source that cannot be opened at all is an
InputError (one line, exit 2). A source that stops delivering (a camera unplugged, a file
share gone) is caught by `stall_guard`, which reads it on a thread of its own.
"""
from __future__ import annotations

import queue
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from discmahn.errors import InputError
from discmahn.layout import Layout
from discmahn.sources import crop
from discmahn.world import World

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass
class Frame:
    """One instant: each camera's view (uint8 BGR), or why there is none."""

    index: int
    t: float
    views: dict[int, np.ndarray] = field(default_factory=dict)
    problem: str | None = None


def simulated_frames(world: World, layout: Layout, fps: float, seconds: float) -> Iterator[Frame]:
    """The world rendered for every camera at `fps` frames per second for `seconds`."""
    layout.check_map(*world.size)
    for k in range(int(round(seconds * fps)) + 1):
        t = k / fps
        yield Frame(k, t, {cam.id: world.render(cam.rect, t, k, cam.id) for cam in layout.cameras})


def _views(image: np.ndarray, layout: Layout, index: int, t: float, name: str) -> Frame:
    """A whole-hall image cut into the cameras' views, or the problem with it."""
    h, w = image.shape[:2]
    if (w, h) != layout.map_size:
        return Frame(index, t, problem=f"frame {index} ({name}) is {w}x{h} px, the layout covers "
                                       f"{layout.map_size[0]}x{layout.map_size[1]}")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    return Frame(index, t, {cam.id: np.ascontiguousarray(crop(image, cam.rect)) for cam in layout.cameras})


def _own_view(image: np.ndarray, layout: Layout, cam_id: int, index: int, t: float, name: str) -> Frame:
    """One camera's view from an image of its own view's size (what the camera itself records)
    or of the whole hall (cut to its view: one folder can feed every camera), or the problem."""
    cam = layout.camera(cam_id)
    h, w = image.shape[:2]
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if (w, h) == cam.rect[2:]:
        return Frame(index, t, {cam_id: np.ascontiguousarray(image)})
    if (w, h) == layout.map_size:
        return Frame(index, t, {cam_id: np.ascontiguousarray(crop(image, cam.rect))})
    return Frame(index, t, problem=f"frame {index} ({name}) is {w}x{h} px, camera {cam_id}'s view is "
                                   f"{cam.rect[2]}x{cam.rect[3]} and the hall {layout.map_size[0]}x{layout.map_size[1]}")


def camera_frames(path: Path, layout: Layout, cam_id: int, fps: float) -> Iterator[Frame]:
    """One camera's frames from a folder of images (timed at `fps`) or a video (timed by its own
    rate), each image its own view or the whole hall; the source is checked at once."""
    def cut(image: np.ndarray, index: int, t: float, name: str) -> Frame:
        return _own_view(image, layout, cam_id, index, t, name)

    if path.is_dir():
        return _read_files(image_files(path), layout, fps, cut)
    open_video(path).release()  # checked now, so a bad file fails before any work
    return video_frames(path, layout, fps, cut)


def folder_frames(folder: Path, layout: Layout, fps: float) -> Iterator[Frame]:
    """The images of a folder, sorted by name, one frame each at `fps` (the folder is checked at once)."""
    return _read_files(image_files(folder), layout, fps)


Cut = Callable[[np.ndarray, int, float, str], Frame]  # (image, index, t, name) -> the frame it makes


def _hall_cut(layout: Layout) -> Cut:
    """Every camera's view cut from a whole-hall image (the default of the readers below)."""
    return lambda image, index, t, name: _views(image, layout, index, t, name)


def _read_files(files: list[Path], layout: Layout, fps: float, cut: Cut | None = None) -> Iterator[Frame]:
    cut = cut or _hall_cut(layout)
    for k, path in enumerate(files):
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            yield Frame(k, k / fps, problem=f"frame {k} ({path.name}) cannot be read as an image")
            continue
        yield cut(image, k, k / fps, path.name)


def image_files(folder: Path) -> list[Path]:
    """The image files of a folder in name order; InputError when there is none."""
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder of frames")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
    if not files:
        raise InputError(f"{folder}: no image files ({', '.join(IMAGE_SUFFIXES)})")
    return files


def video_frames(path: Path, layout: Layout, fallback_fps: float, cut: Cut | None = None) -> Iterator[Frame]:
    """The frames of a video file (OpenCV VideoCapture), timed by the video's own rate (or
    `fallback_fps` when the file does not say); `cut` makes each frame (default: every camera's view)."""
    cut = cut or _hall_cut(layout)
    capture = open_video(path)
    rate = capture.get(cv2.CAP_PROP_FPS) or fallback_fps
    try:
        k = 0
        while True:
            ok, image = capture.read()
            if not ok:
                return
            yield cut(image, k, k / rate, path.name)
            k += 1
    finally:
        capture.release()


def open_video(path: Path) -> cv2.VideoCapture:
    """An opened VideoCapture with at least one frame; InputError for a missing or unreadable file."""
    if not path.is_file():
        raise InputError(f"{path}: no such video file")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened() or capture.get(cv2.CAP_PROP_FRAME_COUNT) <= 0:
        capture.release()
        raise InputError(f"{path}: cannot read it as a video")
    return capture


def file_frames(path: Path, layout: Layout, fps: float) -> Iterator[Frame]:
    """A folder of images (timed at `fps`) or a video file (timed by its own rate), whichever `path` is."""
    if path.is_dir():
        return folder_frames(path, layout, fps)
    capture = open_video(path)  # checked now, so a bad file fails before any work
    capture.release()
    return video_frames(path, layout, fps)


class StalledSource(InputError):
    """A frame source delivered nothing for longer than its timeout."""


_END = object()  # what the reader thread queues after the last frame


def stall_guard(frames: Iterator[Frame], timeout_s: float) -> Iterator[Frame]:
    """The frames of `frames`, read on a thread of their own (at most two ahead); StalledSource
    when the next one has not come within `timeout_s`. The source's own errors pass through."""
    ahead: queue.Queue = queue.Queue(maxsize=2)
    stop = threading.Event()

    def read() -> None:
        try:
            for item in frames:
                while not stop.is_set():
                    try:
                        ahead.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    break
            else:
                ahead.put(_END)
        except Exception as exc:  # handed to the consumer, raised there
            ahead.put(exc)

    threading.Thread(target=read, name="frame-source", daemon=True).start()
    last = None
    try:
        while True:
            try:
                item = ahead.get(timeout=timeout_s)
            except queue.Empty:
                after = "before the first frame" if last is None else f"after frame {last}"
                raise StalledSource(f"the frame source delivered nothing for {timeout_s:g} s {after}; "
                                    "the cameras keep the maps they have") from None
            if item is _END:
                return
            if isinstance(item, Exception):
                raise item
            last = item.index
            yield item
    finally:
        stop.set()
