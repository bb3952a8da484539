"""`bench dastar`: the JSON document the scripts read, on a small simulation."""
from __future__ import annotations

import argparse
import json

import pytest

from discmahn.bench import dastar
from discmahn.errors import InputError


def run_bench(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    dastar.register(parser.add_subparsers())
    args = parser.parse_args(["dastar", *argv])
    return args.func(args)


def test_json_document_has_every_cell_and_sane_ratios(capsys):
    assert run_bench(["--grids", "3,5", "--connectivity", "0.25,0.75", "--pairs", "8", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    cells = doc["cells"]
    assert [(c["grid"], c["connectivity"]) for c in cells] == [(3, 0.25), (3, 0.75), (5, 0.25), (5, 0.75)]
    for c in cells:
        for key in ("length_vs_greedy", "requests_vs_greedy", "runtime_vs_greedy", "dastar_ms",
                    "dastar_vs_flat", "cached_vs_flat"):
            assert isinstance(c[key], float), key
        assert c["cached_vs_flat"] == pytest.approx(1.0, abs=1e-9)
        assert c["dastar_vs_flat"] >= 1.0 - 1e-9 and c["length_vs_greedy"] <= 1.0 + 1e-9
        assert c["solved"]["dastar"] == 1.0


def test_tables_print_the_papers_values_beside_ours(capsys):
    assert run_bench(["--grids", "3,5", "--connectivity", "0.5", "--pairs", "3"]) == 0
    out = capsys.readouterr().out
    assert "Table 3" in out and "Table 5" in out
    rows = [line for line in out.splitlines() if "5x5" in line and "0.5" in line]
    # the 5x5, p=0.5 cell of Tables 3, 4 and 5 as the paper printed them; 3x3 is not in the paper
    assert ["0.903" in rows[0], "3.770" in rows[1], "13.175" in rows[2]] == [True, True, True]
    small = [line for line in out.splitlines() if "3x3" in line and "0.5" in line][:3]
    assert all(line.rstrip(" │┃").endswith("-") for line in small)


def test_readings_of_the_request_count_bracket_ours(capsys):
    assert run_bench(["--grids", "5", "--connectivity", "0.5", "--pairs", "6", "--json"]) == 0
    cell = json.loads(capsys.readouterr().out)["cells"][0]
    # counting every transition point costed as a request can only raise D-A*'s count against greedy's
    assert cell["requests_vs_greedy_points"] > cell["requests_vs_greedy"] > 1.0
    assert cell["runtime_vs_greedy_latency"] > 0


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError, match="--grids"):
        run_bench(["--grids", "five"])
    with pytest.raises(InputError, match="--children"):
        run_bench(["--children", "20-15"])
