"""`bench gng`: the paper's Tables 1 and 2 for this implementation.

Runtime (cumulative) and waypoint count every 2 epochs up to 20, on the paper's 160x120 subview,
the built-in warehouse's subviews 1, 7 and 8 at 25% (the paper's columns; its warehouse is not
ours, so their free areas differ) and subview 4 at full 640x480, printed beside the paper's
Tables 1 and 2. Node counts follow the paper's rule exactly: NeuPy adds a node every 100 updates,
so a view of |S_free| free pixels grows by |S_free|/100 nodes per epoch until the cap (column
"rule"). The baseline in the same run is the NeuPy-style NumPy loop (gng/reference.py) on the
first epochs of the paper subview: the speedup is measured, not quoted.
"""
from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from discmahn import paper
from discmahn.config import GngParams
from discmahn.console import print_table, progress_bar
from discmahn.errors import InputError
from discmahn.gng import GrowingNeuralGas
from discmahn.gng.backends import make_backend
from discmahn.gng.reference import ReferenceBackend
from discmahn.mapping import gng_samples
from discmahn.paper import nodes_by_rule
from discmahn.paths import shared_data
from discmahn.sources import crop

PAPER_SECONDS_20_EPOCHS = 10.0  # the paper's figure for its own run of this size (Table 1)
PAPER_SUBVIEWS = (1, 7, 8)  # the built-in subviews the paper's Tables 1 and 2 show


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gng", help="GNG runtime and waypoints every 2 epochs (paper Tables 1 and 2)")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", choices=["cpu", "model", "rtl"], default="cpu")
    p.add_argument("--baseline-epochs", type=int, default=1, help="epochs of the NumPy baseline (0: skip)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def bench_inputs(seed: int) -> dict[str, np.ndarray]:
    """Name -> free-pixel samples: the paper subview first, then built-in cameras (camN_WxH)."""
    from discmahn.envgen import warehouse
    from discmahn.layout import builtin_layout

    path = shared_data() / "paper_subview_160x120.png"
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: cannot read the paper subview")
    inputs = {"paper_160x120": gng_samples(img > 127, 1.0)[0]}
    layout = builtin_layout()
    free = warehouse(seed=seed)
    for cam in PAPER_SUBVIEWS:
        view = crop(free, layout.camera(cam).rect)
        inputs[f"cam{cam}_160x120"] = gng_samples(view, 0.25)[0]
    inputs["cam4_640x480"] = gng_samples(crop(free, layout.camera(4).rect), 1.0)[0]
    return inputs


def time_fit(samples: np.ndarray, epochs: int, seed: int, backend) -> list[tuple[int, float, int]]:
    """(epoch, cumulative seconds, nodes) after every epoch."""
    rows: list[tuple[int, float, int]] = []
    t0 = time.perf_counter()
    gng = GrowingNeuralGas(epochs=epochs, seed=seed, backend=backend)
    gng.fit(samples, on_epoch=lambda e, s, m: rows.append((e, time.perf_counter() - t0, len(s.weights))))
    return rows


def run(args: argparse.Namespace) -> int:
    inputs = bench_inputs(args.seed)
    backend = make_backend(args.backend)
    warm = inputs["paper_160x120"]
    GrowingNeuralGas(epochs=1, seed=0, backend=backend).fit(warm[:500])  # compile before timing
    runs, per_input = [], {}
    with progress_bar(not args.json) as bar:
        task = bar.add_task("GNG runs", total=len(inputs)) if bar else None
        for name, samples in inputs.items():
            rows = time_fit(samples, args.epochs, args.seed, backend)
            per_input[name] = rows
            rule = GngParams()
            runs += [{"input": name, "epoch": e, "seconds": round(s, 6), "waypoints": n, "free_px": len(samples),
                      "rule_waypoints": nodes_by_rule(len(samples), e, rule.n_start_nodes,
                                                      rule.n_iter_before_neuron_added, rule.max_nodes)}
                     for e, s, n in rows if e % 2 == 0 or e == args.epochs]
            if bar:
                bar.advance(task)
    backend.close()
    baseline = _baseline(warm, per_input["paper_160x120"], args) if args.baseline_epochs else None
    doc = {"backend": args.backend, "runs": runs, "baseline": baseline}
    if args.json:
        print(json.dumps(doc))
        return 0
    _print(doc, list(inputs), args.epochs)
    return 0


def _baseline(samples: np.ndarray, fast_rows: list, args: argparse.Namespace) -> dict:
    """The NumPy NeuPy-style loop on the first epochs, against this backend's time for them."""
    k = min(args.baseline_epochs, args.epochs)
    rows = time_fit(samples, k, args.seed, ReferenceBackend())
    fast = fast_rows[k - 1][1]
    return {"epochs": k, "reference_seconds": round(rows[-1][1], 4), "backend_seconds": round(fast, 6),
            "speedup": round(rows[-1][1] / fast, 1)}


def _print(doc: dict, names: list[str], epochs: int) -> None:
    epochs_shown = sorted({r["epoch"] for r in doc["runs"]})
    by = {(r["input"], r["epoch"]): r for r in doc["runs"]}
    head = ["epoch"] + names
    print_table("Table 1: cumulative GNG runtime (s), backend " + doc["backend"], head,
                [[e] + [f"{by[(n, e)]['seconds']:.4f}" for n in names] for e in epochs_shown])
    print_table("Table 2: waypoints (GNG nodes), ours / the |S_free|/100-per-epoch rule", head,
                [[e] + [f"{by[(n, e)]['waypoints']} / {by[(n, e)]['rule_waypoints']}" for n in names]
                 for e in epochs_shown])
    shown = [e for e in epochs_shown if e in paper.GNG_EPOCHS]
    cols = list(paper.GNG_COLUMNS)
    print_table("The paper's Tables 1 and 2 (s / nodes; its NeuPy run on a 3.7 GHz Xeon)", ["epoch"] + cols,
                [[e] + [f"{paper.TABLE1_SECONDS[c][paper.GNG_EPOCHS.index(e)]:.4f} / "
                        f"{paper.TABLE2_NODES[c][paper.GNG_EPOCHS.index(e)]}" for c in cols] for e in shown])
    ours = by[("paper_160x120", epochs_shown[-1])]["seconds"]
    print(f"paper subview, {epochs_shown[-1]} epochs: {ours:.4f} s (goal < 0.1 s; the paper reported about "
          f"{PAPER_SECONDS_20_EPOCHS:.0f} s for its own run)")
    b = doc["baseline"]
    if b:
        print(f"baseline: NeuPy-style NumPy loop, first {b['epochs']} epoch(s) of the paper subview: "
              f"{b['reference_seconds']:.3f} s vs {b['backend_seconds']:.4f} s -> {b['speedup']}x faster")
