"""Pictures people would rather look at than read: maps, waypoint graphs, transitions, paths."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from discmahn.colours import camera_colour  # noqa: E402
from discmahn.waypoints import CameraGraph  # noqa: E402


def _axes(free: np.ndarray, inches: float = 12.0):
    h, w = free.shape
    fig, ax = plt.subplots(figsize=(inches, inches * h / w + 0.4), dpi=110)
    ax.imshow(free, cmap="gray", vmin=-0.25, vmax=1.1, interpolation="nearest")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_axis_off()
    return fig, ax


def draw_graphs(ax, graphs: Sequence[CameraGraph], transitions: dict | None = None) -> None:
    """Every camera's subview border, graph and transition points, one colour per camera (Fig. 12)."""
    for g in graphs:
        c = camera_colour(g.id)
        x0, y0, w, h = g.subview
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), w, h, fill=False, ec=c, lw=1.2, ls="--"))
        ax.text(x0 + 4, y0 + 4, str(g.id), color=c, fontsize=10, va="top", weight="bold")
        if len(g.edges):
            segs = g.waypoints[g.edges]
            ax.add_collection(LineCollection(segs, colors=[c], linewidths=0.6, alpha=0.9))
        if len(g.waypoints):
            ax.scatter(g.waypoints[:, 0], g.waypoints[:, 1], s=3, color=c, zorder=3)
    for ts in (transitions or {}).values():
        for t in ts:
            x, y, w, h = t.region
            ax.add_patch(Rectangle((x - 0.5, y - 0.5), w, h, fill=True, fc=(1, 0.6, 0, 0.35), ec="orange", lw=0.8))
            ax.plot(*t.point, marker="*", color="red", ms=8, zorder=4)


def plot_map(free: np.ndarray, graphs: Sequence[CameraGraph], transitions: dict, path: Path,
             title: str | None = None) -> None:
    fig, ax = _axes(free)
    draw_graphs(ax, graphs, transitions)
    if title:
        ax.set_title(title)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
