"""One colour per camera, the same in every picture and video (matplotlib's tab10 without its grey,
which would vanish into the floor), without importing matplotlib: commands that draw with OpenCV
only should not pay for it."""
from __future__ import annotations

# matplotlib's tab10 as hex (the 8th, grey #7f7f7f, left out)
_TAB10_NO_GREY = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")


def camera_colour(cam_id: int) -> tuple[float, float, float]:
    """RGB in 0..1 for camera `cam_id`."""
    h = _TAB10_NO_GREY[cam_id % len(_TAB10_NO_GREY)]
    return tuple(int(h[k:k + 2], 16) / 255 for k in (1, 3, 5))
