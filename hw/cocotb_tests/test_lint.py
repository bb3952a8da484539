"""`verilator --lint-only -Wall` is clean for every lane count the benches sweep, and parameters outside
their documented ranges stop the elaboration with an error that names the rule."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from discmahn_sim import simulator
from discmahn_models.spec import SPEC

RTL = Path(__file__).resolve().parents[1] / "rtl"
def _lint(lanes: int, n_max: int, top: str = "gng_kernel", extra: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    env = simulator.simulator_env()
    simulator.check_simulator("verilator")
    params = [f"-GLANES={lanes}"] if top == "gng_kernel" else []
    cmd = ["verilator", "--lint-only", "-Wall", f"-I{RTL}", *params, f"-GN_MAX={n_max}", *extra,
           "--top-module", top, *[str(RTL / f) for f in simulator.SOURCES[top]]]
    return subprocess.run(cmd, capture_output=True, text=True, env=env)


@pytest.mark.parametrize("lanes", [1, 2, 4, 8, 16, 32, 64])
def test_lint_clean(lanes: int) -> None:
    done = _lint(lanes, SPEC["N_MAX"])
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("lanes, n_max, rule", [
    (3, SPEC["N_MAX"], "GNG_LANES_must_be"), (128, SPEC["N_MAX"], "GNG_LANES_must_be"),
    (16, 2 * SPEC["N_MAX"], "GNG_N_MAX_must_be"), (16, 8, "GNG_N_MAX_must_be"),
])
def test_bad_parameters_stop_elaboration(lanes: int, n_max: int, rule: str) -> None:
    done = _lint(lanes, n_max)
    assert done.returncode != 0 and rule in done.stderr, done.stderr


@pytest.mark.parametrize("n_max", [4, 16, SPEC["N_MAX"]])
def test_adjacency_lint_clean(n_max: int) -> None:
    done = _lint(0, n_max, "gng_adjacency")
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("n_max, deg, rule", [(2, 8, "GNG_ADJ_N_MAX_must_be"), (24, 8, "GNG_ADJ_N_MAX_must_be"),
                                              (16, 1, "GNG_ADJ_DEG_must_be"), (16, 17, "GNG_ADJ_DEG_must_be")])
def test_adjacency_bad_parameters_stop_elaboration(n_max: int, deg: int, rule: str) -> None:
    done = _lint(0, n_max, "gng_adjacency", (f"-GDEG={deg}",))
    assert done.returncode != 0 and rule in done.stderr, done.stderr


@pytest.mark.parametrize("n_max", [4, 16, SPEC["N_MAX"]])
def test_loop_sequencer_lint_clean(n_max: int) -> None:
    done = _lint(0, n_max, "gng_loop_seq")
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("n_max, deg, rule", [(2, 8, "GNG_SEQ_N_MAX_must_be"), (2048, 8, "GNG_SEQ_N_MAX_must_be"),
                                              (16, 1, "GNG_SEQ_DEG_must_be"),
                                              (16, SPEC["LIST_MAX"], "GNG_SEQ_DEG_must_be")])
def test_loop_sequencer_bad_parameters_stop_elaboration(n_max: int, deg: int, rule: str) -> None:
    done = _lint(0, n_max, "gng_loop_seq", (f"-GDEG={deg}",))
    assert done.returncode != 0 and rule in done.stderr, done.stderr


@pytest.mark.parametrize("lanes, n_max", [(1, 4), (4, 16), (8, 64), (16, SPEC["N_MAX"]), (64, 64)])
def test_loop_core_lint_clean(lanes: int, n_max: int) -> None:
    done = _lint(0, n_max, "gng_loop_core", (f"-GLANES={lanes}",))
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("lanes, n_max, rule", [(16, 8, "GNG_LOOP_N_MAX_must_be"), (4, 2, "GNG_LOOP_N_MAX_must_be"),
                                                (4, 2048, "GNG_LOOP_N_MAX_must_be")])
def test_loop_core_bad_parameters_stop_elaboration(lanes: int, n_max: int, rule: str) -> None:
    done = _lint(0, n_max, "gng_loop_core", (f"-GLANES={lanes}",))
    assert done.returncode != 0 and rule in done.stderr, done.stderr


@pytest.mark.parametrize("lanes, n_max", [(4, 16), (16, SPEC["N_MAX"])])
def test_loop_peripheral_lint_clean(lanes: int, n_max: int) -> None:
    done = _lint(0, n_max, "gng_loop", (f"-GLANES={lanes}",))
    assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr


@pytest.mark.parametrize("addr_bits, rule", [(8, ""), (3, ""), (2, "ADDR_BITS_must_be"), (17, "ADDR_BITS_must_be")])
def test_register_slave_lint_and_parameters(addr_bits: int, rule: str) -> None:
    """gng_axil_regs (the tops' AXI4-Lite slave) on its own: lint clean in range, elaboration stopped
    outside it with the rule named."""
    env = simulator.simulator_env()
    simulator.check_simulator("verilator")
    cmd = ["verilator", "--lint-only", "-Wall", f"-I{RTL}", f"-GADDR_BITS={addr_bits}", "--top-module",
           "gng_axil_regs", *[str(RTL / f) for f in simulator.SOURCES["gng_axil_regs"]]]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if rule:
        assert done.returncode != 0 and rule in done.stderr, done.stderr
    else:
        assert done.returncode == 0 and "%Warning" not in done.stderr and "%Error" not in done.stderr, done.stderr
