"""A deployment: the layout file plus what each camera maps and how the cameras talk.

The layout TOML (see layout.load_layout) may carry three more tables, all optional:

    [source]   kind = "builtin" (seed, rendered, rows, cols, view, overlap) | "movingai" (path, cell_px) | "ros_map" (path)
               | "image" (path); relative paths are relative to the layout file
    [mapping]  epochs, max_nodes, seed, border, clearance, gng_scale
    [network]  timeout_ms (500), startup_timeout_s (120), allow_remote (false)

Every camera needs an `endpoint` ("tcp/127.0.0.1:PORT"); cameras connect to each other's.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from discmahn.errors import InputError
from discmahn.gng import GngParams
from discmahn.hierarchy import ParentGraph
from discmahn.layout import Layout, load_layout
from discmahn.config import MappingOptions, NetworkOptions, default_of
from discmahn.sources import Source, camera_view, source_from_table
from discmahn.network.transport import check_endpoint


@dataclass(frozen=True)
class Deployment:
    path: Path
    layout: Layout
    source: Source
    mapping: MappingOptions
    timeout_s: float
    startup_timeout_s: float
    allow_remote: bool

    @property
    def site(self) -> str:
        return self.layout.site

    def endpoint(self, cam_id: int) -> str:
        return self.layout.camera(cam_id).endpoint

    def endpoints(self) -> list[str]:
        return [c.endpoint for c in self.layout.cameras]

    def parent(self) -> ParentGraph:
        """P, which every camera holds: views and neighbours straight from the layout."""
        return ParentGraph({c.id: c.rect for c in self.layout.cameras},
                           {c.id: tuple(c.neighbours) for c in self.layout.cameras})

    def own_view(self, cam_id: int) -> np.ndarray:
        """This camera's occupancy: it reads the source and keeps only its own subview."""
        return camera_view(self.source, self.layout, cam_id)


def load_deployment(path: str | Path) -> Deployment:
    path = Path(path)
    layout = load_layout(path)
    doc = tomllib.loads(path.read_text())
    net = doc.get("network", {})
    allow_remote = bool(net.get("allow_remote", default_of(NetworkOptions, "allow_remote")))
    for cam in layout.cameras:
        if not cam.endpoint:
            raise InputError(f"{path}: camera {cam.id} has no endpoint")
        check_endpoint(cam.endpoint, allow_remote)
    if len(set(c.endpoint for c in layout.cameras)) != len(layout.cameras):
        raise InputError(f"{path}: two cameras share an endpoint")
    m = doc.get("mapping", {})
    try:
        opts = MappingOptions(
            epochs=int(m.get("epochs", default_of(MappingOptions, "epochs"))),
            params=GngParams(max_nodes=int(m.get("max_nodes", default_of(GngParams, "max_nodes")))),
            seed=int(m.get("seed", default_of(MappingOptions, "seed"))), border=m.get("border"),
            clearance=float(m.get("clearance", default_of(MappingOptions, "clearance"))),
            gng_scale=m.get("gng_scale"),
        )
        timeout = float(net.get("timeout_ms", default_of(NetworkOptions, "timeout_ms"))) / 1000.0
        startup = float(net.get("startup_timeout_s", default_of(NetworkOptions, "startup_timeout_s")))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: bad [mapping] or [network] value ({exc})") from None
    if timeout <= 0:
        raise InputError(f"{path}: timeout_ms must be positive")
    source = source_from_table(doc.get("source", {}), path.parent, path)
    return Deployment(path, layout, source, opts, timeout, startup, allow_remote)
