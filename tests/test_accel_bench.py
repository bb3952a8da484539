"""`bench accel --json` on one small configuration: one JSON document with the documented keys, the
RTL's measured cycles equal to the model's prediction and to the documented formula, and the projection
built from the published access costs (the defaults) plus the ARM's software time."""
from __future__ import annotations

import argparse
import json
import math

import pytest

from discmahn.bench import accel
from discmahn.errors import InputError
from discmahn_models.spec import SPEC


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    accel.register(parser.add_subparsers())
    return parser


def test_access_costs_default_to_the_published_figures():
    args = _parser().parse_args(["accel"])
    assert (args.write_ns, args.read_ns) == (160.0, 300.0)
    assert 10.0 <= args.pynq_mmio_us < 100.0


@pytest.mark.parametrize("bad", [["--write-ns", "-1"], ["--a9-slowdown", "0"], ["--clock-mhz", "0"]])
def test_bad_costs_are_input_errors(bad):
    args = _parser().parse_args(["accel", "--no-synth", *bad])
    with pytest.raises(InputError):
        args.func(args)


@pytest.mark.sim
def test_bench_accel_json(capsys, shared_dir):
    args = _parser().parse_args(["accel", "--json", "--no-synth", "--lanes", "4,16", "--rtl-lanes", "4",
                                 "--nodes", "13", "--samples", "120", "--sim", "icarus", "--a9-slowdown", "8",
                                 "--irq-us", "30"])
    assert args.func(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"rows", "resources", "clock_mhz", "arm_epoch", "cpu_a9", "timing"}
    assert doc["clock_mhz"] == 100.0 and doc["loop_samples"] == 120
    loop4, loop16 = doc["rows"]
    for row in doc["rows"]:
        assert set(row) >= {"L", "N", "cycles_per_sample", "model_cycles_per_sample", "projected_us_per_sample",
                            "cpu_us_per_sample", "model_us_per_sample", "cpu_a9_us_per_sample"}
        assert math.isclose(row["cpu_a9_us_per_sample"], 8 * row["cpu_us_per_sample"], rel_tol=1e-2)
        assert row["cpu_us_per_sample"] > 0 and row["model_us_per_sample"] > 0
        lo, mid, hi = row["cpu_us_spread"]  # the baseline is the fastest of the cpu backend's epochs
        assert row["cpu_us_per_sample"] == lo <= mid <= hi
    # the loop design: RTL working cycles equal to the model's (L = 4 ran on the RTL, L = 16 only on the
    # model); the wall clock from start to irq adds the DMA and the write-back's share, never less
    assert (loop4["L"], loop16["L"]) == (4, 16)
    assert loop4["cycles_per_sample"] == loop4["model_cycles_per_sample"]
    assert loop4["wall_cycles_per_sample"] >= loop4["cycles_per_sample"]
    assert loop16["cycles_per_sample"] is None and loop16["model_cycles_per_sample"] < loop4["model_cycles_per_sample"]
    # at least a sample's sweep to its result and the start of the next: ceil(N / L) + log2 L + 10 (an
    # update started early: the sweep to its result, then the next sweep LOOP_EARLY_START later; a
    # skipped sample adds the loop's overheads and the sequencer's skip)
    assert loop4["model_cycles_per_sample"] >= math.ceil(13 / 4) + 2 + SPEC["SWEEP_PIPE"] \
        + SPEC["SEARCH_RESULT_OVERHEAD"] + SPEC["LOOP_EARLY_START"]
    a = doc["arm_epoch"]
    # the training path's epoch with the graph and parameters on chip: descriptors and start 5, ack 1;
    # status, bytes, CTRL
    assert (a["writes"], a["reads"]) == (6, 3)
    # the ARM's software time: warm replays (the projections'), an epoch at a time and back to back
    # (the sample grid and words once a run, so less an epoch), and the real epoch's, all measured
    assert 0 < a["software_back_to_back_us"] < a["software_us"] and 0 < a["software_in_situ_us"]
    assert math.isclose(a["arm_software_back_to_back_us"], 8 * a["software_back_to_back_us"], rel_tol=1e-3)
    assert math.isclose(a["bus_us"], 6 * 0.160 + 3 * 0.300, abs_tol=1e-3) and a["irq_us"] == 30
    assert math.isclose(a["us_per_epoch"], a["bus_us"] + 30 + 8 * a["software_us"], rel_tol=1e-3)
    assert math.isclose(loop4["projected_us_per_sample"],
                        loop4["wall_cycles_per_sample"] / 100 + a["us_per_epoch"] / doc["epoch_samples"], abs_tol=1e-3)
    # epochs back to back: the ARM's software beside the fabric, the accesses and the irq between
    fabric_us = loop4["wall_cycles_per_sample"] / 100
    pipelined = max(fabric_us, 8 * a["software_back_to_back_us"] / doc["epoch_samples"]) \
        + (a["bus_us"] + 30) / doc["epoch_samples"]
    assert math.isclose(loop4["pipelined_us_per_sample"], pipelined, abs_tol=1e-3)
    assert loop4["pipelined_us_per_sample"] <= loop4["projected_us_per_sample"]
    # the break-even clock: epochs back to back at that clock take the cpu backend's time
    for row in doc["rows"]:
        f = row["break_even_mhz"]
        fabric = row["wall_cycles_per_sample"] or row["model_cycles_per_sample"]
        software = 8 * a["software_back_to_back_us"] / doc["epoch_samples"]
        if f is None:
            assert software + (a["bus_us"] + 30) / doc["epoch_samples"] >= row["cpu_us_per_sample"]
        else:
            at_f = max(fabric / f, software) + (a["bus_us"] + 30) / doc["epoch_samples"]
            assert math.isclose(at_f, row["cpu_us_per_sample"], rel_tol=1e-2), (at_f, row)
    assert math.isclose(loop4["ratio_projected_to_cpu"], loop4["projected_us_per_sample"] / loop4["cpu_us_per_sample"],
                        rel_tol=1e-2)
    assert doc["timing"] is None  # no synthesis, no timing claim
    assert doc["goals"] is None  # no L = 64, N = 1000 row


def _goal_row(cycles: float, to_cpu: float, to_a9: float) -> dict:
    return {"L": 64, "N": 1000, "cycles_per_sample": None, "model_cycles_per_sample": cycles,
            "ratio_pipelined_to_cpu": to_cpu, "ratio_projected_to_cpu": 2 * to_cpu,
            "ratio_pipelined_to_cpu_a9": to_a9, "ratio_projected_to_cpu_a9": 2 * to_a9}


def test_goals_are_judged_on_the_runs_figures():
    """Issue 10's goals at L = 64, N = 1000: the cycle bound needs an xc7 synthesis that fits (unknown
    without one), below the cpu backend is strictly below, at least 8x below its A9 estimate includes 8x;
    no such row, no judgement."""
    fits = [{"L": 64, "N_MAX": 1024, "family": "xc7", "fits": True}]
    g = accel.goals([_goal_row(27.7, 0.99, 0.125)], fits)
    assert g["cycles"] == {"value": 27.7, "bound": 35, "fits_zynq_7020": True, "met": True}
    assert g["below_cpu"] == {"pipelined": True, "projected": False}
    assert g["below_cpu_a9"] == {"pipelined": True, "projected": False}
    g = accel.goals([_goal_row(35.5, 1.0, 0.126)], fits)
    assert not g["cycles"]["met"] and g["below_cpu"]["pipelined"] is False and not g["below_cpu_a9"]["pipelined"]
    assert accel.goals([_goal_row(27.7, 1, 1)], [])["cycles"]["met"] is None
    assert accel.goals([_goal_row(27.7, 1, 1)], [{**fits[0], "fits": False}])["cycles"]["met"] is False
    assert accel.goals([_goal_row(27.7, 1, 1)], [{**fits[0], "family": "xcup"}])["cycles"]["met"] is None
    assert accel.goals([{**_goal_row(27.7, 1, 1), "L": 32}], fits) is None
