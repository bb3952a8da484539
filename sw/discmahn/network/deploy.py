"""A deployment: the layout file plus what each camera maps and how the cameras talk.

The layout TOML (see layout.load_layout) may carry three more tables, all optional:

    [source]   kind = "builtin" (seed, rendered, rows, cols, view, overlap) | "movingai" (path, cell_px) | "ros_map" (path)
               | "image" (path); relative paths are relative to the layout file
    [mapping]  any field of config.MappingOptions (epochs, growth_rounds, seed, border, clearance,
               gng_scale, sight_k, corner_waypoints, corner_spacing, ...) and max_nodes, as `map` takes them
    [network]  timeout_ms (500), startup_timeout_s (120), allow_remote (false)
    [live]     fps, persist_s, tile_px, change_level, change_min_px, seg_margin_px, relearn_margin_px,
               relearn_epochs, blank_std, stall_s, transient_ttl_s (config.LiveOptions): how a camera
               that watches frames keeps its map current
    [tls]      ca, robot_certificate, robot_key: files made by `network certs`; with it every
               [[camera]] names its `certificate` and `key`, and every endpoint is tls/...

Every camera needs an `endpoint` ("tls/127.0.0.1:PORT", or "tcp/..." for quick local use without
authentication); cameras connect to each other's. A camera may name `frames`, a folder of images or
a video (relative to the layout file), which `network up` hands it: it then maps its first frame and
keeps watching. Every field is type-checked, and a key or table not named here is refused: a
misspelt option (`clearence = 6`) would otherwise be silently left at its default.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from discmahn.errors import InputError
from discmahn.gng import GngParams
from discmahn.hierarchy import ParentGraph
from discmahn.layout import Layout, dump_layout, load_layout
from discmahn.config import LiveOptions, MappingOptions, NetworkOptions, default_of, read_toml, typed
from discmahn.sources import Source, camera_view, source_from_table
from discmahn.network.security import Identity, access_control, camera_name, robot_name, with_map_updates
from discmahn.network.messages import MAX_TTL_MS
from discmahn.network.transport import check_endpoint, open_session

MAX_STARTUP_S = 24 * 3600.0
TOP_LEVEL = {"site", "map", "camera", "source", "mapping", "network", "live", "tls"}
CAMERA_KEYS = {"id", "rect", "neighbours", "endpoint", "frames", "certificate", "key"}
PLAIN_WARNING = ("plain TCP: cameras and robots are not authenticated, anyone who reaches an endpoint "
                 "can answer for a camera (use tls/ endpoints and `network certs` to deploy)")


@dataclass(frozen=True)
class Security:
    """The site's certificate files: the CA, each camera's certificate and key, the robots' pair."""

    ca: Path
    cameras: dict[int, tuple[Path, Path]]
    robot: tuple[Path, Path]

    def identity(self, cam_id: int | None) -> Identity:
        cert, key = self.robot if cam_id is None else self.cameras[cam_id]
        return Identity(self.ca, cert, key)


@dataclass(frozen=True)
class Deployment:
    path: Path
    layout: Layout
    source: Source
    mapping: MappingOptions
    timeout_s: float
    startup_timeout_s: float
    allow_remote: bool
    security: Security | None = None  # None: plain TCP
    live: LiveOptions = LiveOptions()
    frames: dict[int, Path] | None = None  # camera id -> its frame source, for the cameras that name one

    @property
    def site(self) -> str:
        return self.layout.site

    def endpoint(self, cam_id: int) -> str:
        return self.layout.camera(cam_id).endpoint

    def endpoints(self) -> list[str]:
        return [c.endpoint for c in self.layout.cameras]

    def open_session(self, cam_id: int | None = None):
        """Camera `cam_id`'s session (listening on its endpoint, dialling every other camera), or a
        robot client's (cam_id None: listens nowhere). On a TLS site it presents its certificate
        and applies the site's access control."""
        mine = [] if cam_id is None else [self.endpoint(cam_id)]
        others = [e for e in self.endpoints() if e not in mine]
        if self.security is None:
            return open_session(mine, others, self.allow_remote)
        identity, ids = self.security.identity(cam_id), [c.id for c in self.layout.cameras]
        identity.check_common_name(robot_name(self.site) if cam_id is None else camera_name(self.site, cam_id))
        return open_session(mine, others, self.allow_remote, identity.tls_config(),
                            with_map_updates(access_control(self.site, ids), self.site, ids))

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
    doc = read_toml(path, "layout")  # load_layout read it already: it exists and parses
    _refuse_unknown(path, doc, TOP_LEVEL, "the layout")
    for c in doc["camera"]:
        _refuse_unknown(path, c, CAMERA_KEYS, f"camera {c['id']}")
    net = _table(path, doc, "network")
    _refuse_unknown(path, net, {f.name for f in dataclasses.fields(NetworkOptions)}, "[network]")

    def network(key: str, kind: type) -> object:
        return typed(net, key, kind, default_of(NetworkOptions, key), f"{path}: [network]")

    allow_remote = network("allow_remote", bool)
    for cam in layout.cameras:
        if not cam.endpoint:
            raise InputError(f"{path}: camera {cam.id} has no endpoint")
        check_endpoint(cam.endpoint, allow_remote)
    if len(set(c.endpoint for c in layout.cameras)) != len(layout.cameras):
        raise InputError(f"{path}: two cameras share an endpoint")
    opts = _mapping(path, _table(path, doc, "mapping"))
    timeout = _positive(path, "timeout_ms", network("timeout_ms", float), MAX_TTL_MS) / 1000.0
    startup = _positive(path, "startup_timeout_s", network("startup_timeout_s", float), MAX_STARTUP_S)
    source = source_from_table(_table(path, doc, "source"), path.parent, path)
    return Deployment(path, layout, source, opts, timeout, startup, allow_remote, _security(path, doc, layout),
                      _live(path, _table(path, doc, "live")), _frames(path, doc))


def deployment_text(layout: Layout, source: Source, where: Path) -> str:
    """A deployment file for `layout` over `source`, to be written at `where` (the source's path is
    relative to it where it can be, as `load_deployment` reads it); [mapping] and [network] keep the defaults,
    written out so that they are seen and can be edited."""
    table = {"kind": source.kind}
    if source.path is not None:  # relative when it sits under the file's folder, so the two move together
        full, base = source.path.resolve(), where.resolve().parent
        table["path"] = str(full.relative_to(base)) if full.is_relative_to(base) else str(full)
    if source.kind == "builtin":
        g = source.grid
        table.update(seed=source.seed, rendered=source.rendered, rows=g.rows, cols=g.cols, view=list(g.view),
                     overlap=g.overlap)
    if source.kind == "movingai":
        table["cell_px"] = source.cell_px
    m, n = MappingOptions(), NetworkOptions()
    tables = {"source": table,
              "mapping": {"epochs": m.epochs, "max_nodes": m.params.max_nodes, "seed": m.seed, "clearance": m.clearance},
              "network": {"timeout_ms": n.timeout_ms, "startup_timeout_s": n.startup_timeout_s,
                          "allow_remote": n.allow_remote}}
    lines = [f"[{name}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in t.items()) for name, t in tables.items()]
    return dump_layout(layout) + "\n" + "\n".join(lines)


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string
    return str(value)


def _mapping(path: Path, table: dict) -> MappingOptions:
    """The [mapping] table: any MappingOptions field of a plain type, and the GNG's max_nodes."""
    where = f"{path}: [mapping]"
    kinds = {"int": int, "float": float, "bool": bool}
    fields = {f.name: kinds[f.type.split("|")[0].strip()] for f in dataclasses.fields(MappingOptions) if f.name != "params"}
    _refuse_unknown(path, table, set(fields) | {"max_nodes"}, "[mapping]")
    opts = {k: typed(table, k, fields[k], None, where) for k in table if k != "max_nodes"}
    max_nodes = typed(table, "max_nodes", int, default_of(GngParams, "max_nodes"), where)
    return MappingOptions(**{k: float(v) if fields[k] is float else v for k, v in opts.items()},
                          params=GngParams(max_nodes=max_nodes))


def _refuse_unknown(path: Path, table: dict, known: set[str], where: str) -> None:
    unknown = sorted(set(table) - known)
    if unknown:
        raise InputError(f"{path}: {where} has no key {unknown[0]!r} (keys: {', '.join(sorted(known))})")


def _live(path: Path, table: dict) -> LiveOptions:
    """The [live] table: every key a LiveOptions field of its type (checked there as in simulate)."""
    fields = {f.name: f.type for f in dataclasses.fields(LiveOptions)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise InputError(f"{path}: [live] has no key {unknown[0]!r} (keys: {', '.join(fields)})")
    kinds = {"float": float, "int": int}
    return LiveOptions(**{k: typed(table, k, kinds[fields[k]], None, f"{path}: [live]") for k in table})


def _frames(path: Path, doc: dict) -> dict[int, Path]:
    out = {}
    for c in doc["camera"]:
        name = typed(c, "frames", str, None, f"{path}: camera {c['id']}")
        if name is not None:
            out[int(c["id"])] = Path(name) if Path(name).is_absolute() else path.parent / name
    return out


def _table(path: Path, doc: dict, name: str) -> dict:
    table = doc.get(name, {})
    if not isinstance(table, dict):
        raise InputError(f"{path}: [{name}] must be a table")
    return table


def _positive(path: Path, key: str, value: float, limit: float) -> float:
    if not math.isfinite(value) or not 0 < value <= limit:
        raise InputError(f"{path}: [network] {key} must be a positive finite number up to {limit:g}, not {value!r}")
    return float(value)


def _security(path: Path, doc: dict, layout: Layout) -> Security | None:
    """The [tls] files, or None for a plain-TCP site; a site is all TLS or all plain."""
    schemes = {c.endpoint.split("/", 1)[0] for c in layout.cameras}
    tls = _table(path, doc, "tls")
    if schemes == {"tcp"}:
        if tls:
            raise InputError(f"{path}: [tls] is given but the endpoints are tcp/ (make them tls/)")
        return None
    if schemes != {"tls"}:
        raise InputError(f"{path}: endpoints mix tcp/ and tls/; a site is all one or the other")
    if not tls:
        raise InputError(f"{path}: tls/ endpoints need a [tls] table (make the files with `network certs`)")

    def file(table: dict, where: str, key: str) -> Path:
        name = typed(table, key, str, None, f"{path}: {where}")
        if name is None:
            raise InputError(f"{path}: {where} needs {key} (a file made by `network certs`)")
        p = Path(name) if Path(name).is_absolute() else path.parent / name
        if not p.is_file():
            raise InputError(f"{path}: {where} {key} {str(p)!r} is not a file")
        return p

    cams = {int(c["id"]): (file(c, f"camera {c['id']}", "certificate"), file(c, f"camera {c['id']}", "key"))
            for c in doc["camera"]}
    return Security(file(tls, "tls", "ca"), cams, (file(tls, "tls", "robot_certificate"), file(tls, "tls", "robot_key")))
