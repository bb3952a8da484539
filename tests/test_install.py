"""Installed like a package: a wheel in a fresh venv runs `map --builtin`, far from the checkout.

The fresh venv gets the wheel without its dependencies, which it borrows from this venv's
site-packages as a plain path (not a site directory, so this checkout's editable install is not
seen there): what runs is only what the wheel carries.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_runs_map_from_a_fresh_venv(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(wheels), str(REPO)], check=True, timeout=300)
    wheel = next(wheels.glob("discmahn_soc-*.whl"))
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", site, str(wheel)],
                   check=True, timeout=300)
    (Path(site) / "borrowed_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    probe = subprocess.run([str(py), "-c", "import discmahn, discmahn_models.spec as s; "
                            "print(discmahn.__file__); print(s.SPEC['N_MAX'])"],
                           cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    where, n_max = probe.stdout.split()
    assert where.startswith(site) and int(n_max) > 0  # the installed copy, with its spec as package data
    run = subprocess.run([str(py), "-m", "discmahn.cli", "map", "--builtin", "--ground-truth", "--epochs", "1",
                          "--quiet", "--out", "out"], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert len(json.loads((work / "out" / "graph.json").read_text())["cameras"]) == 9
