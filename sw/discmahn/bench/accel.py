"""`bench accel`: the GNG accelerator's cycles per sample (RTL simulation against the model's prediction),
projected time per sample at a stated clock, MMIO cost and ARM software time, against the cpu and model
backends measured here and a Cortex-A9 estimate of the cpu loop; Yosys synth_xilinx resources and
longest register-to-register path for a Zynq-7020, and a nextpnr-ice40 fmax (a relative indicator).

The access costs default to the published figures (docs/accelerator.md): 160 ns per 32-bit write (the
Zynq-7000 TRM, UG585, gives CPU programmed I/O to the PL at under 25 MB/s), 300 ns per read round trip
through the GP port, tens of microseconds per access through PYNQ's Python MMIO. The access counts and
the driver's own software time per sample are measured from a real training run of the driver (model
backend, insertions and epoch load/unload included); the software time is scaled to the Cortex-A9 by a
stated, overridable factor.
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
from discmahn.config import AccelOptions
from discmahn.errors import InputError
from discmahn.gng.accel import AccelBackend
from discmahn.gng.cpu import CpuBackend
from discmahn.gng.params import GngParams, GngState
from discmahn.paths import REPO_ROOT, shared_data
from discmahn_driver.accelerator import Accelerator, NodeWord
from discmahn_driver.errors import DriverError
from discmahn_driver.mmio import CountingMmio
from discmahn_driver.training import GngTrainer
from discmahn_models.spec import SPEC
from discmahn_sim.model_mmio import ModelMmio

ZYNQ_7020 = {"LUT": 53200, "FF": 106400, "DSP": 220, "BRAM36": 140}
# Zynq UltraScale+ ZU3EG (DS891): 70,560 LUTs, 141,120 FFs, 360 DSP48E2, 216 BRAM36, no UltraRAM
ZU3EG = {"LUT": 70560, "FF": 141120, "DSP": 360, "BRAM36": 216}
DEVICES = {"xc7": ("Zynq-7020", ZYNQ_7020), "xcup": ("ZU3EG", ZU3EG)}  # synth_xilinx -family: budget
RTL_SOURCES = ["gng_isqrt.v", "gng_kernel.v", "gng_accel.v"]
SYNTH_DIR = REPO_ROOT / "build" / "synth"
NEIGHBOURS_PER_SAMPLE = 6  # a 2-D GNG keeps about six edges per node
PATH_BOUND_CELLS = 10      # the longest register-to-register path (Yosys ltp) that 100 MHz allows


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("accel", help="GNG accelerator: cycles, projected time, resources, fmax")
    p.add_argument("--nodes", type=_int_list, default=[100, 500, 1000], help="active node counts N")
    p.add_argument("--lanes", type=_int_list, default=[1, 4, 16, 32], help="distance lanes L")
    a = AccelOptions()
    p.add_argument("--clock-mhz", type=float, default=a.clock_mhz)
    p.add_argument("--write-ns", type=float, default=a.write_ns,
                   help="one 32-bit MMIO write, Cortex-A9 to PL (UG585: programmed I/O under 25 MB/s)")
    p.add_argument("--read-ns", type=float, default=a.read_ns, help="one MMIO read round trip through the GP port")
    p.add_argument("--pynq-mmio-us", type=float, default=a.pynq_mmio_us,
                   help="one access through PYNQ's Python MMIO (tens of microseconds)")
    p.add_argument("--a9-slowdown", type=float, default=a.a9_slowdown,
                   help="Cortex-A9 (667 MHz) time over this machine's for the same code (an estimate)")
    p.add_argument("--samples", type=int, default=100, help="samples per (L, N) through the RTL")
    p.add_argument("--sim", choices=["verilator", "icarus"], default="verilator")
    p.add_argument("--no-synth", action="store_true", help="skip Yosys and nextpnr")
    p.add_argument("--synth-lanes", type=_int_list, default=[16, 32, 64], help="lane counts L synthesised")
    p.add_argument("--synth-n-max", type=_int_list, default=[1024, 256], help="N_MAX values synthesised")
    p.add_argument("--synth-family", type=lambda t: t.split(","), default=["xc7", "xcup"],
                   help="synth_xilinx families: xc7 (Zynq-7020 budget), xcup (ZU3EG budget)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _int_list(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def run(args: argparse.Namespace) -> int:
    if max(args.nodes) > SPEC["N_MAX"] or min(args.nodes) < 2 or args.samples < 1:
        raise InputError(f"--nodes must lie in 2..{SPEC['N_MAX']} and --samples must be positive")
    if min(args.write_ns, args.read_ns, args.pynq_mmio_us) < 0 or args.clock_mhz <= 0 or args.a9_slowdown <= 0:
        raise InputError("access costs must be non-negative, --clock-mhz and --a9-slowdown positive")
    samples = _paper_samples()
    with progress_bar(not args.json) as bar:
        driver = _driver_per_sample(samples, args.seed)
        host = _host_times(samples, args.nodes, args.seed, bar)
        cycles = _cycles(args, bar)
        resources, fmax = ([], None) if args.no_synth else _synthesis(args, bar)
    mmio = _mmio_costs(driver, args)
    rows = [_row(lanes, n, rtl, model, host[n], mmio, args) for (lanes, n), (rtl, model) in sorted(cycles.items())]
    doc = {"rows": rows, "resources": resources, "clock_mhz": args.clock_mhz,
           "timing": _timing(resources, args.clock_mhz), "mmio": mmio,
           "devices": {fam: {"name": name, **budget} for fam, (name, budget) in DEVICES.items()},
           "cpu_a9": {"slowdown": args.a9_slowdown,
                      "method": "the cpu backend's time measured here times --a9-slowdown"},
           "fmax_ice40": fmax}
    if args.json:
        print(json.dumps(doc))
    else:
        _print(doc)
    return 0


def _mmio_costs(driver: dict[str, float], args: argparse.Namespace) -> dict[str, float]:
    """Per-sample ARM cost of the per-sample MMIO design: bus accesses and the driver's own software."""
    bus_us = (driver["writes"] * args.write_ns + driver["reads"] * args.read_ns) / 1000
    accesses = driver["writes"] + driver["reads"]
    return {**driver, "write_ns": args.write_ns, "read_ns": args.read_ns, "us_per_sample": round(bus_us, 4),
            "pynq_mmio_us": args.pynq_mmio_us, "pynq_us_per_sample": round(accesses * args.pynq_mmio_us, 3),
            "arm_software_us_per_sample": round(driver["software_us_per_sample"] * args.a9_slowdown, 3)}


def _row(lanes: int, n: int, rtl: float, model: float, host: dict[str, float], mmio: dict[str, float],
         args: argparse.Namespace) -> dict:
    """One (L, N) row: kernel time plus bus accesses plus the ARM's software time, no overlap assumed."""
    arm = mmio["us_per_sample"] + mmio["arm_software_us_per_sample"]
    projected = rtl / args.clock_mhz + arm
    cpu_a9 = host["cpu"] * args.a9_slowdown
    return {"L": lanes, "N": n, "cycles_per_sample": rtl, "model_cycles_per_sample": model,
            "projected_us_per_sample": round(projected, 4),
            "projected_pynq_us_per_sample": round(rtl / args.clock_mhz + mmio["pynq_us_per_sample"]
                                                  + mmio["arm_software_us_per_sample"], 3),
            "cpu_us_per_sample": host["cpu"], "model_us_per_sample": host["model"],
            "cpu_a9_us_per_sample": round(cpu_a9, 3),
            "ratio_projected_to_cpu": round(projected / host["cpu"], 3),
            "ratio_projected_to_cpu_a9": round(projected / cpu_a9, 3)}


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


def _driver_per_sample(samples: np.ndarray, seed: int) -> dict[str, float]:
    """MMIO reads and writes per sample of the driver's training loop (third epoch of the paper subview),
    and the driver's own software time per sample on this machine: the epoch's time less the time spent
    inside the MMIO calls (the model standing in for the device)."""
    rng = np.random.default_rng(seed)
    state = _start_state(samples, rng)
    mmio = CountingMmio(ModelMmio(lanes=AccelOptions.lanes))
    trainer = GngTrainer(Accelerator(mmio))
    for _ in range(3):
        mmio.reset_counts()
        t0 = time.perf_counter()
        r = trainer.train_epoch(state.weights, state.errors, state.edges, state.n_updates,
                                samples[rng.permutation(len(samples))], GngParams())
        elapsed = time.perf_counter() - t0
        state = GngState(r.weights, r.errors, r.edges, r.n_updates)
    per = len(samples)
    return {"reads": round(mmio.reads / per, 3), "writes": round(mmio.writes / per, 3),
            "software_us_per_sample": round((elapsed - mmio.inner_seconds) / per * 1e6, 3)}


def _grown_state(samples: np.ndarray, n: int, rng: np.random.Generator) -> tuple[GngState, GngParams]:
    """A cpu-trained graph of exactly n nodes (max_nodes = n, so timing epochs do not grow it)."""
    params = GngParams(max_nodes=n)
    state = _start_state(samples, rng)
    for _ in range(50):
        state, _ = CpuBackend().train_epoch(state, samples[rng.permutation(len(samples))], params)
        if len(state.weights) >= n:
            return state, params
    raise InputError(f"the paper subview did not grow {n} GNG nodes in 50 epochs")


def _host_times(samples: np.ndarray, nodes: list[int], seed: int, bar) -> dict[int, dict[str, float]]:
    """Measured us per sample of the cpu (float) and model (driver + fixed-point model) backends."""
    rng = np.random.default_rng(seed)
    CpuBackend().train_epoch(_start_state(samples, rng), samples[:500], GngParams())  # compile
    task = bar.add_task("cpu and model backends", total=len(nodes)) if bar else None
    out = {}
    for n in nodes:
        state, params = _grown_state(samples, n, rng)
        order = samples[rng.permutation(len(samples))]
        times = {}
        for name, backend in (("cpu", CpuBackend()), ("model", AccelBackend("model", lanes=AccelOptions.lanes))):
            t0 = time.perf_counter()
            backend.train_epoch(state.copy(), order, params)
            times[name] = round((time.perf_counter() - t0) / len(order) * 1e6, 3)
        out[n] = times
        if bar:
            bar.advance(task)
    return out


def _drive(accel: Accelerator, n: int, count: int, seed: int) -> float:
    """Mean cycles of the per-sample command (marks + search sweep with decay) over n random nodes."""
    rng = np.random.default_rng(seed)
    accel.clear()
    accel.configure(n, 13107, 3277, 65208, 0)
    coords = rng.integers(0, 160 << 8, size=(n, 2))
    for slot, (x, y) in enumerate(coords):
        accel.write_node(slot, NodeWord(int(x), int(y), 0, True))
    total = 0
    for _ in range(count):
        accel.push_marks(sorted(rng.choice(n, min(NEIGHBOURS_PER_SAMPLE, n), replace=False).tolist()), [])
        accel.sweep(int(rng.integers(0, 160)), int(rng.integers(0, 120)), decay=True, search=True)
        total += accel.cycles()
    return total / count


def _cycles(args: argparse.Namespace, bar) -> dict[tuple[int, int], tuple[float, float]]:
    """(L, N) -> (RTL cycles per sample, model cycles per sample), same command stream for both."""
    from discmahn_sim.rtl_mmio import RtlMmio

    task = bar.add_task(f"RTL ({args.sim}) cycles", total=len(args.lanes) * len(args.nodes)) if bar else None
    out = {}
    for lanes in args.lanes:
        try:
            rtl = RtlMmio(lanes, SPEC["N_MAX"], args.sim)
        except DriverError as exc:
            raise InputError(str(exc)) from exc
        try:
            for n in args.nodes:
                measured = _drive(Accelerator(rtl), n, args.samples, args.seed)
                predicted = _drive(Accelerator(ModelMmio(lanes)), n, args.samples, args.seed)
                out[(lanes, n)] = (measured, predicted)
                if bar:
                    bar.advance(task)
        finally:
            rtl.close()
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
        r = _xilinx(lane, n_max, family)
        resources.append({"L": lane, "N_MAX": n_max, "family": family, "device": device, **r,
                          "fits": all(r[k] <= budget[k] for k in ("LUT", "FF", "DSP", "BRAM36"))})
        if bar:
            bar.advance(task)
    fmax = _ice40_fmax()
    if bar:
        bar.advance(task)
    return resources, fmax


def _cached(name: str, script: list[str], produce, files: list[str] = RTL_SOURCES) -> dict:
    """Run a tool once per revision of the RTL `files`; the result is kept in build/synth/<name>.json."""
    SYNTH_DIR.mkdir(parents=True, exist_ok=True)
    text = "".join((REPO_ROOT / "hw" / "rtl" / f).read_text() for f in files + ["gng_spec.vh"])
    key = hashlib.sha256((text + "\n".join(script)).encode()).hexdigest()  # the RTL's and the script's hash
    cache = SYNTH_DIR / f"{name}.json"
    if cache.is_file():
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return saved["result"]
    result = produce()
    cache.write_text(json.dumps({"key": key, "result": result}))
    return result


def _yosys(script: list[str], log: Path, sources: list[Path] | None = None) -> str:
    rtl = REPO_ROOT / "hw" / "rtl"
    reads = [f"read_verilog -I{rtl} {f}" for f in (sources or [rtl / f for f in RTL_SOURCES])]
    proc = subprocess.run(["yosys", "-q", "-l", str(log), "-p", "; ".join(reads + script)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise InputError(f"yosys failed, see {log}")
    return log.read_text()


LUTRAM_LUTS = {"RAM32M": 4, "RAM64M": 4, "RAM32X1D": 2, "RAM64X1D": 2, "RAM128X1D": 4, "RAM256X1S": 4,
               "RAM32X1S": 1, "RAM64X1S": 1, "RAM128X1S": 2, "SRL16E": 1, "SRLC32E": 1}


def _xilinx(lanes: int, n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of gng_accel (cached per RTL revision)."""
    name = f"xilinx_{family}_L{lanes}_N{n_max}"
    script = xilinx_script("gng_accel", family, f"chparam -set LANES {lanes} -set N_MAX {n_max} gng_accel")
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log"))


EDGE_SOURCES = {"gng_adjacency": ["gng_adjacency.v"], "gng_update": ["gng_adjacency.v", "gng_update.v"],
                "gng_update_axil": ["gng_adjacency.v", "gng_update.v", "gng_update_axil.v"],
                "gng_loop_seq": ["gng_adjacency.v", "gng_loop_seq.v"]}


def xilinx_edges(top: str = "gng_adjacency", n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of the whole-loop design's built pieces
    (gng_adjacency, the on-chip edge rows; gng_update, the streaming update engine around them;
    gng_update_axil, the engine with its AXI4-Lite register file; gng_loop_seq, the sequencer from a
    search result to the edge work and the next sweep's marks), not yet in gng_accel; cached per
    revision of their RTL."""
    name = f"xilinx_{family}_{top}_N{n_max}"
    script = xilinx_script(top, family, f"chparam -set N_MAX {n_max} {top}")
    sources = [REPO_ROOT / "hw" / "rtl" / f for f in EDGE_SOURCES[top]]
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log", sources),
                   EDGE_SOURCES[top])


LOOP_SOURCES = ["gng_isqrt.v", "gng_kernel.v", "gng_adjacency.v", "gng_loop_seq.v", "gng_loop_core.v", "gng_loop.v"]


def xilinx_loop(lanes: int, n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of gng_loop, the sample loop in fabric with its
    AXI4-Lite register file (kernel, sequencer and adjacency inside); cached per revision of its RTL."""
    name = f"xilinx_{family}_gng_loop_L{lanes}_N{n_max}"
    script = xilinx_script("gng_loop", family, f"chparam -set LANES {lanes} -set N_MAX {n_max} gng_loop")
    sources = [REPO_ROOT / "hw" / "rtl" / f for f in LOOP_SOURCES]
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log", sources), LOOP_SOURCES)


DMA_SOURCES = {"gng_mm2s": ["gng_mm2s.v"], "gng_s2mm": ["gng_s2mm.v"]}


def xilinx_dma(top: str, family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of a DMA engine (gng_mm2s, gng_s2mm) with the
    spec's widths and burst length; cached per revision of its RTL."""
    name = f"xilinx_{family}_{top}"
    script = xilinx_script(top, family)
    sources = [REPO_ROOT / "hw" / "rtl" / f for f in DMA_SOURCES[top]]
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log", sources), DMA_SOURCES[top])


SOC_SOURCES = LOOP_SOURCES + ["gng_mm2s.v", "gng_s2mm.v", "gng_soc.v"]


def xilinx_soc(lanes: int, n_max: int = SPEC["N_MAX"], family: str = "xc7") -> dict:
    """Resources and the longest register-to-register path of gng_soc: gng_loop between its two DMA
    engines, with the AXI4-Lite forwarding and the DMA registers; cached per revision of its RTL."""
    name = f"xilinx_{family}_gng_soc_L{lanes}_N{n_max}"
    script = xilinx_script("gng_soc", family, f"chparam -set LANES {lanes} -set N_MAX {n_max} gng_soc")
    sources = [REPO_ROOT / "hw" / "rtl" / f for f in SOC_SOURCES]
    return _cached(name, script, lambda: xilinx_report(script, SYNTH_DIR / f"{name}.log", sources), SOC_SOURCES)


def xilinx_script(top: str, family: str = "xc7", chparam: str = "") -> list[str]:
    """synth_xilinx, the statistics, then the longest register-to-register path of the flattened design:
    with the flip-flops and block RAMs (whose outputs are registered) deleted, every path `ltp` finds
    starts and ends at a register or a port. DSPs are counted as one combinational cell each, whatever
    registers Yosys packed into them (the RTL keeps the registers around its multipliers in the fabric,
    so none are packed). (`ltp -noff` cuts only Yosys' internal flip-flop types, not FDRE.)"""
    return ([chparam] if chparam else []) + [
        f"synth_xilinx -top {top} -family {family} -flatten -noiopad -noclkbuf",
        "stat -tech xilinx", "delete t:FD* t:RAMB* t:URAM*", "ltp"]


def xilinx_report(script: list[str], log: Path, sources: list[Path] | None = None) -> dict:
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
    """nextpnr-ice40 (HX8K, the largest iCE40) fmax: the whole accelerator at L=1 if it fits, else the
    square-root unit alone (iCE40 has no DSPs: the multipliers alone overflow it)."""
    whole = _ice40_run("gng_accel", ["chparam -set LANES 1 gng_accel"])
    if whole["mhz"] is not None:
        return {"module": "gng_accel L=1", **whole}
    part = _ice40_run("gng_isqrt", [])
    return {"module": "gng_isqrt", **part, "note": f"gng_accel L=1 needs {whole['lcs']} of {whole['capacity']} "
            "iCE40 logic cells and cannot be placed"}


def _ice40_run(top: str, params: list[str]) -> dict:
    json_path = SYNTH_DIR / f"ice40_{top}.json"
    script = params + [f"synth_ice40 -top {top} -json {json_path}"]

    def produce() -> dict:
        _yosys(script, SYNTH_DIR / f"ice40_{top}_yosys.log")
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

    return _cached(f"ice40_{top}", script, produce)


def _print(doc: dict) -> None:
    m = doc["mmio"]
    print_table(f"GNG accelerator per sample at {doc['clock_mhz']:.0f} MHz (ARM: {m['writes']} writes x "
                f"{m['write_ns']:.0f} ns + {m['reads']} reads x {m['read_ns']:.0f} ns = {m['us_per_sample']:.3f} us, "
                f"driver software {m['arm_software_us_per_sample']:.3f} us on the A9)",
                ["L", "N", "RTL cycles", "model cycles", "projected us", "with PYNQ MMIO us", "cpu us",
                 "cpu A9 us (est.)", "model us", "projected / cpu", "projected / cpu A9"],
                [[r["L"], r["N"], f"{r['cycles_per_sample']:.1f}", f"{r['model_cycles_per_sample']:.1f}",
                  f"{r['projected_us_per_sample']:.3f}", f"{r['projected_pynq_us_per_sample']:.1f}",
                  f"{r['cpu_us_per_sample']:.3f}", f"{r['cpu_a9_us_per_sample']:.3f}",
                  f"{r['model_us_per_sample']:.2f}", f"{r['ratio_projected_to_cpu']:.2f}",
                  f"{r['ratio_projected_to_cpu_a9']:.2f}"] for r in doc["rows"]])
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
    f = doc["fmax_ice40"]
    if f is not None:
        mhz = f"{f['mhz']:.1f} MHz" if f["mhz"] is not None else "not placed"
        print(f"nextpnr-ice40 HX8K fmax of {f['module']}: {mhz} (a relative indicator only"
              f"{'; ' + f['note'] if 'note' in f else ''})")
