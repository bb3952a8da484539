"""Faults with real camera processes: a hung camera (SIGSTOP) is routed around within the request
timeout while queries that do not need it keep their speed; `network down` signals only its cameras."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from netutil import free_ports

from discmahn.cli import build_parser, main
from discmahn.errors import DiscmahnError, NetworkError, PlanningError
from discmahn.network.deploy import load_deployment
from discmahn.network.manage import network_down, network_up, observer, plan_request, read_pids, run_dir
from discmahn.network.messages import ROBOT
from discmahn.network.transport import ZenohLink

HUNG = 1  # top right of the 2x2 grid
SCHED_SLACK_S = 0.05  # scheduling noise allowed on a loaded 2-core machine; a timeout wait is 0.5 s


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    lines = [f'site = "f{os.getpid()}"', "[map]", "width = 1260", "height = 940", "[source]", 'kind = "builtin"',
             "seed = 0", "rows = 2", "cols = 2", "[mapping]", "epochs = 3", "[network]", "timeout_ms = 500",
             "startup_timeout_s = 240"]
    rects = {0: (0, 0), 1: (620, 0), 2: (0, 460), 3: (620, 460)}
    nbrs = {0: [1, 2], 1: [0, 3], 2: [0, 3], 3: [1, 2]}
    for (cid, (x0, y0)), port in zip(rects.items(), free_ports(4)):
        lines += ["[[camera]]", f"id = {cid}", f"rect = [{x0}, {y0}, 640, 480]", f"neighbours = {nbrs[cid]}",
                  f'endpoint = "tcp/127.0.0.1:{port}"']
    path = root / "grid.toml"
    path.write_text("\n".join(lines) + "\n")
    dep = load_deployment(path)
    folder = run_dir(dep, str(root / "run"))
    network_up(dep, folder)
    yield dep, folder
    for pid in read_pids(folder).values():
        os.kill(pid, signal.SIGCONT)
    network_down(dep, folder)


def _queries(dep, n: int, seed: int, seen_by: set[int]) -> list:
    """Start-goal pairs whose ends only cameras in `seen_by` see."""
    parent = dep.parent()
    free = {c.id: dep.own_view(c.id) for c in dep.layout.cameras}
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        pair = []
        for _ in range(2):
            cam = int(rng.choice(sorted(seen_by)))
            ys, xs = np.nonzero(free[cam])
            k = int(rng.integers(len(xs)))
            x0, y0 = dep.layout.camera(cam).rect[:2]
            pair.append((float(xs[k] + x0), float(ys[k] + y0)))
        if all(set(parent.cameras_seeing(*p)) <= seen_by for p in pair):
            out.append(tuple(pair))
    return out


def _overlap_starts(dep, n: int, seed: int) -> list[tuple[float, float]]:
    """Free points that cameras 0 and HUNG both see, HUNG first: a robot there asks HUNG."""
    parent = dep.parent()
    free0 = dep.own_view(0)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x, y = float(rng.integers(621, 640)), float(rng.integers(0, 440))
        if free0[int(y), int(x)] and parent.cameras_seeing(x, y) == [HUNG, 0]:
            out.append((x, y))
    return out


def _ask(link, parent, query) -> tuple[float, dict | DiscmahnError]:
    """Seconds and answer of one query, asked as `robot` asks (session and tracker in `link`)."""
    session, peers, dep = link
    t0 = time.perf_counter()
    try:
        reply = plan_request(session, dep, peers, *query, "dastar")
    except DiscmahnError as exc:
        reply = exc
    return time.perf_counter() - t0, reply


def _who_sees_whom(session, dep, peers, folder) -> str:
    """What every camera and this observer believe, and the end of each camera's log: the
    evidence for a camera that is not used again after it resumes."""
    link = ZenohLink(session, dep.site, asker=ROBOT, timeout=1.0)
    lines = [f"observer: alive {sorted(peers.alive())}, suspects {sorted(peers.suspects())}"]
    for cam in dep.layout.cameras:
        try:
            lines.append(f"camera {cam.id} sees {link.request(cam.id, 'ping', {})['sees']}")
        except DiscmahnError as exc:
            lines.append(f"camera {cam.id}: {exc}")
        lines += (folder / f"cam{cam.id}.log").read_text().splitlines()[-6:]
    return "\n".join(lines)


def test_a_hung_camera_is_routed_around_within_a_second(grid, capsys):
    dep, folder = grid
    parent = dep.parent()
    avoid = _queries(dep, 15, 1, {2, 3})  # the bottom row: never needs camera 1
    starts = [q[0] for q in _queries(dep, 6, 2, {0})]
    need = list(zip(starts, [q[1] for q in _queries(dep, 6, 3, {HUNG})]))  # from camera 0 into camera 1
    across = list(zip(starts, [q[1] for q in _queries(dep, 6, 4, {3})]))  # from camera 0 to camera 3
    # asked of HUNG first, then (once the robot gave up on it) of camera 0, which must not wait on it again
    handover = list(zip(_overlap_starts(dep, 6, 5), [q[1] for q in _queries(dep, 6, 6, {2})]))
    session, peers = observer(dep)
    try:
        assert peers.wait_for(lambda alive: len(alive) == 4, 10.0)
        link = (session, peers, dep)
        for q in avoid:
            _ask(link, parent, q)  # warm up every camera's caches
        healthy = [_ask(link, parent, q) for q in avoid]
        assert all(isinstance(r, dict) for _, r in healthy)
        need = [q for q in need if isinstance(_ask(link, parent, q)[1], dict)][:3]
        across = [q for q in across if isinstance(_ask(link, parent, q)[1], dict)][:3]
        handover = [q for q in handover if isinstance(_ask(link, parent, q)[1], dict)][:3]
        assert need and across and handover
        os.kill(read_pids(folder)[HUNG], signal.SIGSTOP)
        try:
            for q in handover:  # the first one waits out the timeout once, then is planned without HUNG
                took, reply = _ask(link, parent, q)
                assert isinstance(reply, dict) and HUNG not in reply["cameras"] and took < 1.0, (took, reply)
            for q in need:  # told that HUNG is suspected, camera 0 answers at once
                took, reply = _ask(link, parent, q)
                assert isinstance(reply, (NetworkError, PlanningError)) and "unreachable" in str(reply), reply
                assert took < 1.0, f"a query needing the hung camera took {took:.2f} s"
            for q in across:  # rerouted through camera 2
                took, reply = _ask(link, parent, q)
                assert isinstance(reply, dict) and HUNG not in reply["cameras"] and took < 1.0, (took, reply)
            hung = [_ask(link, parent, q) for q in avoid]
            assert [r["path"] for _, r in hung] == [r["path"] for _, r in healthy]
            p99 = {name: float(np.percentile([t for t, _ in runs], 99)) for name, runs in
                   (("healthy", healthy), ("hung", hung))}
            # p99 of 15 queries is their slowest; a few-ms queries' slowest doubles with one scheduler
            # hiccup on a shared machine (CI saw 8 -> 16 ms). A query that waited on the hung camera
            # would take its 500 ms timeout, so the allowance of SCHED_SLACK_S cannot hide one.
            assert p99["hung"] <= 2 * p99["healthy"] + SCHED_SLACK_S, p99
            build_parser()  # the command modules' imports are not what this times
            t0 = time.monotonic()
            assert main(["network", "status", "--layout", str(dep.path), "--run-dir", str(folder)]) == 0
            assert time.monotonic() - t0 < 3.0
        finally:
            os.kill(read_pids(folder)[HUNG], signal.SIGCONT)
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:  # it answers again, so it is used again
            _, reply = _ask(link, parent, need[0])
            if isinstance(reply, dict):
                break
            time.sleep(0.5)
        assert isinstance(reply, dict) and HUNG in reply["cameras"], (reply, _who_sees_whom(session, dep, peers, folder))
    finally:
        peers.close()
        session.close()
    print(f"\np99 healthy {p99['healthy'] * 1000:.1f} ms, with camera {HUNG} hung {p99['hung'] * 1000:.1f} ms")


def test_down_signals_only_its_own_cameras(grid, tmp_path):
    dep, _ = grid
    folder = tmp_path / "run"
    folder.mkdir()
    bystander = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (folder / "cam0.pid").write_text(str(bystander.pid))  # a stale file of the old format
        (folder / "cam1.pid").write_text(f"{bystander.pid} 12345")  # the right pid, another start time
        with open(f"/proc/{bystander.pid}/stat") as f:
            started = f.read().rsplit(")", 1)[1].split()[19]
        (folder / "cam2.pid").write_text(f"{bystander.pid} {started}")  # same process, not a camera
        assert network_down(dep, folder, grace_s=0.5) == []
        assert bystander.poll() is None, "network down signalled a process that is not its camera"
        assert not list(folder.glob("cam*.pid"))
    finally:
        bystander.kill()
        bystander.wait()
