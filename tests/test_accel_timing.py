"""The timing bound of issue 10: Yosys `ltp` after `synth_xilinx -family xc7` finds no register-to-register
path over PATH_BOUND_CELLS cells in gng_loop (the sample loop in fabric: kernel, sequencer, adjacency and
register file) at L = 8, N_MAX = 1024 (and L = 4 in the full sweep; `bench accel` reports every L), in
gng_adjacency (the on-chip edge rows) alone at N_MAX = 1024 (full sweep), in the DMA engines gng_mm2s and
gng_s2mm, and in gng_soc (the loop between them, with the AXI4-Lite forwarding) at L = 4 (full sweep).
The measurement itself is checked on a control design with a 64-bit adder between two registers, which
it must find too long."""
from __future__ import annotations

import os
import shutil

import pytest

from discmahn.bench.accel import (PATH_BOUND_CELLS, SYNTH_DIR, _timing, xilinx_dma, xilinx_edges, xilinx_loop,
                                  xilinx_report, xilinx_script, xilinx_soc)

pytestmark = pytest.mark.skipif(shutil.which("yosys") is None, reason="yosys is not installed")

CONTROL = """
`timescale 1ns / 1ps
`default_nettype none
module wide_add (input wire clk, input wire [63:0] a, input wire [63:0] b, output reg [63:0] s);
    reg [63:0] ar, br;
    always @(posedge clk) begin
        ar <= a;
        br <= b;
        s <= ar + br;  // 64 bits: a LUT and 16 CARRY4s between two registers
    end
endmodule
"""


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("GNG_SWEEP") != "full", reason="GNG_SWEEP=full: gng_loop below holds it too")
def test_the_edge_rows_meet_the_path_bound() -> None:
    # gng_adjacency alone (it is flattened into gng_loop below too, at the same N_MAX, so every run holds
    # its paths there; about half a minute, cached per RTL revision)
    r = xilinx_edges("gng_adjacency")  # N_MAX = 1024, DEG_MAX from the spec
    assert r["path_cells"] <= PATH_BOUND_CELLS, f"gng_adjacency: longest path {r['path_cells']} cells, see {SYNTH_DIR}"
    assert r["BRAM36"] > 0 and r["LUT"] > 0  # the rows stayed in block RAM, the logic was not emptied
    assert r["DSP"] == 0  # every entry select is one-hot: no index times width left for a multiplier


@pytest.mark.slow
@pytest.mark.parametrize("lanes", [pytest.param(4, marks=pytest.mark.skipif(
    os.environ.get("GNG_SWEEP") != "full", reason="GNG_SWEEP=full: L = 8 holds the bound in every run")), 8])
def test_the_sample_loop_meets_the_path_bound(lanes: int) -> None:
    # gng_loop at N_MAX = 1024: kernel, sequencer, adjacency and register file flattened. L = 8 in every
    # run: four-way leaves under a binary root, the running merge's deepest children (their AND-OR) and
    # every control path; L = 4 (the binary tree of L < 8, shallower) in the full sweep; `bench accel`
    # reports L = 16 to 64. About three minutes each on a loaded machine, cached per RTL revision
    r = xilinx_loop(lanes)
    assert r["path_cells"] <= PATH_BOUND_CELLS, f"gng_loop: longest path {r['path_cells']} cells, see {SYNTH_DIR}"
    assert r["DSP"] == 2 * lanes + 12 and r["BRAM36"] > 0 and r["LUT"] > 0  # synthesised, not emptied
    timing = _timing([{"L": lanes, "family": "xc7", **r}], 100.0)
    assert timing["bound_met"] and timing["clock_supported_mhz"] == 100.0


@pytest.mark.parametrize("top", ["gng_mm2s", "gng_s2mm"])
def test_the_dma_engines_meet_the_path_bound(top: str) -> None:
    # the spec's widths and burst length; about 10 s each, cached per RTL revision
    r = xilinx_dma(top)
    assert r["path_cells"] <= PATH_BOUND_CELLS, f"{top}: longest path {r['path_cells']} cells, see {SYNTH_DIR}"
    assert r["LUT"] > 100 and r["FF"] > 100 and r["DSP"] == 0  # synthesised, no multiplier for the addresses


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("GNG_SWEEP") != "full", reason="GNG_SWEEP=full: a synthesis of minutes")
def test_the_soc_meets_the_path_bound() -> None:
    # gng_soc at L = 4, N_MAX = 1024: gng_loop, both DMA engines, the register forwarding (three to four
    # minutes on a loaded machine, cached per RTL revision, so only in the full sweep; both engines'
    # bounds are held above in every run); the engines' streams and the forwarding add no path to the
    # loop's
    r = xilinx_soc(4)
    assert r["path_cells"] <= PATH_BOUND_CELLS, f"gng_soc: longest path {r['path_cells']} cells, see {SYNTH_DIR}"
    loop = xilinx_loop(4)
    assert loop["LUT"] < r["LUT"] < loop["LUT"] + 2000 and r["BRAM36"] == loop["BRAM36"]


def test_the_measurement_sees_a_long_path(tmp_path) -> None:
    src = tmp_path / "wide_add.v"
    src.write_text(CONTROL)
    r = xilinx_report(xilinx_script("wide_add"), tmp_path / "wide_add.log", [src])
    assert r["path_cells"] > PATH_BOUND_CELLS and r["path_cells"] >= 16
    timing = _timing([{"L": 1, "family": "xc7", **r}], 100.0)
    assert not timing["bound_met"] and timing["clock_supported_mhz"] is None


def test_the_clock_claim_rests_on_the_xc7_runs_only() -> None:
    rows = [{"L": 16, "family": "xc7", "path_cells": 9}, {"L": 64, "family": "xcup", "path_cells": 30}]
    timing = _timing(rows, 100.0)
    assert timing["bound_met"] and timing["longest_path_cells"] == 9 and "L = [16]" in timing["reason"]
    rows.append({"L": 64, "family": "xc7", "path_cells": 11})
    timing = _timing(rows, 100.0)
    assert not timing["bound_met"] and timing["clock_supported_mhz"] is None and "L = [64]" in timing["reason"]
    assert _timing([], 100.0) is None
