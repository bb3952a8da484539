"""Outputs robots already read: the nav2 route-server GeoJSON and the map_server YAML + PGM, read
back with the standard library and the project's own ROS reader and compared with graph.json."""
from __future__ import annotations

import json

import numpy as np

from discmahn.cli import main
from discmahn.graphfile import MapFrame, read_graphs
from discmahn.occupancy import load_ros_map


def _read_route_graph(path):
    doc = json.loads(path.read_text())
    nodes = {f["properties"]["id"]: f for f in doc["features"] if f["geometry"]["type"] == "Point"}
    edges = [f["properties"] for f in doc["features"] if f["geometry"]["type"] == "MultiLineString"]
    return doc, nodes, edges


def _check_outputs(out, frame_units):
    free, graphs, doc = read_graphs(out)
    route, nodes, edges = _read_route_graph(out / "route_graph.geojson")
    assert route["properties"]["units"] == frame_units
    ids = [f["properties"]["id"] for f in route["features"]]
    assert len(ids) == len(set(ids))  # the route server needs ids unique across nodes and edges
    frame = MapFrame(free.shape[0], route["properties"]["resolution"], tuple(route["properties"]["origin"]))
    points = {tuple(np.round(frame.pixel(*n["geometry"]["coordinates"]), 6)) for n in nodes.values()}
    expected = {tuple(np.round(w, 6)) for g in graphs for w in g.waypoints}
    expected |= {tuple(np.round(tp.point, 6)) for g in graphs for tp in g.transition_points}
    assert points == expected
    n_edges = sum(len(g.edges) + sum(len(tp.attached) for tp in g.transition_points) for g in graphs)
    assert len(edges) == 2 * n_edges  # both directions
    assert all(e["startid"] in nodes and e["endid"] in nodes for e in edges)
    ros = load_ros_map(out / "map.yaml")
    assert np.array_equal(ros.free, free)
    assert ros.resolution == frame.resolution and tuple(ros.origin) == frame.origin
    return doc


def test_ros_map_outputs_in_metres(tmp_path, shared_dir):
    yaml = shared_dir / "rosmaps" / "nav2_turtlebot3_world" / "turtlebot3_world.yaml"
    out = tmp_path / "tb3"
    assert main(["map", "--ros-map", str(yaml), "--grid", "1x2", "--epochs", "2", "--out", str(out), "--quiet"]) == 0
    _check_outputs(out, "m")
    source = load_ros_map(yaml)
    assert load_ros_map(out / "map.yaml").origin == source.origin


def test_pixel_sources_state_their_scale(tmp_path, shared_dir):
    out = tmp_path / "maze"
    assert main(["map", "--movingai", str(shared_dir / "movingai" / "maze-32-32-4.map"), "--cell-px", "4",
                 "--grid", "2x2", "--epochs", "2", "--out", str(out), "--quiet"]) == 0
    _check_outputs(out, "px")
