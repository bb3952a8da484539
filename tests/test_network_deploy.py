"""Deployment files: every [network], [mapping] and [tls] field type-checked, unknown keys refused, the loopback guard,
ports and timeouts; answers checked against what the asking camera knows."""
from __future__ import annotations

import numpy as np
import pytest

from discmahn.cli import main
from discmahn.errors import InputError
from discmahn.gateways import Transition
from discmahn.hierarchy import ParentGraph
from discmahn.network.answers import AnswerCheck
from discmahn.network.deploy import load_deployment
from discmahn.network.messages import MalformedMessage

BASE = """site = "lab"
[map]
width = 100
height = 100
[network]
{network}
[mapping]
{mapping}
[[camera]]
id = 0
rect = [0, 0, 60, 100]
endpoint = "{ep0}"
[[camera]]
id = 1
rect = [50, 0, 50, 100]
endpoint = "{ep1}"
"""


def _write(tmp_path, network: str = "", mapping: str = "", ep0: str = "tcp/127.0.0.1:17401",
           ep1: str = "tcp/127.0.0.1:17402"):
    path = tmp_path / "site.toml"
    path.write_text(BASE.format(network=network, mapping=mapping, ep0=ep0, ep1=ep1))
    return path


def test_a_plain_deployment_loads(tmp_path):
    dep = load_deployment(_write(tmp_path, "timeout_ms = 250\nallow_remote = false", "epochs = 3\nclearance = 2"))
    assert dep.timeout_s == 0.25 and dep.allow_remote is False and dep.security is None
    assert dep.mapping.epochs == 3 and dep.mapping.clearance == 2.0


def test_every_map_option_is_a_mapping_key(tmp_path):
    mapping = ("growth_rounds = 0\nsight_k = 4\ncorner_waypoints = false\ncorner_spacing = 5\nmax_nodes = 300\n"
               "gng_scale = 0.5")
    m = load_deployment(_write(tmp_path, "", mapping)).mapping
    assert (m.growth_rounds, m.sight_k, m.corner_waypoints, m.corner_spacing, m.params.max_nodes, m.gng_scale) == \
        (0, 4, False, 5, 300, 0.5)


@pytest.mark.parametrize("where, text, message", [
    ("mapping", "clearence = 6", r"\[mapping\] has no key 'clearence'"),
    ("mapping", "params = 3", r"\[mapping\] has no key 'params'"),
    ("network", "timout_ms = 900", r"\[network\] has no key 'timout_ms'"),
    ("top", "[mapp]\nepochs = 2", "the layout has no key 'mapp'"),
    ("camera", 'endpiont = "tcp/127.0.0.1:17409"', "camera 1 has no key 'endpiont'"),
])
def test_a_misspelt_key_is_refused_not_ignored(tmp_path, where, text, message):
    network, mapping = (text if where == "network" else ""), (text if where == "mapping" else "")
    path = _write(tmp_path, network, mapping)
    if where in ("top", "camera"):
        path.write_text(path.read_text() + text + "\n")  # the last [[camera]] table, or a new table
    with pytest.raises(InputError, match=message):
        load_deployment(path)


@pytest.mark.parametrize("network, mapping, endpoint, message", [
    ('allow_remote = "false"', "", "tcp/10.0.0.5:7447", "allow_remote must be true or false"),
    ("allow_remote = 0", "", "tcp/127.0.0.1:17403", "allow_remote must be true or false"),
    ("", "", "tcp/10.0.0.5:7447", "not on loopback"),
    ("timeout_ms = nan", "", "tcp/127.0.0.1:17403", "timeout_ms must be a positive finite"),
    ("timeout_ms = inf", "", "tcp/127.0.0.1:17403", "timeout_ms must be a positive finite"),
    ("timeout_ms = -5", "", "tcp/127.0.0.1:17403", "timeout_ms must be a positive finite"),
    ('timeout_ms = "500"', "", "tcp/127.0.0.1:17403", "timeout_ms must be a number"),
    ("timeout_ms = true", "", "tcp/127.0.0.1:17403", "timeout_ms must be a number"),
    ("startup_timeout_s = nan", "", "tcp/127.0.0.1:17403", "startup_timeout_s"),
    ("", 'epochs = "5"', "tcp/127.0.0.1:17403", "epochs must be an integer"),
    ("", "epochs = 5.5", "tcp/127.0.0.1:17403", "epochs must be an integer"),
    ("", "seed = true", "tcp/127.0.0.1:17403", "seed must be an integer"),
    ("", 'clearance = "2"', "tcp/127.0.0.1:17403", "clearance must be a number"),
    ("", "", "tcp/127.0.0.1:99999", "port"),
    ("", "", "tcp/127.0.0.1:0", "port"),
    ("", "", "tls/127.0.0.1:17403", "mix tcp/ and tls/"),
    ("", "", "tcp/127.0.0.1:17401", "share an endpoint"),
])
def test_bad_deployment_fields(tmp_path, network, mapping, endpoint, message):
    with pytest.raises(InputError, match=message):
        load_deployment(_write(tmp_path, network, mapping, ep1=endpoint))


def test_tls_endpoints_need_the_files(tmp_path):
    path = _write(tmp_path, ep0="tls/127.0.0.1:17401", ep1="tls/127.0.0.1:17402")
    with pytest.raises(InputError, match=r"need a \[tls\] table"):
        load_deployment(path)
    path.write_text(path.read_text() + '[tls]\nca = "nowhere.pem"\n')
    with pytest.raises(InputError, match="camera 0 needs certificate"):
        load_deployment(path)


def test_bad_port_is_one_line_on_the_command_line(tmp_path, capsys):
    path = _write(tmp_path, ep1="tcp/127.0.0.1:99999")
    assert main(["network", "status", "--layout", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("discmahn-soc: error:") and err.count("\n") == 1 and "Traceback" not in err


def _check() -> AnswerCheck:
    """Camera 0 of two side by side (0: x 0..59, 1: x 50..99), with an obstacle at x 55..57, y 10..20
    in its own view and one agreed transition point 0-1-0 at (54.5, 50)."""
    parent = ParentGraph({0: (0, 0, 60, 100), 1: (50, 0, 50, 100)}, {0: (1,), 1: (0,)})
    view = np.ones((100, 60), dtype=bool)
    view[10:21, 54:59] = False
    return AnswerCheck(parent, 0, view, [Transition("0-1-0", 0, 1, (50, 0, 10, 100), (54.5, 50.0))])


def test_answers_are_checked_against_what_the_asker_knows():
    check = _check()
    check(1, "snap", {"waypoint": 0, "distance": 1.0, "point": [80.0, 50.0]})
    check(1, "crossing", {"exits": [[0, "0-1-0", 3.0, 54.5, 50.0]], "component": None})
    check(1, "local_path", {"cost": 1.0, "points": [[54.5, 50.0], [90.0, 90.0]], "transition": [True, False]})
    for kind, reply, message in (
        ("snap", {"waypoint": 0, "distance": 1.0, "point": [20.0, 50.0]}, "outside camera 1's view"),
        ("local_path", {"cost": 1.0, "points": [[56.0, 15.0]], "transition": [False]}, "on an obstacle"),
        ("crossing", {"exits": [[0, "0-1-0", 3.0, 54.5, 60.0]], "component": None}, "not the one camera 0 agreed"),
        ("crossing", {"exits": [[0, "0-1-7", 3.0, 54.5, 60.0]], "component": None}, "not the one camera 0 agreed"),
        ("crossing", {"exits": [[2, "1-2-0", 3.0, 70.0, 60.0]], "component": None}, "does not share"),
        ("border_table", {"camera": 1, "keys": ["0-1-0"], "neighbours": [0], "points": [[80.0, 50.0]],
                          "costs": [[0.0]]}, "outside the overlap"),
    ):
        with pytest.raises(MalformedMessage, match=message):
            check(1, kind, reply)


def test_certs_command_makes_a_ca_once_and_names_the_files(tmp_path, capsys):
    from cryptography import x509

    path = _write(tmp_path)
    assert main(["network", "certs", "--layout", str(path), "--out", str(tmp_path / "certs")]) == 0
    out = capsys.readouterr().out
    assert 'ca = "certs/ca.pem"' in out and 'certificate = "certs/cam1.pem"' in out
    cert = x509.load_pem_x509_certificate((tmp_path / "certs" / "cam1.pem").read_bytes())
    assert cert.subject.rfc4514_string() == "CN=cam-1.lab"
    assert cert.verify_directly_issued_by(x509.load_pem_x509_certificate((tmp_path / "certs" / "ca.pem").read_bytes())) is None
    assert (tmp_path / "certs" / "cam1.key").stat().st_mode & 0o077 == 0
    assert main(["network", "certs", "--layout", str(path), "--out", str(tmp_path / "certs")]) == 2
    assert "already holds a site CA" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["network", "certs", "--layout", str(path), "--out", str(tmp_path / "file" / "x")]) == 2
    assert "cannot make the certificate folder" in capsys.readouterr().err


def test_network_layout_writes_a_deployment_that_loads_back(tmp_path, capsys):
    grid_map = tmp_path / "maps" / "room.map"
    grid_map.parent.mkdir()
    grid_map.write_text("type octile\nheight 30\nwidth 40\nmap\n" + "\n".join(["." * 40] * 30) + "\n")
    out = tmp_path / "site.toml"
    assert main(["network", "layout", "--movingai", str(grid_map), "--cell-px", "3", "--grid", "2x3",
                 "--site", "lab", "--port", "17460", "--out", str(out)]) == 0
    dep = load_deployment(out)
    assert dep.site == "lab" and dep.layout.map_size == (120, 90) and len(dep.layout.cameras) == 6
    assert [c.endpoint for c in dep.layout.cameras] == [f"tcp/127.0.0.1:{17460 + k}" for k in range(6)]
    assert dep.source.kind == "movingai" and dep.source.cell_px == 3 and dep.source.path == out.parent / "maps/room.map"
    assert 'path = "maps/room.map"' in out.read_text()  # relative: the folder can move as one
    builtin = tmp_path / "builtin.toml"
    assert main(["network", "layout", "--builtin", "--ground-truth", "--seed", "4", "--out", str(builtin)]) == 0
    dep = load_deployment(builtin)
    assert (dep.source.kind, dep.source.seed, dep.source.rendered, len(dep.layout.cameras)) == ("builtin", 4, False, 9)
    assert dep.layout.cameras[4].rect == (620, 460, 640, 480)  # the paper's 3x3 of 640x480 views


@pytest.mark.parametrize("extra, message", [
    (["--port", "65530"], "9 cameras need ports 65530 to 65538"),
    (["--site", "a/b"], "site.toml: site must be"),
    (["--overlap", "-3"], "overlap"),
])
def test_network_layout_bad_input_leaves_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "site.toml"
    assert main(["network", "layout", "--builtin", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("discmahn-soc: error:") and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []  # no file, no temporary one beside it


def test_network_layout_never_replaces_a_file(tmp_path, capsys):
    out = tmp_path / "site.toml"
    out.write_text("# hand edits\n")
    assert main(["network", "layout", "--builtin", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == "# hand edits\n"
