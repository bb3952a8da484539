"""The map a run leaves behind: graph.json and the files beside it, written and read back.

graph.json (fields in the README) is what `plan` and the tools read; beside it go the occupancy
PNG, one GraphML per camera, map.png, and two files robots already read: the waypoint graph in
the GeoJSON format of nav2's route server (`route_graph.geojson`) and the occupancy as a
map_server YAML + PGM (`map.yaml`, `map.pgm`). Equal inputs give byte-identical files.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from discmahn.errors import InputError
from discmahn.gateways import Transition
from discmahn.occupancy import RosMap
from discmahn.sources import crop
from discmahn.waypoints import CameraGraph, TransitionPoint, to_networkx

GRAPH_VERSION = 2  # 2: the clearance and the occupancy the planners use (planning.png)
# map_server's usual thresholds; the PGM holds only 0 (occupied) and 254 (free), so they only
# need to separate those two
MAP_FREE_THRESH, MAP_OCCUPIED_THRESH = 0.25, 0.65


@dataclass(frozen=True)
class MapFrame:
    """The map frame of map.yaml, which route_graph.geojson shares: x right, y up, from the origin
    of the bottom-left pixel's corner. A ROS source keeps its resolution (m/px) and origin, so the
    graph is in metres where the robots already localise; any other source is in pixels
    (resolution 1, origin 0), the scale stated in the files."""

    height: int  # pixels, to flip the rows (y down) into the map frame (y up)
    resolution: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    units: str = "px"

    @classmethod
    def of(cls, ros: RosMap | None, height: int) -> "MapFrame":
        if ros is None:
            return cls(height)
        return cls(height, ros.resolution, tuple(float(v) for v in ros.origin), "m")

    def point(self, x: float, y: float) -> list[float]:
        """Map-frame coordinates of the global pixel point (x, y), pixel centres on integers."""
        return [self.origin[0] + (x + 0.5) * self.resolution, self.origin[1] + (self.height - y - 0.5) * self.resolution]

    def pixel(self, mx: float, my: float) -> tuple[float, float]:
        """The inverse of `point`."""
        return (mx - self.origin[0]) / self.resolution - 0.5, self.height - 0.5 - (my - self.origin[1]) / self.resolution


def graph_document(graphs: list[CameraGraph], transitions: dict, stats: list[dict], meta: dict) -> dict:
    """The graph.json document (see the README for its fields)."""
    cams = []
    for g, s in zip(graphs, stats):
        cams.append({
            "id": g.id,
            "subview": list(g.subview),
            "neighbours": g.neighbours,
            "waypoints": g.waypoints.tolist(),
            "edges": g.edges.tolist(),
            "transition_points": [
                {"neighbour": tp.neighbour, "point": list(tp.point), "key": tp.key, "attached": tp.attached}
                for tp in g.transition_points
            ],
            "graphml": f"camera_{g.id}.graphml",
            "stats": s,
        })
    trans = [
        {"key": t.key, "cameras": [t.a, t.b], "region": list(t.region), "point": list(t.point)}
        for ts in transitions.values() for t in ts
    ]
    clearance = meta.get("options", {}).get("clearance", 0.0)
    return {"version": GRAPH_VERSION, "clearance": clearance, **meta, "cameras": cams, "transitions": trans}


def planning_occupancy(graphs: list[CameraGraph], shape: tuple[int, int]) -> np.ndarray:
    """The global mask the planners use: free where every camera seeing the pixel keeps it free
    once its obstacles grew by the clearance (each CameraGraph holds that view)."""
    free = np.ones(shape, dtype=bool)
    seen = np.zeros(shape, dtype=bool)
    for g in graphs:
        x0, y0, w, h = g.subview
        free[y0 : y0 + h, x0 : x0 + w] &= g.free
        seen[y0 : y0 + h, x0 : x0 + w] = True
    return free & seen


def write_outputs(out: Path, free: np.ndarray, graphs: list[CameraGraph], transitions: dict[tuple[int, int], list[Transition]],
                  stats: list[dict], meta: dict, frame: MapFrame) -> Path:
    """Every output file into the folder `out` (a fresh one: see outputs.fresh_folder)."""
    import networkx as nx

    from discmahn.plots import plot_map

    cv2.imwrite(str(out / "occupancy.png"), free.astype(np.uint8) * 255)
    cv2.imwrite(str(out / "planning.png"), planning_occupancy(graphs, free.shape).astype(np.uint8) * 255)
    doc = graph_document(graphs, transitions, stats,
                         {"occupancy": "occupancy.png", "planning_occupancy": "planning.png", **meta})
    path = out / "graph.json"
    path.write_text(json.dumps(doc, indent=1) + "\n")
    for g in graphs:
        nx.write_graphml(to_networkx(g), out / f"camera_{g.id}.graphml")
    (out / "route_graph.geojson").write_text(_feature_lines(route_graph(graphs, frame)))
    write_map_server(out, free, frame)
    plot_map(free, graphs, transitions, out / "map.png")
    return path


def route_graph(graphs: list[CameraGraph], frame: MapFrame) -> dict:
    """All cameras' graphs as one nav2 route-server graph (GeoJSON FeatureCollection).

    Nodes are Point features with unique ids: every waypoint, then every transition point once
    (both cameras name it by the same key, so the route server crosses between views there).
    Edges are MultiLineString features naming `startid` and `endid`, one per direction, as the
    route server's edges are directional. Ids are unique across nodes and edges.
    """
    nodes, edges, tp_id = [], [], {}
    offsets = []
    for g in graphs:
        offsets.append(len(nodes))
        for x, y in g.waypoints:
            nodes.append((len(nodes), frame.point(x, y), {"camera": g.id}))
        for tp in g.transition_points:
            if tp.key not in tp_id:
                tp_id[tp.key] = len(nodes)
                nodes.append((len(nodes), frame.point(*tp.point), {"transition": tp.key}))
    for g, base in zip(graphs, offsets):
        pairs = [(base + int(i), base + int(j)) for i, j in g.edges]
        pairs += [(tp_id[tp.key], base + int(i)) for tp in g.transition_points for i in tp.attached]
        edges.extend(pairs)
    features = [{"type": "Feature", "properties": {"id": nid, "frame": "map", **extra},
                 "geometry": {"type": "Point", "coordinates": xy}} for nid, xy, extra in nodes]
    next_id = len(nodes)
    for a, b in edges:
        for s, e in ((a, b), (b, a)):
            features.append({"type": "Feature", "properties": {"id": next_id, "startid": s, "endid": e},
                             "geometry": {"type": "MultiLineString", "coordinates": [[nodes[s][1], nodes[e][1]]]}})
            next_id += 1
    return {"type": "FeatureCollection", "name": "graph",
            "properties": {"units": frame.units, "resolution": frame.resolution, "origin": list(frame.origin)},
            "features": features}


def _feature_lines(collection: dict) -> str:
    """GeoJSON with one feature per line: small, and still readable and diffable."""
    head = json.dumps({k: v for k, v in collection.items() if k != "features"})[:-1]
    body = ",\n".join(json.dumps(f) for f in collection["features"])
    return f'{head}, "features": [\n{body}\n]}}\n'



def write_map_server(out: Path, free: np.ndarray, frame: MapFrame) -> None:
    """The occupancy as map_server reads it: map.pgm (254 free, 0 occupied) and map.yaml."""
    cv2.imwrite(str(out / "map.pgm"), np.where(free, 254, 0).astype(np.uint8))
    origin = ", ".join(repr(float(v)) for v in frame.origin)
    (out / "map.yaml").write_text(
        f"image: map.pgm\nmode: trinary\nresolution: {frame.resolution!r}\norigin: [{origin}]\n"
        f"negate: 0\noccupied_thresh: {MAP_OCCUPIED_THRESH}\nfree_thresh: {MAP_FREE_THRESH}\n")


def read_graphs(path: str | Path) -> tuple[np.ndarray, list[CameraGraph], dict]:
    """graph.json back into CameraGraphs, with the occupancy the planners use: the obstacles
    grown by the clearance (`planning_occupancy`, planning.png), so snapping, path rebuilding and
    shortcutting keep the robot's distance."""
    path = Path(path)
    if path.is_dir():
        path = path / "graph.json"
    doc = _read_document(path)
    free = _mask_beside(path, doc, "planning_occupancy")
    try:
        graphs = [_camera(c, free) for c in doc["cameras"]]
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{path}: malformed graph.json ({type(exc).__name__}: {exc})") from None
    return free, graphs, doc


def read_raw_occupancy(path: str | Path, doc: dict) -> np.ndarray:
    """The occupancy as mapped, before the obstacles grew by the clearance (occupancy.png, named in
    `doc`, the graph.json `read_graphs` read), which tells a point on an obstacle from one only
    inside the clearance band around it."""
    path = Path(path)
    return _mask_beside(path / "graph.json" if path.is_dir() else path, doc, "occupancy")


def _mask_beside(path: Path, doc: dict, field: str) -> np.ndarray:
    """The free mask of the image graph.json names in `field` (a file beside it)."""
    name = doc.get(field)
    if not isinstance(name, str) or Path(name).name != name:
        raise InputError(f"{path}: '{field}' must name a file beside graph.json")
    img = cv2.imread(str(path.parent / name), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path.parent / name}: cannot read the occupancy image")
    return img > 127


def _read_document(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a readable graph.json ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: not a graph.json (a JSON object), got a JSON {type(doc).__name__}")
    if doc.get("version") != GRAPH_VERSION:
        raise InputError(f"{path}: graph.json version {doc.get('version')!r}, this program reads version "
                         f"{GRAPH_VERSION}: map the area again")
    return doc


def _camera(c: dict, free: np.ndarray) -> CameraGraph:
    rect = tuple(int(v) for v in c["subview"])
    if len(rect) != 4:
        raise ValueError(f"camera {c.get('id')}: subview must have 4 numbers")
    x0, y0, w, h = rect
    if x0 < 0 or y0 < 0 or w <= 0 or h <= 0 or x0 + w > free.shape[1] or y0 + h > free.shape[0]:
        raise ValueError(f"camera {c.get('id')}: subview {list(rect)} leaves the occupancy image")
    waypoints = np.array(c["waypoints"], dtype=np.float64).reshape(-1, 2)
    edges = np.array(c["edges"], dtype=np.int64).reshape(-1, 2)
    if not np.isfinite(waypoints).all():
        raise ValueError(f"camera {c.get('id')}: waypoints must be finite")
    if len(edges) and (edges.min() < 0 or edges.max() >= len(waypoints)):
        raise ValueError(f"camera {c.get('id')}: an edge names a waypoint that does not exist")
    tps = [TransitionPoint(str(t["key"]), int(t["neighbour"]), (float(t["point"][0]), float(t["point"][1])),
                           [int(i) for i in t.get("attached", [])]) for t in c["transition_points"]]
    return CameraGraph(int(c["id"]), rect, [int(n) for n in c["neighbours"]], waypoints, edges, tps,
                       crop(free, rect).copy())
