"""The synthesis cache (discmahn.bench.accel) and the simulator builds are keyed on what each design
reads: its sources and the spec header's lines of the constants they use, not the whole header."""
from __future__ import annotations

import shutil

from discmahn.bench import accel
from discmahn_models.spec import SPEC
from discmahn_sim import simulator


def _define(name: str) -> str:
    return f"`define GNG_{name} {SPEC[name]}\n"


def test_a_spec_constant_invalidates_only_the_designs_that_use_it(tmp_path, monkeypatch) -> None:
    rtl = tmp_path / "rtl"
    shutil.copytree(simulator.RTL_DIR, rtl)
    monkeypatch.setattr(simulator, "RTL_DIR", rtl)
    monkeypatch.setattr(accel, "SYNTH_DIR", tmp_path / "synth")
    runs: list[str] = []

    def run(top: str) -> dict:
        return accel._cached(f"t_{top}", ["synth"], lambda: runs.append(top) or {"run": len(runs)}, top)

    first = {top: run(top) for top in ("gng_loop", "gng_mm2s")}
    build = simulator._fingerprint("gng_loop", "icarus", {"LANES": 4}, False)  # a simulator build's stamp
    header = rtl / simulator.HEADER
    text = header.read_text()
    # the read DMA's outstanding bursts: gng_loop does not read it
    unused, used = _define("DMA_MAX_OUTSTANDING"), _define("LOOP_REG_LAMBDA")
    assert unused in text and used in text
    header.write_text(text.replace(unused, unused.replace(str(SPEC["DMA_MAX_OUTSTANDING"]), "7")))
    assert run("gng_loop") == first["gng_loop"] and runs == ["gng_loop", "gng_mm2s"]  # still valid
    assert simulator._fingerprint("gng_loop", "icarus", {"LANES": 4}, False) == build
    assert run("gng_mm2s") != first["gng_mm2s"] and runs[-1] == "gng_mm2s"           # synthesised again
    # the loop's LAMBDA register: gng_loop reads it, gng_mm2s does not
    header.write_text(text.replace(used, used.replace(str(SPEC["LOOP_REG_LAMBDA"]), "68")))
    assert run("gng_loop") != first["gng_loop"] and runs[-1] == "gng_loop"
    assert simulator._fingerprint("gng_loop", "icarus", {"LANES": 4}, False) != build
    assert len(runs) == 4
    # a source of the design invalidates it too
    (rtl / "gng_loop.v").write_text((rtl / "gng_loop.v").read_text() + "\n")
    run("gng_loop")
    assert len(runs) == 5
