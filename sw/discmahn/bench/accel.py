"""`bench accel`: the GNG sample loop in fabric (gng_soc): its cycles per sample (RTL simulation against
the model's prediction), the projected time per sample at a stated clock with the ARM's per-epoch cost
spread over the epoch, against the cpu backend measured here in the same run and a Cortex-A9 estimate of
it; Yosys synth_xilinx resources and longest register-to-register path for a Zynq-7020 and a ZU3EG, and
a nextpnr-ice40 fmax (a relative indicator).

The access costs default to the published figures (docs/accelerator.md): 160 ns per 32-bit write (the
Zynq-7000 TRM, UG585, gives CPU programmed I/O to the PL at under 25 MB/s), 300 ns per read round trip
through the GP port, tens of microseconds per access through PYNQ's Python MMIO. The register accesses
and the ARM's software time of an epoch are measured from a real epoch of the training path
(LoopTrainer: sample grid, driver, the tables compacted into the estimator's graph) on the model; the
software time is scaled to the Cortex-A9 by a stated, overridable factor.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np

from discmahn.console import print_table, progress_bar
from discmahn.config import AccelOptions, MappingOptions, default_of
from discmahn.errors import InputError
from discmahn.gng.cpu import CpuBackend
from discmahn.gng.params import GngParams, GngState
from discmahn.paths import REPO_ROOT, shared_data
from discmahn_driver.errors import DriverError
from discmahn_driver.fixedpoint import coords_to_fixed
from discmahn_driver.loop import LoopDriver, NodeWord, table_words
from discmahn_driver.loop_training import LoopTrainer, configure
from discmahn_driver.mmio import CountingMmio
from discmahn_models.spec import SPEC
from discmahn_sim.simulator import SOURCES, source_key

ZYNQ_7020 = {"LUT": 53200, "FF": 106400, "DSP": 220, "BRAM36": 140}
# Zynq UltraScale+ ZU3EG (DS891): 70,560 LUTs, 141,120 FFs, 360 DSP48E2, 216 BRAM36, no UltraRAM
ZU3EG = {"LUT": 70560, "FF": 141120, "DSP": 360, "BRAM36": 216}
DEVICES = {"xc7": ("Zynq-7020", ZYNQ_7020), "xcup": ("ZU3EG", ZU3EG)}  # synth_xilinx -family: budget
SYNTH_DIR = REPO_ROOT / "build" / "synth"
PATH_BOUND_CELLS = 10      # the longest register-to-register path (Yosys ltp) that 100 MHz allows


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("accel", help="GNG accelerator: cycles, projected time, resources, clock")
    p.add_argument("--nodes", type=_int_list, default=[100, 500, 1000], help="active node counts N")
    p.add_argument("--lanes", type=_int_list, default=[16, 32, 64], help="distance lanes L of the loop rows")
    p.add_argument("--rtl-lanes", type=_int_list, default=[16], help="the loop rows also run on the RTL")
    a = AccelOptions()
    p.add_argument("--clock-mhz", type=float, default=a.clock_mhz)
    p.add_argument("--write-ns", type=float, default=a.write_ns,
                   help="one 32-bit MMIO write, Cortex-A9 to PL (UG585: programmed I/O under 25 MB/s)")
    p.add_argument("--read-ns", type=float, default=a.read_ns, help="one MMIO read round trip through the GP port")
    p.add_argument("--pynq-mmio-us", type=float, default=a.pynq_mmio_us,
                   help="one access through PYNQ's Python MMIO (tens of microseconds)")
    p.add_argument("--irq-us", type=float, default=a.irq_us,
                   help="the epoch's interrupt reaching a C driver through Linux UIO (an estimate)")
    p.add_argument("--pynq-irq-us", type=float, default=a.pynq_irq_us,
                   help="the interrupt reaching PYNQ's Python (asyncio) driver (an estimate)")
    p.add_argument("--a9-slowdown", type=float, default=a.a9_slowdown,
                   help="Cortex-A9 (667 MHz) time over this machine's for the same code (an estimate)")
    p.add_argument("--samples", type=int, default=0,
                   help="samples of the epoch the loop rows run (0: the paper subview's whole epoch)")
    p.add_argument("--n-max", type=int, default=SPEC["N_MAX"], help="N_MAX of the simulated designs")
    p.add_argument("--sim", choices=["verilator", "icarus"], default="verilator")
    p.add_argument("--no-synth", action="store_true", help="skip Yosys and nextpnr")
    p.add_argument("--synth-lanes", type=_int_list, default=[16, 32, 64], help="lane counts L synthesised")
    p.add_argument("--synth-n-max", type=_int_list, default=[1024, 256], help="N_MAX values synthesised")
    p.add_argument("--synth-family", type=lambda t: t.split(","), default=["xc7", "xcup"],
                   help="synth_xilinx families: xc7 (Zynq-7020 budget), xcup (ZU3EG budget)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _fmt(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _int_list(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def run(args: argparse.Namespace) -> int:
    if args.n_max not in (16, 32, 64, 128, 256, 512, 1024) or args.n_max > SPEC["N_MAX"]:
        raise InputError(f"--n-max must be a power of two from 16 to {SPEC['N_MAX']}")
    if max(args.nodes) > args.n_max or min(args.nodes) < 2 or args.samples < 0:
        raise InputError(f"--nodes must lie in 2..{args.n_max} and --samples be >= 0")
    costs = (args.write_ns, args.read_ns, args.pynq_mmio_us, args.irq_us, args.pynq_irq_us)
    if min(costs) < 0 or args.clock_mhz <= 0 or args.a9_slowdown <= 0:
        raise InputError("access costs must be non-negative, --clock-mhz and --a9-slowdown positive")
    for lanes in args.lanes + args.rtl_lanes:
        if lanes not in (1, 2, 4, 8, 16, 32, 64) or lanes > args.n_max:
            raise InputError(f"lanes must be powers of two up to 64 and at most --n-max, got {lanes}")
    samples = _paper_samples()
    epoch = samples if args.samples == 0 else samples[:args.samples]
    with progress_bar(not args.json) as bar:
        host = _host_times(samples, args.nodes, args.seed, bar)
        loop = _loop_runs(args, samples, epoch, bar)
        resources, fmax = ([], None) if args.no_synth else _synthesis(args, bar)
    arm = _arm_epoch(loop["arm"], args, len(samples))
    rows = [_loop_row(lanes, n, loop["runs"][(lanes, n)], host[n], arm, args)
            for lanes in args.lanes for n in args.nodes]
    doc = {"rows": rows, "resources": resources, "clock_mhz": args.clock_mhz,
           "timing": _timing(resources, args.clock_mhz), "arm_epoch": arm,
           "goals": goals(rows, resources) if len(epoch) == len(samples) else None,  # on the whole epoch only
           "epoch_samples": len(samples), "loop_samples": len(epoch),
           "devices": {fam: {"name": name, **budget} for fam, (name, budget) in DEVICES.items()},
           "cpu_a9": {"slowdown": args.a9_slowdown,
                      "method": "the cpu backend's time measured here times --a9-slowdown (a Cortex-A9 at 667 MHz "
                                "taken as that many times slower than this machine's core on the same code; an "
                                "estimate: no board here)"},
           "fmax_ice40": fmax}
    if args.json:
        print(json.dumps(doc))
    else:
        _print(doc)
    return 0


def _loop_runs(args: argparse.Namespace, samples: np.ndarray, epoch: np.ndarray, bar) -> dict:
    """Per (L, N): one epoch of the loop in fabric from a cpu-grown graph's nodes through the per-epoch
    driver, on the model and (for --rtl-lanes) on gng_soc in the simulator: the loop's working cycles
    (CYCLES) and the wall-clock cycles from start to irq (EPOCH_CYCLES, RTL only: DMA and DDR included)
    per sample, and the model's time per sample. Also the driver's own accesses and software time of an
    epoch of the whole paper subview, measured on the model."""
    from discmahn.gng.accel import loop_device

    rng = np.random.default_rng(args.seed)
    graphs = {n: _grown_state(samples, n, rng)[0] for n in args.nodes}
    order = epoch[rng.permutation(len(epoch))].astype(np.int64)
    runs: dict[tuple[int, int], dict] = {}
    todo = [(lanes, kind) for lanes in args.lanes for kind in ("model", "rtl")
            if kind == "model" or lanes in args.rtl_lanes]
    task = bar.add_task(f"loop: model and RTL ({args.sim})", total=len(todo) * len(args.nodes)) if bar else None
    for lanes, kind in todo:
        try:
            dev = loop_device(kind, lanes, args.n_max, args.sim)
        except DriverError as exc:
            raise InputError(str(exc)) from exc
        try:
            drv = LoopDriver(dev, dev.allocate(len(samples)), dev.allocate(table_words(args.n_max, SPEC["DEG_MAX"])),
                             interrupt=dev)
            for n in args.nodes:
                _load_loop(drv, graphs[n])
                c0 = drv.cycles()[0]
                t0 = time.perf_counter()
                drv.run_epoch(order)
                seconds = time.perf_counter() - t0
                loop_cycles, wall = drv.cycles()
                r = runs.setdefault((lanes, n), {"rtl": None, "wall": None})
                per = (loop_cycles - c0) / len(order)
                if kind == "model":
                    r.update(model=per, model_us=seconds / len(order) * 1e6)
                else:
                    r.update(rtl=per, wall=wall / len(order))
                if bar:
                    bar.advance(task)
        finally:
            dev.close()
    return {"runs": runs, "arm": _driver_epoch(samples, graphs[max(args.nodes)])}


def _load_loop(drv: LoopDriver, state: GngState) -> None:
    """The graph's nodes (errors 0, no edges: the loop builds them) and the paper's parameters."""
    coords = coords_to_fixed(state.weights)
    configure(drv, len(coords), GngParams(), insertion=False)
    drv.load([NodeWord(int(x), int(y), 0, True) for x, y in coords])


FIT_EPOCHS = default_of(MappingOptions, "epochs")  # a fit's epochs back to back, timed as one run
SOFTWARE_REPEATS = 9  # warm replays of the training path's epoch timed for its software time: the fastest


class _ReplaySoc:
    """The device as a finished epoch left it (the tables in the table buffer, STATUS and S2MM_BYTES
    set), answering the driver's next run of the same epoch without doing its work: a write changes
    nothing and CTRL reads done. On the board the fabric does the epoch's work, not the ARM; here the
    model's epoch runs on the same core between the driver's steps and leaves the caches cold, which
    made the driver's in-situ time 2 to 5 times its own."""

    def __init__(self, dev) -> None:
        self.dev = dev

    def read(self, offset: int) -> int:
        value = self.dev.read(offset)
        return value | 1 << SPEC["SOC_CTRL_DONE_BIT"] if offset == SPEC["SOC_REG_CTRL"] else value

    def write(self, offset: int, value: int) -> None:
        """Nothing: the epoch's results stay as they are."""

    def wait(self) -> None:
        """The irq: the epoch is done."""


def _software_seconds(mmio: CountingMmio, buffers, run) -> float:
    """`run()`'s time less the time inside the MMIO calls and the buffers' flush and invalidate (the
    copies into and out of the simulated DDR, which stand in for the DMA's)."""
    copies = 0.0
    for buf in buffers:
        for name in ("flush", "invalidate"):
            inner = getattr(buf, name)

            def timed(inner=inner) -> None:
                nonlocal copies
                t = time.perf_counter()
                inner()
                copies += time.perf_counter() - t
            setattr(buf, name, timed)
    mmio.reset_counts()
    t0 = time.perf_counter()
    run()
    elapsed = time.perf_counter() - t0
    for buf in buffers:
        for name in ("flush", "invalidate"):
            delattr(buf, name)
    return elapsed - mmio.inner_seconds - copies


def _driver_epoch(samples: np.ndarray, state: GngState) -> dict[str, float]:
    """The ARM's share of an epoch of the whole paper subview as the GNG's training runs it, the graph
    and the parameters on chip from the epoch before: register accesses, counted, and the software time
    on this machine, the MMIO calls and the buffers' copies left out.
    - One epoch at a time (`LoopTrainer.train_epoch`, as `fit` with `tol` and `partial_fit(epochs=1)`
      run it: the samples put on the sample grid, their words, the descriptors and start, the wait,
      status, the tables decoded and compacted into the estimator's graph): the fastest of SOFTWARE_REPEATS warm
      replays against `_ReplaySoc` (`software_us`, used for `projected`), and the epoch against the
      model, where the model's work between the steps leaves the caches cold (`software_in_situ_us`).
    - Back to back (`LoopTrainer.train_epochs` over a fit's epochs, as `fit` without `tol` runs them:
      the sample grid once, then an epoch's order, words, tables): a run's time over its epochs, the
      fastest of SOFTWARE_REPEATS runs against the replay (`software_back_to_back_us`, for `pipelined`).
    The fastest, as for the cpu baseline (`_host_times`): on this VM other work only slows a run down,
    and the figures (times the A9 factor) are the ARM's side of the same comparison."""
    from discmahn_sim.soc import ModelSoc

    dev = ModelSoc(AccelOptions.lanes)
    trainer = LoopTrainer(dev)
    params = GngParams(max_nodes=len(state.weights))  # insertion at its cap: the graph keeps its size
    perm = np.random.default_rng(1).permutation(len(samples))
    order = samples[perm]
    held = trainer.train_epoch(state.weights, np.zeros(len(state.weights)), np.zeros((0, 3), np.int64), 0,
                               order, params)  # the load and a first epoch: the graph on chip from here
    drv = trainer.driver

    def epoch(mmio: CountingMmio) -> None:
        nonlocal held
        drv.mmio = mmio
        held = trainer.train_epoch(held.weights, held.errors, held.edges, held.n_updates, order, params)

    def back_to_back(mmio: CountingMmio) -> None:
        nonlocal held
        drv.mmio = mmio
        for held in trainer.train_epochs(held.weights, held.errors, held.edges, held.n_updates, samples,
                                         [perm] * FIT_EPOCHS, params):
            pass

    real = CountingMmio(dev)
    in_situ = _software_seconds(real, trainer.buffers, lambda: epoch(real))
    accesses = {"writes": real.writes, "reads": real.reads}
    replay = _ReplaySoc(dev)
    drv.interrupt = replay
    spare = trainer.buffers.spare_tables  # in DDR: the same frame for the replay to decode
    dev.mem_write(spare.physical_address, dev.mem_read(drv.tables.physical_address, drv.tables.nbytes))
    warm, back = [], []
    for _ in range(SOFTWARE_REPEATS):
        again = CountingMmio(replay)
        warm.append(_software_seconds(again, trainer.buffers, lambda: epoch(again)))
        assert {"writes": again.writes, "reads": again.reads} == accesses
        again = CountingMmio(replay)
        back.append(_software_seconds(again, trainer.buffers, lambda: back_to_back(again)) / FIT_EPOCHS)
        assert {"writes": again.writes, "reads": again.reads} == {k: v * FIT_EPOCHS for k, v in accesses.items()}
    return {**accesses, "software_us": round(min(warm) * 1e6, 1), "software_in_situ_us": round(in_situ * 1e6, 1),
            "software_back_to_back_us": round(min(back) * 1e6, 1)}


def _arm_epoch(measured: dict[str, float], args: argparse.Namespace, epoch_samples: int) -> dict[str, float]:
    """The ARM's cost of one epoch of the loop design at the published access costs: register accesses,
    one interrupt, the training path's software time (`_driver_epoch`) scaled to the A9; and per sample
    of the paper's epoch."""
    bus_us = (measured["writes"] * args.write_ns + measured["reads"] * args.read_ns) / 1000
    software = measured["software_us"] * args.a9_slowdown
    back = measured["software_back_to_back_us"] * args.a9_slowdown
    total = bus_us + args.irq_us + software
    pynq = (measured["writes"] + measured["reads"]) * args.pynq_mmio_us + args.pynq_irq_us + software
    return {**measured, "bus_us": round(bus_us, 3), "irq_us": args.irq_us, "pynq_irq_us": args.pynq_irq_us,
            "arm_software_us": round(software, 1), "arm_software_back_to_back_us": round(back, 1),
            "us_per_epoch": round(total, 1),
            "pynq_us_per_epoch": round(pynq, 1), "us_per_sample": round(total / epoch_samples, 4),
            "pynq_us_per_sample": round(pynq / epoch_samples, 4),
            "serial_us_per_sample": round((bus_us + args.irq_us) / epoch_samples, 5),
            "software_us_per_sample": round(software / epoch_samples, 5),
            "software_back_to_back_us_per_sample": round(back / epoch_samples, 5)}


def _loop_row(lanes: int, n: int, run: dict, cpu: dict[str, float], arm: dict[str, float],
              args: argparse.Namespace) -> dict:
    """One (L, N) row of the loop design: the fabric's time per sample (wall clock from start to irq on
    the RTL, DMA included; the loop's working cycles where only the model ran) plus the ARM's per-epoch
    cost spread over the epoch's samples, no overlap assumed (`projected`: an epoch at a time, as `fit`
    with an early stop `tol` and `partial_fit(epochs=1)` run), and with epochs back to back (`pipelined`:
    `fit` without `tol`, LoopTrainer.train_epochs over LoopDriver.run_epochs: the ARM's software, one
    epoch's words and the last one's tables decoded and compacted, overlaps the fabric's epoch, so an
    epoch takes the longer of the two, plus the register accesses and the irq between epochs)."""
    fabric = run["wall"] if run["wall"] is not None else run["model"]
    projected = fabric / args.clock_mhz + arm["us_per_sample"]
    pipelined = max(fabric / args.clock_mhz, arm["software_back_to_back_us_per_sample"]) + arm["serial_us_per_sample"]
    cpu_us = cpu["min"]
    # the clock at which epochs back to back take the cpu backend's time (None: the ARM's share alone
    # is slower): how far the clock taken (clock_mhz) is from the line, in this run
    room = cpu_us - arm["serial_us_per_sample"]
    break_even = fabric / room if room > arm["software_back_to_back_us_per_sample"] else None
    cpu_a9 = cpu_us * args.a9_slowdown
    return {"L": lanes, "N": n,
            "cycles_per_sample": round(run["rtl"], 2) if run["rtl"] is not None else None,
            "model_cycles_per_sample": round(run["model"], 2),
            "wall_cycles_per_sample": round(run["wall"], 2) if run["wall"] is not None else None,
            "projected_us_per_sample": round(projected, 4),
            "projected_pynq_us_per_sample": round(fabric / args.clock_mhz + arm["pynq_us_per_sample"], 4),
            "cpu_us_per_sample": cpu_us, "cpu_us_spread": [cpu["min"], cpu["median"], cpu["max"]],
            "model_us_per_sample": round(run["model_us"], 3),
            "cpu_a9_us_per_sample": round(cpu_a9, 3),
            "ratio_projected_to_cpu": round(projected / cpu_us, 3),
            "ratio_projected_to_cpu_a9": round(projected / cpu_a9, 3),
            "pipelined_us_per_sample": round(pipelined, 4),
            "ratio_pipelined_to_cpu": round(pipelined / cpu_us, 3),
            "ratio_pipelined_to_cpu_a9": round(pipelined / cpu_a9, 3),
            "break_even_mhz": None if break_even is None else round(break_even, 1)}


GOAL_L, GOAL_N, GOAL_CYCLES, GOAL_A9_TIMES = 64, 1000, 35, 8  # issue 10's speed goals


def goals(rows: list[dict], resources: list[dict]) -> dict | None:
    """Issue 10's speed goals at L = GOAL_L, N = GOAL_N, judged on this run's figures (None without that
    row): at most GOAL_CYCLES cycles a sample within the Zynq-7020 (None while no xc7 synthesis of that
    L at N_MAX >= N ran), and a time a sample below the cpu backend's and GOAL_A9_TIMES times below its
    A9 estimate, each for `fit`'s epochs back to back (pipelined) and for one epoch at a time
    (projected)."""
    row = next((r for r in rows if (r["L"], r["N"]) == (GOAL_L, GOAL_N)), None)
    if row is None:
        return None
    fits = [r["fits"] for r in resources if r["L"] == GOAL_L and r["family"] == "xc7" and r["N_MAX"] >= GOAL_N]
    cycles = row["cycles_per_sample"] if row["cycles_per_sample"] is not None else row["model_cycles_per_sample"]
    return {"L": GOAL_L, "N": GOAL_N,
            "cycles": {"value": cycles, "bound": GOAL_CYCLES, "fits_zynq_7020": fits[0] if fits else None,
                       "met": (cycles <= GOAL_CYCLES and fits[0]) if fits else None},
            "below_cpu": {mode: row[f"ratio_{mode}_to_cpu"] < 1 for mode in ("pipelined", "projected")},
            "below_cpu_a9": {mode: row[f"ratio_{mode}_to_cpu_a9"] * GOAL_A9_TIMES <= 1
                             for mode in ("pipelined", "projected")}}


def _timing(resources: list[dict], clock_mhz: float) -> dict | None:
    """Which clock the longest register-to-register path supports, and why (the xc7 runs: the Zynq-7020)."""
    xc7 = [r for r in resources if r.get("family", "xc7") == "xc7"]
    if not xc7:
        return None
    longest = max(r["path_cells"] for r in xc7)
    worst = sorted({r["L"] for r in xc7 if r["path_cells"] == longest})
    met = longest <= PATH_BOUND_CELLS
    why = (f"every register-to-register path has at most {PATH_BOUND_CELLS} cells (Yosys ltp after "
           f"synth_xilinx -family xc7; the longest, {longest} cells, at L = {worst}), the bound taken for "
           f"100 MHz on the Zynq-7020: one 42-bit comparison (a LUT and four CARRY4s) and a mux or two per "
           f"cycle" if met else
           f"not shown: the longest register-to-register path has {longest} cells (L = {worst}), over the "
           f"{PATH_BOUND_CELLS} cells taken for 100 MHz; {clock_mhz:.0f} MHz is an assumption")
    return {"bound_cells": PATH_BOUND_CELLS, "longest_path_cells": longest, "bound_met": met,
            "clock_supported_mhz": 100.0 if met else None, "reason": why}


def _paper_samples() -> np.ndarray:
    path = shared_data() / "paper_subview_160x120.png"
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"{path}: cannot read the paper subview")
    ys, xs = np.nonzero(img > 127)
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _start_state(samples: np.ndarray, rng: np.random.Generator) -> GngState:
    pick = rng.choice(len(samples), 2, replace=False)
    return GngState(samples[pick].copy(), np.zeros(2), np.zeros((0, 3), np.int64), 0)


def _grown_state(samples: np.ndarray, n: int, rng: np.random.Generator) -> tuple[GngState, GngParams]:
    """A cpu-trained graph of exactly n nodes (max_nodes = n, so timing epochs do not grow it)."""
    params = GngParams(max_nodes=n)
    state = _start_state(samples, rng)
    for _ in range(50):
        state, _ = CpuBackend().train_epoch(state, samples[rng.permutation(len(samples))], params)
        if len(state.weights) >= n:
            return state, params
    raise InputError(f"the paper subview did not grow {n} GNG nodes in 50 epochs")


CPU_REPEATS = 9  # epochs timed per N for the cpu baseline: the fastest is the baseline (see _host_times)


def _host_times(samples: np.ndarray, nodes: list[int], seed: int, bar) -> dict[int, dict[str, float]]:
    """Measured us per sample of the cpu (float) backend, the baseline, on a graph of each N: CPU_REPEATS
    epochs, each from the same grown graph in its own sample order; their minimum, median and maximum.
    The baseline is the minimum: on this VM other work only ever slows an epoch down (the median of five
    moved from 0.35 to 0.79 us between two runs on an idle machine), so the fastest epoch is the figure
    least disturbed, as `timeit` advises, and the one hardest for the accelerator to beat."""
    rng = np.random.default_rng(seed)
    CpuBackend().train_epoch(_start_state(samples, rng), samples[:500], GngParams())  # compile
    task = bar.add_task("cpu backend", total=len(nodes)) if bar else None
    out = {}
    for n in nodes:
        state, params = _grown_state(samples, n, rng)
        times = []
        for _ in range(CPU_REPEATS):
            order = samples[rng.permutation(len(samples))]
            t0 = time.perf_counter()
            CpuBackend().train_epoch(state.copy(), order, params)
            times.append((time.perf_counter() - t0) / len(order) * 1e6)
        out[n] = {"min": round(min(times), 3), "median": round(float(np.median(times)), 3),
                  "max": round(max(times), 3)}
        if bar:
            bar.advance(task)
    return out


def _synthesis(args: argparse.Namespace, bar) -> tuple[list[dict], dict | None]:
    for tool in ("yosys", "nextpnr-ice40"):
        if shutil.which(tool) is None:
            raise InputError(f"{tool} not found: install it with `apt-get install yosys nextpnr-ice40`")
    runs = [(family, n_max, lane) for family in args.synth_family for n_max in args.synth_n_max
            for lane in args.synth_lanes if lane <= n_max]
    task = bar.add_task("Yosys synth_xilinx", total=len(runs) + 1) if bar else None
    resources = []
    for family, n_max, lane in runs:
        device, budget = DEVICES[family]
        r = xilinx_soc(lane, n_max, family)
        resources.append({"L": lane, "N_MAX": n_max, "family": family, "device": device, **r,
                          "fits": all(r[k] <= budget[k] for k in ("LUT", "FF", "DSP", "BRAM36"))})
        if bar:
            bar.advance(task)
    fmax = _ice40_fmax()
    if bar:
        bar.advance(task)
    return resources, fmax


def _cached(name: str, script: list[str], produce, top: str) -> dict:
    """Run a tool once per revision of what `top` reads (its sources and the spec constants they use:
    discmahn_sim.simulator.source_key) and of the script; the result is kept in build/synth/<name>.json."""
    SYNTH_DIR.mkdir(parents=True, exist_ok=True)
    key = hashlib.sha256((source_key(top) + "\n".join(script)).encode()).hexdigest()
    cache = SYNTH_DIR / f"{name}.json"
    if cache.is_file():
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return saved["result"]
    result = produce()
    cache.write_text(json.dumps({"key": key, "result": result}))
    return result


def rtl_paths(top: str) -> list[Path]:
    """`top`'s Verilog sources, the list the simulators build (discmahn_sim.simulator.SOURCES)."""
    return [REPO_ROOT / "hw" / "rtl" / f for f in SOURCES[top]]


def _synth(name: str, script: list[str], top: str) -> dict:
    """xilinx_report of `top` under `name`, cached per revision of its RTL."""
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log", rtl_paths(top)), top)


def _yosys(script: list[str], log: Path, sources: list[Path]) -> str:
    rtl = REPO_ROOT / "hw" / "rtl"
    reads = [f"read_verilog -I{rtl} {f}" for f in sources]
    proc = subprocess.run(["yosys", "-q", "-l", str(log), "-p", "; ".join(reads + script)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise InputError(f"yosys failed, see {log}")
    return log.read_text()


LUTRAM_LUTS = {"RAM32M": 4, "RAM64M": 4, "RAM32X1D": 2, "RAM64X1D": 2, "RAM128X1D": 4, "RAM256X1S": 4,
               "RAM32X1S": 1, "RAM64X1S": 1, "RAM128X1S": 2, "SRL16E": 1, "SRLC32E": 1}


def xilinx_edges(top: str = "gng_adjacency", n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of a piece of the loop without lanes
    (gng_adjacency, the on-chip edge rows; gng_loop_seq, the sequencer from a search result to the edge
    work and the next sweep's marks), synthesised alone; cached per revision of its RTL."""
    name = f"xilinx_{family}_{top}_N{n_max}"
    script = xilinx_script(top, family, f"chparam -set N_MAX {n_max} {top}")
    return _synth(name, script, top)


def xilinx_loop(lanes: int, n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of gng_loop, the sample loop in fabric with its
    AXI4-Lite register file (kernel, sequencer and adjacency inside); cached per revision of its RTL."""
    name = f"xilinx_{family}_gng_loop_L{lanes}_N{n_max}"
    script = xilinx_script("gng_loop", family, f"chparam -set LANES {lanes} -set N_MAX {n_max} gng_loop")
    return _synth(name, script, "gng_loop")


def xilinx_dma(top: str, family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of a DMA engine (gng_mm2s, gng_s2mm) with the
    spec's widths and burst length; cached per revision of its RTL."""
    name = f"xilinx_{family}_{top}"
    script = xilinx_script(top, family)
    return _synth(name, script, top)


def xilinx_soc(lanes: int, n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of gng_soc: gng_loop between its two DMA
    engines, with the AXI4-Lite forwarding and the DMA registers; cached per revision of its RTL."""
    name = f"xilinx_{family}_gng_soc_L{lanes}_N{n_max}"
    script = xilinx_script("gng_soc", family, f"chparam -set LANES {lanes} -set N_MAX {n_max} gng_soc")
    return _synth(name, script, "gng_soc")


def xilinx_script(top: str, family: str = "xc7", chparam: str = "") -> list[str]:
    """synth_xilinx, the statistics, then the longest register-to-register path of the flattened design:
    with the flip-flops and block RAMs (whose outputs are registered) deleted, every path `ltp` finds
    starts and ends at a register or a port. DSPs are counted as one combinational cell each, whatever
    registers Yosys packed into them (the RTL keeps the registers around its multipliers in the fabric,
    so none are packed). (`ltp -noff` cuts only Yosys' internal flip-flop types, not FDRE.)"""
    return ([chparam] if chparam else []) + [
        f"synth_xilinx -top {top} -family {family} -flatten -noiopad -noclkbuf",
        "stat -tech xilinx", "delete t:FD* t:RAMB* t:URAM*", "ltp"]


def xilinx_report(script: list[str], log: Path, sources: list[Path]) -> dict:
    """Run a xilinx_script; LUTs (LUT RAM and shift registers in LUTs), FFs, DSPs, BRAM36, longest path."""
    SYNTH_DIR.mkdir(parents=True, exist_ok=True)
    text = _yosys(script, log, sources)
    stat = text[text.rfind("Printing statistics"):]
    cells = {m[1]: int(m[2]) for m in re.finditer(r"^\s+(\w+)\s+(\d+)\s*$", stat, re.M)}
    luts = sum(v for k, v in cells.items() if re.fullmatch(r"LUT\d", k))
    luts += sum(cells.get(k, 0) * v for k, v in LUTRAM_LUTS.items())
    ffs = sum(v for k, v in cells.items() if re.fullmatch(r"FD[A-Z]{2}", k))
    bram = sum(v for k, v in cells.items() if re.fullmatch(r"RAMB36E\d", k))
    bram += sum(v for k, v in cells.items() if re.fullmatch(r"RAMB18E\d", k)) / 2
    dsp = sum(v for k, v in cells.items() if re.fullmatch(r"DSP48E\d", k))
    paths = [int(n) for n in re.findall(r"Longest topological path in \S+ \(length=(\d+)\)", text)]
    if not paths:
        raise InputError(f"yosys ltp printed no path, see {log}")
    return {"LUT": luts, "FF": ffs, "DSP": dsp, "BRAM36": bram, "URAM": cells.get("URAM288", 0),
            "path_cells": max(paths)}


def _ice40_fmax() -> dict:
    """nextpnr-ice40 (HX8K, the largest iCE40) fmax: the loop (gng_loop at L = 1, N_MAX = 16) if it fits,
    else the square-root unit alone (iCE40 has no DSPs: the multipliers alone overflow it)."""
    whole = _ice40_run("gng_loop", ["chparam -set LANES 1 -set N_MAX 16 gng_loop"])
    if whole["mhz"] is not None:
        return {"module": "gng_loop L=1 N_MAX=16", **whole}
    part = _ice40_run("gng_isqrt", [])
    return {"module": "gng_isqrt", **part, "note": f"gng_loop L=1 needs {whole['lcs']} of {whole['capacity']} "
            "iCE40 logic cells and cannot be placed"}


def _ice40_run(top: str, params: list[str]) -> dict:
    json_path = SYNTH_DIR / f"ice40_{top}.json"
    script = params + [f"synth_ice40 -top {top} -json {json_path}"]

    def produce() -> dict:
        _yosys(script, SYNTH_DIR / f"ice40_{top}_yosys.log", rtl_paths(top))
        log = SYNTH_DIR / f"ice40_{top}_pnr.log"
        proc = subprocess.run(["nextpnr-ice40", "--hx8k", "--package", "ct256", "--json", str(json_path),
                               "--freq", "50", "--seed", "1", "--timing-allow-fail", "--log", str(log)],
                              capture_output=True, text=True, check=False)
        text = log.read_text() if log.is_file() else ""
        found = re.findall(r"Max frequency for clock\s+'[^']*':\s+([\d.]+) MHz", text)
        used = re.findall(r"ICESTORM_LC:\s+(\d+)/\s*(\d+)", text)
        lcs, capacity = (int(used[-1][0]), int(used[-1][1])) if used else (None, None)
        mhz = float(found[-1]) if proc.returncode == 0 and found else None
        return {"mhz": mhz, "lcs": lcs, "capacity": capacity}

    return _cached(f"ice40_{top}", script, produce, top)


def _print(doc: dict) -> None:
    a = doc["arm_epoch"]
    print_table(f"GNG sample loop in fabric (gng_soc) per sample at {doc['clock_mhz']:.0f} MHz; the ARM per epoch of "
                f"{doc['epoch_samples']} samples: {a['writes']} writes + {a['reads']} reads = {a['bus_us']:.1f} us, "
                f"irq {a['irq_us']:.0f} us, training software on the A9 {a['arm_software_us']:.0f} us an epoch at a time, "
                f"{a['arm_software_back_to_back_us']:.0f} us back to back "
                f"(RTL and model runs: {doc['loop_samples']} samples)",
                ["L", "N", "RTL cycles", "model cycles", "wall cycles", "projected us", "pipelined us",
                 "with PYNQ us", "cpu us", "cpu A9 us (est.)", "model us", "projected / cpu", "pipelined / cpu",
                 "pipelined / cpu A9", "break-even MHz"],
                [[r["L"], r["N"], _fmt(r["cycles_per_sample"], 1), _fmt(r["model_cycles_per_sample"], 1),
                  _fmt(r["wall_cycles_per_sample"], 1), f"{r['projected_us_per_sample']:.3f}",
                  f"{r['pipelined_us_per_sample']:.3f}", f"{r['projected_pynq_us_per_sample']:.3f}",
                  f"{r['cpu_us_per_sample']:.3f}", f"{r['cpu_a9_us_per_sample']:.3f}", f"{r['model_us_per_sample']:.2f}",
                  f"{r['ratio_projected_to_cpu']:.3f}", f"{r['ratio_pipelined_to_cpu']:.3f}",
                  f"{r['ratio_pipelined_to_cpu_a9']:.3f}", _fmt(r["break_even_mhz"], 1)] for r in doc["rows"]])
    print("pipelined: epochs back to back (fit without tol: LoopTrainer.train_epochs, double-buffered), the "
          "ARM's software beside the fabric's epoch; projected: one epoch at a time (fit with tol, "
          "partial_fit of one epoch), nothing overlapped; break-even: the clock at which pipelined equals the cpu "
          "backend's time in this run")
    spreads = sorted({(r["N"], *r["cpu_us_spread"]) for r in doc["rows"]})
    print("cpu us: the fastest of the cpu backend's epochs in this run (min / median / max: "
          + ", ".join(f"N = {n}: {lo:.3f} / {mid:.3f} / {hi:.3f}" for n, lo, mid, hi in spreads) + ")")
    print(f"cpu on the Cortex-A9: {doc['cpu_a9']['method']} ({doc['cpu_a9']['slowdown']:g}x)")
    for family, (device, dev) in DEVICES.items():
        rows = [r for r in doc["resources"] if r["family"] == family]
        if not rows:
            continue
        print_table(f"Yosys synth_xilinx -family {family} against the {device}",
                    ["L", "N_MAX", "LUT", "FF", "DSP", "BRAM36", "LUT share", "DSP share", "fits",
                     "longest path (cells)"],
                    [[r["L"], r["N_MAX"], r["LUT"], r["FF"], r["DSP"], r["BRAM36"], f"{r['LUT'] / dev['LUT']:.1%}",
                      f"{r['DSP'] / dev['DSP']:.1%}", "yes" if r["fits"] else "no", r["path_cells"]]
                     for r in rows] +
                    [["device", "", dev["LUT"], dev["FF"], dev["DSP"], dev["BRAM36"], "100%", "100%", "", ""]])
    if doc["timing"]:
        print(f"clock: {doc['timing']['reason']}")
    g = doc["goals"]
    if g is not None:
        def said(met: bool | None) -> str:
            return "not known (no synthesis)" if met is None else "met" if met else "NOT met"
        print(f"issue 10's goals at L = {g['L']}, N = {g['N']}: at most {g['cycles']['bound']} cycles a sample "
              f"within the Zynq-7020 ({g['cycles']['value']:.2f}) {said(g['cycles']['met'])}; below the cpu "
              f"backend {said(g['below_cpu']['pipelined'])} back to back, {said(g['below_cpu']['projected'])} "
              f"one epoch at a time; {GOAL_A9_TIMES}x below its A9 estimate {said(g['below_cpu_a9']['pipelined'])} "
              f"back to back, {said(g['below_cpu_a9']['projected'])} one epoch at a time")
    f = doc["fmax_ice40"]
    if f is not None:
        mhz = f"{f['mhz']:.1f} MHz" if f["mhz"] is not None else "not placed"
        print(f"nextpnr-ice40 HX8K fmax of {f['module']}: {mhz} (a relative indicator only"
              f"{'; ' + f['note'] if 'note' in f else ''})")
