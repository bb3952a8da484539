"""The simulate command's video: an MP4 through OpenCV's VideoWriter or an animated GIF through Pillow.

Both take BGR frames of one size. OpenCV writes MP4 frame by frame; a GIF is written at the end
(Pillow has no streaming GIF writer), so each frame is kept as a 256-colour palette image, a third
of its BGR size.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from discmahn.errors import InputError

FORMATS = ("mp4", "gif")


class VideoOut:
    """A video file being written: `write` a frame, `close` once at the end."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int], kind: str = "mp4") -> None:
        if kind not in FORMATS:
            raise InputError(f"unknown video format {kind!r} (choose from {', '.join(FORMATS)})")
        self.path, self.fps, self.size, self.kind = path, fps, size, kind
        self._frames: list[Image.Image] = []
        self._writer = None
        if kind == "mp4":
            self._writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
            if not self._writer.isOpened():
                raise InputError("OpenCV cannot write an MP4 video (mp4v) here")

    def write(self, bgr: np.ndarray) -> None:
        if bgr.shape[1::-1] != self.size:
            raise ValueError(f"frame of {bgr.shape[1]}x{bgr.shape[0]} px, the video is {self.size[0]}x{self.size[1]}")
        if self._writer is not None:
            self._writer.write(bgr)
        else:
            rgb = Image.fromarray(np.ascontiguousarray(bgr[..., ::-1]))
            self._frames.append(rgb.quantize(256, method=Image.Quantize.MEDIANCUT))

    def close(self) -> None:
        """Finish the file (for a GIF: write every frame kept, `1 / fps` apart, looping)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        elif self._frames:
            first, *rest = self._frames
            first.save(self.path, save_all=True, append_images=rest, duration=round(1000 / self.fps), loop=0)
            self._frames = []
