"""Frame sources that stall (frames.stall_guard), one camera's frames (frames.camera_frames) and the
GIF video (video.VideoOut)."""
from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest
from PIL import Image

from discmahn.errors import InputError
from discmahn.frames import Frame, StalledSource, camera_frames, stall_guard
from discmahn.layout import builtin_layout
from discmahn.video import VideoOut


def frames_then(n: int, then: threading.Event | Exception):
    """n empty frames, then a wait on `then` (a source that stops delivering) or its error."""
    for k in range(n):
        yield Frame(k, k / 10)
    if isinstance(then, Exception):
        raise then
    then.wait()


def test_a_source_that_stops_delivering_is_a_stall_after_its_last_frame():
    release = threading.Event()
    got = []
    began = time.monotonic()
    with pytest.raises(StalledSource, match=r"nothing for 0.3 s after frame 2; the cameras keep the maps") as exc:
        for frame in stall_guard(frames_then(3, release), 0.3):
            got.append(frame.index)
    release.set()
    assert got == [0, 1, 2] and time.monotonic() - began < 5
    assert isinstance(exc.value, InputError)  # one line, exit 2
    with pytest.raises(StalledSource, match="before the first frame"):
        list(stall_guard(frames_then(0, threading.Event()), 0.1))


def test_a_source_that_ends_or_fails_is_not_a_stall():
    with pytest.raises(ValueError, match="bad"):
        list(stall_guard(frames_then(2, ValueError("bad")), 5.0))
    assert [f.index for f in stall_guard(iter([Frame(0, 0.0), Frame(1, 0.1)]), 5.0)] == [0, 1]


def test_gif_holds_every_frame_at_the_frame_rate(tmp_path):
    out = tmp_path / "v.gif"
    video = VideoOut(out, 10.0, (40, 30), "gif")
    for k in range(3):
        frame = np.zeros((30, 40, 3), np.uint8)
        frame[:, k * 10 : k * 10 + 10] = (0, 0, 255)  # BGR red, moving right
        video.write(frame)
    with pytest.raises(ValueError, match="frame of 30x40 px"):
        video.write(np.zeros((40, 30, 3), np.uint8))
    video.close()
    with Image.open(out) as gif:
        assert gif.n_frames == 3 and gif.size == (40, 30) and gif.info["duration"] == 100
        gif.seek(2)
        assert gif.convert("RGB").getpixel((25, 15)) == (255, 0, 0) and gif.convert("RGB").getpixel((5, 15)) == (0, 0, 0)
    with pytest.raises(InputError, match="unknown video format"):
        VideoOut(tmp_path / "v.avi", 10.0, (40, 30), "avi")


def test_simulate_ends_a_stalled_run_with_the_maps_it_had(tmp_path):
    import json

    from discmahn.config import LiveOptions, MappingOptions
    from discmahn.envgen import warehouse
    from discmahn.frames import simulated_frames
    from discmahn.layout import builtin_layout
    from discmahn.simulate import simulate
    from discmahn.world import World

    layout = builtin_layout(2, 2, (320, 240), 20)
    world = World(warehouse(2, 2, (320, 240), 20, seed=0), [], seed=0)
    release = threading.Event()

    def stalling():
        yield from simulated_frames(world, layout, 10.0, 0.2)  # frames 0, 1, 2
        release.wait()

    try:
        summary = simulate(stall_guard(stalling(), 0.5), layout, MappingOptions(epochs=2), LiveOptions(), tmp_path,
                           None, progress=False, video="gif")
    finally:
        release.set()
    assert summary["frames"] == 3 and "after frame 2" in summary["stalled"]
    log = json.loads((tmp_path / "log.json").read_text())
    assert log["updates"][-1]["kind"] == "stalled" and log["summary"]["versions"] == {"0": 0, "1": 0, "2": 0, "3": 0}
    with Image.open(tmp_path / "simulation.gif") as gif:
        assert gif.n_frames == 3


def test_one_camera_reads_its_own_view_or_the_whole_hall(tmp_path):
    """camera_frames (the networked camera's --frames): an image of the camera's view is its view,
    one of the hall is cut to it, any other size is a frame with a problem; a video likewise."""
    layout = builtin_layout(1, 2, (64, 48), 8)  # camera 1 sees x = 56..119 of a 120x48 hall
    rng = np.random.default_rng(0)
    hall = rng.integers(0, 256, (48, 120, 3), dtype=np.uint8)
    own = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    for name, image in (("a.png", hall), ("b.png", own), ("c.png", hall[:, :100])):
        cv2.imwrite(str(tmp_path / name), image)
    got = list(camera_frames(tmp_path, layout, 1, 10.0))
    assert [f.t for f in got] == [0.0, 0.1, 0.2]
    assert np.array_equal(got[0].views[1], hall[:, 56:]) and np.array_equal(got[1].views[1], own)
    assert got[2].views == {} and "is 100x48 px, camera 1's view is 64x48" in got[2].problem
    video = tmp_path / "v.avi"
    out = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (64, 48))
    for _ in range(3):
        out.write(own)
    out.release()
    frames = list(camera_frames(video, layout, 0, 10.0))
    assert [f.t for f in frames] == [0.0, 0.2, 0.4] and all(f.views[0].shape == (48, 64, 3) for f in frames)
    (tmp_path / "bad.avi").write_bytes(b"not a video")
    with pytest.raises(InputError, match="cannot read it as a video"):
        camera_frames(tmp_path / "bad.avi", layout, 0, 10.0)
