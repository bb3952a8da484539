"""Identity on a TLS site, with real camera processes and real impostor processes on loopback:
a peer without a certificate from the site's CA cannot join, one with a robot certificate cannot
answer for a camera or declare its liveliness, and a camera's `from` is what its key proves."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from netutil import free_ports
import zenoh

from discmahn.cli import main
from discmahn.errors import InputError, NetworkError, PlanningError
from discmahn.network.deploy import load_deployment
from discmahn.network.manage import network_down, network_up, observer, read_pids, robot_query, run_dir
from discmahn.network.messages import ACK, ROBOT, decode_reply, encode_map, encode_request
from discmahn.network.security import Identity, make_certificates
from discmahn.network.transport import ZenohLink, map_key, rpc_key

IMPOSTOR = Path(__file__).with_name("net_impostor.py")


def _layout_text(site: str, ports: list[int], tls: str = "", cams: str = "") -> str:
    body = [f'site = "{site}"', "[map]", "width = 1260", "height = 480", "[source]", 'kind = "builtin"',
            "seed = 0", "rows = 1", "cols = 2", "[mapping]", "epochs = 3", "[network]", "timeout_ms = 500",
            "startup_timeout_s = 150", tls]
    for cid, (x0, port) in enumerate(zip((0, 620), ports)):
        body += ["[[camera]]", f"id = {cid}", f"rect = [{x0}, 0, 640, 480]", f"neighbours = [{1 - cid}]",
                 f'endpoint = "tls/127.0.0.1:{port}"', cams.format(i=cid)]
    return "\n".join(body) + "\n"


@pytest.fixture(scope="module")
def tls_net(tmp_path_factory):
    root = tmp_path_factory.mktemp("tls")
    site = f"s{os.getpid()}"
    plain = root / "plain.toml"
    plain.write_text(_layout_text(site, free_ports(2)).replace("tls/", "tcp/"))
    assert main(["network", "certs", "--layout", str(plain), "--out", str(root / "certs")]) == 0
    path = root / "site.toml"
    tls = '[tls]\nca = "certs/ca.pem"\nrobot_certificate = "certs/robot.pem"\nrobot_key = "certs/robot.key"'
    path.write_text(_layout_text(site, free_ports(2), tls, 'certificate = "certs/cam{i}.pem"\nkey = "certs/cam{i}.key"'))
    dep = load_deployment(path)
    folder = run_dir(dep, str(root / "run"))
    network_up(dep, folder)
    yield dep, folder, root
    network_down(dep, folder)


def _impostor(dep, cam: int, tls: dict | None, listen: list[str], scheme: str = "tls") -> subprocess.Popen:
    spec = {"site": dep.site, "cam": cam, "listen": listen, "tls": tls, "seconds": 60,
            "connect": [e.replace("tls/", f"{scheme}/") for e in dep.endpoints() if e not in listen]}
    return subprocess.Popen([sys.executable, str(IMPOSTOR), json.dumps(spec)], stdout=subprocess.PIPE, text=True)


def _report(proc: subprocess.Popen) -> dict:
    line = proc.stdout.readline()
    assert line, "the impostor process died"
    return json.loads(line)


def _stop(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait(timeout=10)


def _free_point(dep, cam: int, near: tuple[float, float]) -> tuple[float, float]:
    view = dep.own_view(cam)
    x0, y0 = dep.layout.camera(cam).rect[:2]
    ys, xs = np.nonzero(view)
    k = int(np.argmin((xs + x0 - near[0]) ** 2 + (ys + y0 - near[1]) ** 2))
    return float(xs[k] + x0), float(ys[k] + y0)


def test_a_peer_without_a_site_certificate_cannot_join(tls_net):
    dep, _, root = tls_net
    foreign = make_certificates(dep.site, {0: None, 1: None}, root / "foreign")  # same names, another CA
    other_ca = Identity(foreign["ca"], foreign["cam1"], root / "foreign" / "cam1.key").tls_config()
    for tls, scheme in ((other_ca, "tls"), (None, "tcp")):
        proc = _impostor(dep, 1, tls, [], scheme)
        try:
            assert _report(proc)["seen"] == [], "an impostor without a site certificate joined"
        finally:
            _stop(proc)


def test_a_robot_certificate_cannot_answer_for_a_camera(tls_net):
    dep, _, root = tls_net
    start, goal = _free_point(dep, 0, (40, 40)), _free_point(dep, 1, (1200, 440))
    before = robot_query(dep, start, goal, "dastar")
    robot = dep.security.identity(None).tls_config()
    proc = _impostor(dep, 1, robot, [f"tls/127.0.0.1:{free_ports(1)[0]}"])
    try:
        assert _report(proc)["seen"] == [0]  # it joined (its own claim aside): a robot may watch and ask
        session, peers = observer(dep)
        try:
            assert peers.wait_for(lambda alive: alive == {0, 1}, 5.0)
            ask = encode_request("ping", -1, {}, 2.0)
            for _ in range(5):  # every answer for camera 1 is camera 1's own
                replies = [decode_reply(r.ok.payload.to_bytes()) for r in
                           session.get(rpc_key(dep.site, 1, -1), payload=ask, timeout=2.0,
                                       consolidation=zenoh.ConsolidationMode.NONE)
                           if r.ok and r.ok.payload.to_bytes() != ACK]
                assert replies and all(r.get("id") == 1 for r in replies), replies
        finally:
            peers.close()
            session.close()
        for _ in range(5):  # and camera 0 asks camera 1, never the impostor
            again = robot_query(dep, start, goal, "dastar")
            assert again["path"] == before["path"] and again["requests"] == before["requests"]
    finally:
        _stop(proc)


def test_a_killed_camera_cannot_be_replaced_by_a_robot_certificate(tls_net, capsys):
    dep, folder, _ = tls_net
    start, goal = _free_point(dep, 0, (40, 40)), _free_point(dep, 1, (1200, 440))
    os.kill(read_pids(folder)[1], signal.SIGKILL)
    robot = dep.security.identity(None).tls_config()
    proc = _impostor(dep, 1, robot, [dep.endpoint(1)])  # takes camera 1's port and its name
    try:
        _report(proc)
        time.sleep(1.0)
        assert main(["network", "status", "--layout", str(dep.path), "--run-dir", str(folder)]) == 0
        assert "camera 1 down" in capsys.readouterr().out
        with pytest.raises((NetworkError, PlanningError), match="camera 1 is unreachable"):
            robot_query(dep, start, goal, "dastar")
    finally:
        _stop(proc)
    network_up(dep, folder)  # the real camera 1 again, for the tests after this one
    assert robot_query(dep, start, goal, "dastar")["cameras"] == [0, 1]


def test_a_camera_may_not_claim_another_askers_key(tls_net):
    """Camera 0's certificate may ask only on keys ending in from/0: a request on from/1 is dropped
    by access control before camera 1 sees it."""
    dep, _, _ = tls_net
    session = _camera_client(dep, 0)
    try:
        forged = encode_request("gateways", 1, {"neighbour": 1}, 1.0)
        assert not [r for r in session.get(rpc_key(dep.site, 1, 1), payload=forged, timeout=1.5) if r.ok]
        honest = ZenohLink(session, dep.site, 0, timeout=2.0)
        assert honest.request(1, "gateways", {"neighbour": 0})["gateways"]
    finally:
        session.close()


def _camera_client(dep, cam: int) -> zenoh.Session:
    """A session with camera `cam`'s identity that listens nowhere (the real camera keeps its port)."""
    from discmahn.network.security import access_control, with_map_updates
    from discmahn.network.transport import open_session

    identity, ids = dep.security.identity(cam), [c.id for c in dep.layout.cameras]
    return open_session([], dep.endpoints(), False, identity.tls_config(),
                        with_map_updates(access_control(dep.site, ids), dep.site, ids))


def test_a_certificate_for_someone_else_is_refused(tls_net, tmp_path):
    dep, _, root = tls_net
    text = dep.path.read_text().replace("certs/cam1.pem", "certs/cam0.pem").replace("certs/cam1.key", "certs/cam0.key")
    swapped = root / "swapped.toml"
    swapped.write_text(text)
    with pytest.raises(InputError, match="certificate is for 'cam-0"):
        load_deployment(swapped).open_session(1)


def test_only_camera_i_may_publish_camera_is_map_updates(tls_net):
    """A robot's certificate publishing on cam/1/map is dropped by access control; camera 1's own
    identity is heard there (so the check is not passing because nothing is heard at all)."""
    dep, _, _ = tls_net

    def update(version: int) -> bytes:
        return encode_map({"camera": 1, "version": version, "stamp": time.time_ns(), "links": [0]})

    def heard_by_camera_0() -> int:
        session, peers = observer(dep)
        try:
            peers.wait_for(lambda alive: 0 in alive, 2.0)
            maps = ZenohLink(session, dep.site, ROBOT, timeout=2.0).request(0, "map_state", {})["maps"]
            return next((m["version"] for m in maps if m["camera"] == 1), -1)
        finally:
            peers.close()
            session.close()

    for who, version in ((None, 1000), (1, 1001)):
        session, peers = observer(dep) if who is None else (_camera_client(dep, who), None)
        try:
            deadline = time.monotonic() + 4
            while time.monotonic() < deadline and heard_by_camera_0() != version:
                session.put(map_key(dep.site, 1), update(version))
                time.sleep(0.3)
        finally:
            if peers is not None:
                peers.close()
            session.close()
        assert (heard_by_camera_0() == version) == (who == 1), who
