"""The camera network with real processes on loopback: same answers as in-process, faults, restarts."""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from netutil import write_deployment

from discmahn.cli import main
from discmahn.errors import DiscmahnError, NetworkError, PlanningError
from discmahn.layout import builtin_layout, grid_layout
from discmahn.mapping import build_camera_graphs
from discmahn.sources import compose
from discmahn.network.deploy import load_deployment
from discmahn.network.manage import network_down, network_up, observer, read_pids, robot_query, run_dir
from discmahn.planning.planners import Planners


def write_layout(path: Path, layout, source: str, epochs: int = 4) -> Path:
    tables = (f"[source]\n{source}\n\n[mapping]\nepochs = {epochs}\n\n"
              "[network]\ntimeout_ms = 500\nstartup_timeout_s = 240")
    return write_deployment(path, layout, f"t{os.getpid()}{path.parent.name[-6:]}", tables)


@pytest.fixture(scope="module")
def builtin_net(tmp_path_factory):
    path = write_layout(tmp_path_factory.mktemp("net") / "builtin.toml", builtin_layout(),
                        'kind = "builtin"\nseed = 0')
    dep = load_deployment(path)
    folder = run_dir(dep, str(path.parent / "run"))
    network_up(dep, folder)
    yield dep, folder
    network_down(dep, folder)
    assert not any(_alive(p) for p in read_pids(folder).values())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


def _in_process(dep) -> tuple[Planners, np.ndarray]:
    views = {c.id: dep.own_view(c.id) for c in dep.layout.cameras}
    graphs, _, _ = build_camera_graphs(views, dep.layout, dep.mapping)
    return Planners.from_cameras(graphs), compose(views, dep.layout)


def _queries(free: np.ndarray, n: int, seed: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    ys, xs = np.nonzero(free)
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(xs), size=(n, 2))
    return [((float(xs[a]), float(ys[a])), (float(xs[b]), float(ys[b]))) for a, b in pick]


def _outcome(fn):
    try:
        return fn()
    except DiscmahnError as exc:
        return type(exc).__name__


def _compare(dep, n: int, seed: int, extra: tuple = ()) -> int:
    planners, free = _in_process(dep)
    same = 0
    for start, goal in list(extra) + _queries(free, n, seed):
        for name in ("dastar", "greedy", "cached"):
            local = _outcome(lambda: planners.plan(name, start, goal))
            remote = _outcome(lambda: robot_query(dep, start, goal, name))
            if isinstance(local, str):
                assert remote == local, (name, start, goal)
                continue
            assert not isinstance(remote, str), (name, start, goal, remote)
            np.testing.assert_allclose(np.array(remote["path"]), local.points, rtol=0, atol=1e-9)
            assert remote["requests"] == local.requests and remote["cameras"] == local.cameras
            same += 1
    return same


def test_up_returns_once_every_camera_sees_every_peer(builtin_net):
    """A camera planning before it sees a peer would route around it: `up` waits for the full mesh."""
    from discmahn.network.transport import ZenohLink

    dep, _ = builtin_net
    session, peers = observer(dep)
    try:
        assert peers.wait_for(lambda alive: len(alive) == 9, 5.0)
        link = ZenohLink(session, dep.site, asker=-1, peers=peers)
        assert all(link.request(cam, "ping", {})["sees"] == list(range(9)) for cam in range(9))
        assert set(link.request(0, "ping", {})) == {"id", "ready", "sees"}  # no process id for strangers
    finally:
        peers.close()
        session.close()


def test_networked_planners_match_in_process_on_builtin(builtin_net):
    dep, _ = builtin_net
    # a start in the overlap of cameras 2 and 5, nearer 5's centre, with a goal only camera 2 sees:
    # the robot must ask the camera the planner asks from (2), or the request counts differ
    overlap_start = (((1556.0, 473.0), (1711.0, 374.0)),)
    assert _compare(dep, 6, seed=1, extra=overlap_start) >= 15


def test_networked_planners_match_in_process_on_a_real_map(tmp_path, shared_dir):
    mapfile = shared_dir / "movingai" / "room-64-64-8.map"
    layout = grid_layout((512, 512), 2, 2)
    path = write_layout(tmp_path / "room.toml", layout, f'kind = "movingai"\npath = "{mapfile}"\ncell_px = 8', 6)
    dep = load_deployment(path)
    folder = run_dir(dep, str(tmp_path / "run"))
    try:
        network_up(dep, folder)
        assert _compare(dep, 5, seed=2) >= 9
    finally:
        network_down(dep, folder)


def test_killed_camera_is_noticed_routed_around_and_rejoins(builtin_net):
    dep, folder = builtin_net
    free = compose({c.id: dep.own_view(c.id) for c in dep.layout.cameras}, dep.layout)
    start, goal = _nearest_free(free, (100.0, 60.0)), _nearest_free(free, (1800.0, 1340.0))  # camera 0 to 8
    before = robot_query(dep, start, goal, "dastar")
    session, peers = observer(dep)
    try:
        assert peers.wait_for(lambda alive: len(alive) == 9, 5.0)
        victim = 4 if 4 in before["cameras"] else before["cameras"][1]
        os.kill(read_pids(folder)[victim], signal.SIGKILL)
        t0 = time.monotonic()
        assert peers.wait_for(lambda alive: victim not in alive, 1.0), "death not noticed within 1 s"
        noticed = time.monotonic() - t0
        around = robot_query(dep, start, goal, "dastar")
        assert victim not in around["cameras"] and around["length"] >= before["length"] - 1e-9
        inside = dep.layout.camera(victim).rect
        centre = (inside[0] + inside[2] / 2, inside[1] + inside[3] / 2)
        with pytest.raises((NetworkError, PlanningError), match=f"camera {victim} is unreachable"):
            robot_query(dep, start, _free_near(dep, victim, centre), "dastar")
        network_up(dep, folder)  # starts only the missing camera
        assert peers.wait_for(lambda alive: victim in alive, 3.0), "restart not seen (retry period is 1 s)"
        again = robot_query(dep, start, goal, "dastar")
        assert again["path"] == before["path"] and again["requests"] == before["requests"]
    finally:
        peers.close()
        session.close()
    print(f"\ncamera {victim} killed: noticed in {noticed * 1000:.0f} ms")


def _nearest_free(free: np.ndarray, xy: tuple[float, float]) -> tuple[float, float]:
    ys, xs = np.nonzero(free)
    k = int(np.argmin((xs - xy[0]) ** 2 + (ys - xy[1]) ** 2))
    return float(xs[k]), float(ys[k])


def _free_near(dep, cam: int, xy: tuple[float, float]) -> tuple[float, float]:
    """A free pixel seen only by camera `cam`, nearest to xy."""
    view = dep.own_view(cam)
    x0, y0, w, h = dep.layout.camera(cam).rect
    ys, xs = np.nonzero(view[30:-30, 30:-30])
    k = int(np.argmin((xs + 30 + x0 - xy[0]) ** 2 + (ys + 30 + y0 - xy[1]) ** 2))
    return float(xs[k] + 30 + x0), float(ys[k] + 30 + y0)


def test_camera_process_survives_malformed_messages(builtin_net):
    import zenoh

    from discmahn.network.messages import decode_reply
    from discmahn.network.transport import ZenohLink, rpc_key

    dep, _ = builtin_net
    session, peers = observer(dep)
    try:
        peers.wait_for(lambda alive: 0 in alive, 5.0)
        for junk in (b"{not json", b'{"v": 1, "kind": "plan", "from": 0, "payload": {"start": "x"}}', b"z" * (2 << 20)):
            got = [r for r in session.get(rpc_key(dep.site, 0, -1), payload=junk, timeout=2.0,
                                          consolidation=zenoh.ConsolidationMode.NONE) if r.ok]
            assert got and "error" in decode_reply(got[0].ok.payload.to_bytes())
        link = ZenohLink(session, dep.site, asker=-1, peers=peers)
        assert link.request(0, "ping", {})["ready"] is True
    finally:
        peers.close()
        session.close()


def test_concurrent_robots_get_every_answer_right(builtin_net):
    from discmahn.bench.network import hammer, reference

    dep, _ = builtin_net
    queries, answers, _, _ = reference(dep, 12, seed=5, planner="dastar")
    figures = hammer(dep, queries, answers, total=96, clients=12, planner="dastar", bar=None)
    assert figures["lost"] == 0 and figures["wrong"] == 0 and figures["requests"] == 96


def test_robot_cli_and_bad_input(builtin_net, capsys):
    dep, _ = builtin_net
    assert main(["robot", "--layout", str(dep.path), "--at", "30,30", "--to", "1840,1360", "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"path", "length", "cameras", "requests"} and doc["cameras"][0] == 0
    assert main(["robot", "--layout", str(dep.path), "--at", "1,1", "--to", "1840,1360"]) == 2
    assert "obstacle" in capsys.readouterr().err
    assert main(["robot", "--layout", str(dep.path), "--at=-50,60", "--to", "1840,1360"]) == 2
    assert "outside" in capsys.readouterr().err


def test_bench_faults_hung_and_flooded(builtin_net):
    """Last in this module: it stops and floods a camera of the shared network (and resumes it)."""
    from discmahn.bench.network import faults, reference

    dep, folder = builtin_net
    queries, _, _, cameras = reference(dep, 40, seed=6, planner="dastar")
    row = faults(dep, folder, queries, cameras, "dastar", flood=300)
    assert row["other_queries"] >= 10 and row["needing_queries"] >= 1
    assert 0 < row["needing_max_ms"] < 1000  # a rerouted path or a clear error within 1 s
    for name in ("healthy", "hung", "flooded"):
        assert 0 < row[f"{name}_p50_ms"] <= row[f"{name}_p99_ms"]
    print(f"\nbench faults: {row}")
