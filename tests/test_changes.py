"""Change detection by tiles: noise, light and exposure are no change; a pallet is static after
persist_s, a walking person stays transient; a covered camera is blank."""
from __future__ import annotations

import numpy as np
import pytest

from discmahn.changes import ChangeDetector
from discmahn.config import LiveOptions
from discmahn.envgen import warehouse
from discmahn.world import Event, World

VIEW = (0, 0, 320, 240)


@pytest.fixture(scope="module")
def hall() -> np.ndarray:
    return warehouse(1, 2, (320, 240), 20, seed=0)


def test_noise_light_and_exposure_are_no_change(hall):
    world = World(hall, [], seed=5)
    det = ChangeDetector(world.render(VIEW, 0.0, 0))
    for k in range(1, 8):
        frame = world.render(VIEW, k / 10, k)
        if k % 2:  # the camera's exposure drifts by 6 %
            frame = np.clip(frame * 1.06, 0, 255).astype(np.uint8)
        d = det.observe(frame, k / 10)
        assert d.changed_tiles == 0 and not d.ready.any() and d.transient == []


def test_strong_illumination_gradient_and_noise_are_no_change():
    from discmahn.render import render_camera_image

    free = warehouse(1, 2, (320, 240), 20, seed=1)[:, :320]
    for illumination, sigma in ((0.4, 3.0), (0.15, 6.0)):
        a = render_camera_image(free, 7, illumination=illumination, noise_sigma=sigma)
        # the same scene, other noise: the same layers, a different noise draw
        rng = np.random.default_rng(99)
        lit = render_camera_image(free, 7, illumination=illumination, noise_sigma=0.0).astype(np.float32)
        b = np.clip(lit + sigma * rng.standard_normal(lit.shape), 0, 255).astype(np.uint8)
        assert ChangeDetector(a).observe(b, 0.1).changed_tiles == 0


def test_pallet_is_static_after_persisting_and_person_stays_transient(hall):
    opts = LiveOptions(persist_s=0.5)
    person = Event("person", 0.0, path=((40.0, 70.0), (300.0, 70.0)), speed=120.0)
    pallet = Event("pallet", 0.2, rect=(150, 150, 30, 30))
    world = World(hall, [person, pallet], seed=6)
    det = ChangeDetector(world.render(VIEW, -1.0, 0), opts)  # before anyone arrived
    ready_at = []
    for k in range(1, 12):
        t = k / 10
        d = det.observe(world.render(VIEW, t, k), t)
        if d.ready.any():
            ready_at.append(t)
            ys, xs = np.nonzero(det.tile_mask(d.ready))
            assert xs.min() > 150 - 32 and xs.max() < 180 + 32 and ys.min() > 150 - 32 and ys.max() < 180 + 32
            det.accept(world.render(VIEW, t, k), d.ready)
        elif 0.2 <= t < 0.7:
            assert any(x <= 165 <= x + w and y <= 165 <= y + h for x, y, w, h in d.transient)
        body = person.body(t)
        if body is not None:
            cx, cy = body[0] + 8, body[1] + 8
            assert any(x <= cx <= x + w and y <= cy <= y + h for x, y, w, h in d.transient), (t, d.transient)
    assert ready_at and ready_at[0] == pytest.approx(0.7)  # 0.2 s + 0.5 s
    assert len(ready_at) == 1  # accepted: the pallet is the reference now


def test_blank_frames_are_reported_not_compared(hall):
    world = World(hall, [], seed=8)
    det = ChangeDetector(world.render(VIEW, 0.0, 0))
    for value in (0, 255):
        d = det.observe(np.full((240, 320, 3), value, np.uint8), 0.1)
        assert d.blank and not d.ready.any()
    assert det.observe(world.render(VIEW, 0.2, 2), 0.2).changed_tiles == 0
