"""The `model` and `rtl` backends end to end: the map's backends on the loop in fabric (LoopBackend: graph
on chip, RTL == model bit for bit under both simulators, `discmahn-soc map --backend model|rtl`
byte-identical), the per-epoch driver on gng_soc, and missing simulators reported."""
from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from discmahn.cli import main
from discmahn.errors import InputError
from discmahn.gng.accel import LoopBackend, loop_device
from discmahn.gng.params import GngParams, GngState
from discmahn_driver.fixedpoint import min_dist2_fixed
from discmahn_driver.loop_training import LoopTrainer
from discmahn_driver.mmio import CountingMmio
from discmahn_models.spec import SPEC
from discmahn_sim import simulator
from discmahn_sim.errors import SimulatorError


def _crop_samples(shared_dir, w: int, h: int) -> np.ndarray:
    img = cv2.imread(str(shared_dir / "paper_subview_160x120.png"), cv2.IMREAD_GRAYSCALE)[:h, :w]
    ys, xs = np.nonzero(img > 127)
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _start(samples: np.ndarray, seed: int) -> tuple[GngState, np.ndarray]:
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(samples), 2, replace=False)
    state = GngState(samples[pick].copy(), np.zeros(2), np.zeros((0, 3), np.int64), 0)
    return state, samples[rng.permutation(len(samples))]


def _train(backend: LoopBackend, state: GngState, order: np.ndarray, params: GngParams, epochs: int):
    means = []
    try:
        for _ in range(epochs):
            state, mean = backend.train_epoch(state, order, params)
            means.append(mean)
    finally:
        backend.close()
    return state, means


def test_model_backend_returns_a_compact_graph(shared_dir):
    samples = _crop_samples(shared_dir, 60, 40)
    state, order = _start(samples, 1)
    params = GngParams(max_nodes=40, n_iter_before_neuron_added=50)
    out, means = _train(LoopBackend("model", lanes=4), state, order, params, 2)
    k = len(out.weights)
    assert 2 < k <= 40 and out.n_updates == 2 * len(samples)
    assert np.all(out.edges[:, 0] < out.edges[:, 1]) and out.edges[:, 1].max() < k
    assert means[1] < means[0]


@pytest.mark.sim
@pytest.mark.parametrize("sim, n_samples", [("verilator", None), ("icarus", 150)])
def test_rtl_equals_model_bit_for_bit(shared_dir, sim, n_samples):
    samples = _crop_samples(shared_dir, 40, 30)
    state, order = _start(samples, 2)
    order = order[:n_samples]
    params = GngParams(max_nodes=30, n_iter_before_neuron_added=40)
    model, model_means = _train(LoopBackend("model", lanes=16), state, order, params, 2)
    rtl, rtl_means = _train(LoopBackend("rtl", lanes=16, sim=sim), state, order, params, 2)
    assert np.array_equal(model.weights, rtl.weights)
    assert np.array_equal(model.errors, rtl.errors)
    assert np.array_equal(model.edges, rtl.edges)
    assert model_means == rtl_means and model.n_updates == rtl.n_updates


@pytest.mark.sim
def test_map_cli_model_and_rtl_write_identical_graphs(tmp_path, shared_dir):
    # the loop design since hw-int (make_backend("model" | "rtl") is a LoopBackend); a 64 px view trained
    # on its half-size downscale: fractional samples, so the sample grid too (as few samples as one pixel
    # a cell, which kept the RTL run at about 15 s)
    common = ["map", "--movingai", str(shared_dir / "movingai" / "maze-32-32-4.map"), "--cell-px", "2",
              "--gng-scale", "0.5", "--grid", "1x1", "--epochs", "2", "--max-nodes", "60", "--quiet",
              "--seed", "3"]
    before = set(_children())
    for backend in ("model", "rtl"):
        assert main(common + ["--backend", backend, "--out", str(tmp_path / backend)]) == 0
    assert set(_children()) <= before, "the map command left its simulator running"
    model = (tmp_path / "model" / "graph.json").read_bytes()
    assert model == (tmp_path / "rtl" / "graph.json").read_bytes()


def _children() -> list[int]:
    """Live (not zombie) child processes of this one, from /proc."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == os.getpid() and fields[0] != "Z":
            kids.append(int(stat.parent.name))
    return kids


def test_missing_icarus_is_one_line_with_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(SimulatorError, match="apt-get install iverilog"):
        simulator.check_simulator("icarus")


def test_bench_tests_counts_what_cocotb_will_run(tmp_path):
    """The runners expect the tests a bench defines, counted from its source: a plain test once, a
    parametrized one per combination, helpers not at all; a filter keeps the names it matches."""
    bench = tmp_path / "tb_x.py"
    bench.write_text("import cocotb\n\n@cocotb.test()\nasync def one(dut):\n    pass\n\n"
                     "@cocotb.test(timeout_time=1, timeout_unit='ms')\n@cocotb.parametrize(a=[1, 2, 3], b=['x', 'y'])\n"
                     "async def grid(dut, a, b):\n    pass\n\nasync def helper(dut):\n    pass\n")
    assert simulator.bench_tests(bench) == 7
    assert simulator.bench_tests(bench, "grid|nothing") == 6 and simulator.bench_tests(bench, "^one$") == 1


def test_bad_params_become_input_errors(shared_dir):
    samples = _crop_samples(shared_dir, 40, 30)
    state, order = _start(samples, 0)
    with pytest.raises(InputError, match="step"):
        LoopBackend("model").train_epoch(state, order, GngParams(step=1.5))
    with pytest.raises(InputError, match="max_nodes"):
        LoopBackend("model").train_epoch(state, order, GngParams(max_nodes=5000))
    with pytest.raises(InputError):
        LoopBackend("fpga")


def _loop_epochs(kind: str, sim: str, points: list[np.ndarray], nodes: np.ndarray, min_dist2: int = 0,
                 pipelined: bool = False, **ins: int):
    """The epochs one after the other (`run_epoch`, the slots in use read after each) or back to back
    (`run_epochs`, double-buffered: no count between them)."""
    from discmahn.gng.accel import loop_device
    from discmahn_driver.fixedpoint import inv_decay_to_fixed
    from discmahn_driver.loop import LoopDriver, NodeWord, table_words

    dev = loop_device(kind, lanes=4, n_max=16, sim=sim)
    try:
        drv = LoopDriver(dev, dev.allocate(4096), dev.allocate(table_words(16, 8)), interrupt=dev)
        # the paper's rates in Q1.16 and 1 / decay in Q2.30, max_age 50
        drv.configure(len(nodes), 26214, 393, inv_decay_to_fixed("decay", 0.995), min_dist2, 50, **ins)
        drv.load([NodeWord(int(x) << 8, int(y) << 8, 0, True) for x, y in nodes])
        if pipelined:
            tables = list(drv.run_epochs(points, dev.allocate(4096), dev.allocate(table_words(16, 8))))
            return tables, drv.cycles()[0], []
        tables, counts = [], []
        for p in points:
            tables.append(drv.run_epoch(p))
            counts.append(drv.nodes())
        return tables, drv.cycles()[0], counts
    finally:
        dev.close()


@pytest.mark.sim
@pytest.mark.parametrize("sim", ["verilator", "icarus"])
def test_loop_driver_on_the_rtl_equals_the_model(shared_dir, sim):
    """The per-epoch driver against gng_soc in the simulator (DDR an AxiRam, the irq waited for), its
    epochs back to back and double-buffered (`run_epochs`), and against the model one epoch after the
    other: the same tables after each of two epochs on the paper's subview, graph kept, with a minimum
    distance of 1.5 px (Q25.16 squared) that skips some samples: the tail's update count and distance sum
    equal too."""
    samples = _crop_samples(shared_dir, 40, 30).astype(np.int64)
    rng = np.random.default_rng(8)
    nodes = samples[rng.choice(len(samples), 16, replace=False)]
    points = [samples[rng.permutation(len(samples))[:150]] for _ in range(2)]
    min_dist2 = min_dist2_fixed(1.5)
    model, model_cycles, _ = _loop_epochs("model", sim, points, nodes, min_dist2)
    rtl, rtl_cycles, _ = _loop_epochs("rtl", sim, points, nodes, min_dist2, pipelined=True)
    assert rtl == model and rtl_cycles == model_cycles  # LoopTables' == compares updates and distance_sum
    assert any(len(t.edges) for t in rtl) and model[0] != model[1]
    assert all(0 < t.updates < len(p) and t.distance_sum > 0 for t, p in zip(rtl, points)), [t.updates for t in rtl]


@pytest.mark.sim
def test_loop_driver_with_insertion_on_the_rtl_equals_the_model(shared_dir):
    """Insertion on (lambda 40, max_nodes 12, the paper's split 0.5 in Q1.16) from 3 nodes, gng_soc under
    Verilator and the model behind the same driver: the node count grows over three epochs to the cap,
    the tables and the loop's cycles are equal, and NODES reads back the slots of each write-back."""
    samples = _crop_samples(shared_dir, 40, 30).astype(np.int64)
    rng = np.random.default_rng(9)
    nodes = samples[rng.choice(len(samples), 3, replace=False)]
    points = [samples[rng.permutation(len(samples))[:200]] for _ in range(3)]
    ins = {"lam": 40, "max_nodes": 12, "split": 32768}
    model, model_cycles, model_counts = _loop_epochs("model", "verilator", points, nodes, **ins)
    rtl, rtl_cycles, rtl_counts = _loop_epochs("rtl", "verilator", points, nodes, **ins)
    assert rtl == model and rtl_cycles == model_cycles and rtl_counts == model_counts
    assert rtl_counts == [len(t.nodes) for t in rtl]
    live = [int(t.nodes[:, 3].sum()) for t in rtl]
    assert 3 < live[0] < live[-1] == 12, live


# ---------------------------------------------------------------- the map's backends: the loop in fabric
class _CountedSoc(CountingMmio):
    """A device whose register accesses are counted (its DDR allocator and irq passed through)."""

    def __init__(self, dev):
        super().__init__(dev)
        self.allocate, self.wait, self.close = dev.allocate, dev.wait, dev.close


def test_map_backends_are_the_loop_design():
    from discmahn.gng.backends import make_backend

    assert all(isinstance(make_backend(kind), LoopBackend) for kind in ("model", "rtl"))


def test_loop_trainer_keeps_the_graph_on_chip(shared_dir):
    """Three epochs from two nodes: the graph grows by insertion in the fabric up to max_nodes, comes back
    compact (valid slots, edges i < j within range), n_updates counts the samples (min distance 0: none
    skipped), the mean distance (from the write-back's tail) falls as the graph grows, and epochs after
    the first are 6 writes and 3 reads (no reload, no parameters: the graph and the configuration stay on
    chip)."""
    from discmahn_driver.loop_training import LoopTrainer

    samples = _crop_samples(shared_dir, 60, 40)
    state, order = _start(samples, 1)
    params = GngParams(max_nodes=40, n_iter_before_neuron_added=50)
    dev = _CountedSoc(loop_device("model", lanes=4, n_max=64))
    trainer = LoopTrainer(dev)
    w, e, g, n = state.weights, state.errors, state.edges, state.n_updates
    sizes, counts, means = [], [], []
    for _ in range(3):
        dev.reset_counts()
        r = trainer.train_epoch(w, e, g, n, order, params)
        counts.append((dev.writes, dev.reads))
        w, e, g, n = r.weights, r.errors, r.edges, r.n_updates
        sizes.append(len(w))
        means.append(r.mean_distance)
        assert len(e) == len(w)
        assert np.all(g[:, 0] < g[:, 1]) and g[:, 1].max() < len(w)
    assert 2 < sizes[0] < sizes[-1] == 40 and n == 3 * len(samples)
    assert 0 < means[-1] < means[0], means
    assert counts[1:] == [(6, 3), (6, 3)] and counts[0][0] > 6


def _same(a: GngState, b: GngState) -> bool:
    return (np.array_equal(a.weights, b.weights) and np.array_equal(a.errors, b.errors)
            and np.array_equal(a.edges, b.edges) and a.n_updates == b.n_updates)


def test_loop_backend_runs_epochs_back_to_back_as_one_after_the_other(shared_dir):
    """`train_epochs` (each result decoded while the fabric runs the next epoch: LoopDriver.run_epochs)
    over the samples in each order gives train_epoch's graphs and mean distances over samples[order]
    (train_epoch: the order None, the samples as given without an index or a gather)
    epoch for epoch, insertion included, with the same 6 writes and 3 reads an epoch after the first
    one's load. An order that is not indices into the samples stops the run after the epoch before it.
    Stopped after its first result, the epoch already started is finished (the device idle: a fresh
    start trains as before) and the graph on chip is no longer the last result: training on from that
    result is refused (its edges cannot be loaded), not silently wrong."""
    samples = _crop_samples(shared_dir, 60, 40)
    state, order = _start(samples, 4)
    rng = np.random.default_rng(4)
    orders = [rng.permutation(len(samples)) for _ in range(4)]
    params = GngParams(max_nodes=40, n_iter_before_neuron_added=50)
    one, s = [], state
    backend = LoopBackend("model", lanes=4, n_max=64)
    for order in orders:
        s, mean = backend.train_epoch(s, samples[order], params)
        one.append((s, mean))
    dev = _CountedSoc(loop_device("model", lanes=4, n_max=64))
    back = LoopBackend("model", lanes=4, n_max=64)
    back._device = dev
    back._trainer = LoopTrainer(dev)
    counts, got = [], []
    for s, mean in back.train_epochs(state, samples, iter(orders), params):
        counts.append((dev.writes, dev.reads))
        dev.reset_counts()
        got.append((s, mean))
    assert len(got) == 4 and all(_same(g[0], o[0]) and g[1] == o[1] for g, o in zip(got, one))
    assert one[0][0].weights.shape[0] < one[-1][0].weights.shape[0]  # insertion ran
    # between two results an epoch's finish (ack; CTRL, STATUS, S2MM_BYTES) and the next one's start (5
    # writes), before the last only its finish: nothing else between epochs after the first's load
    assert counts[1:] == [(6, 3), (6, 3), (1, 3)] and counts[0][0] > 6
    partial = []
    with pytest.raises(InputError, match="indices into the samples"):
        for s, mean in back.train_epochs(state, samples, [orders[0], orders[1] + len(samples)], params):
            partial.append(s)
    assert len(partial) == 1 and _same(partial[0], one[0][0])
    runs = back.train_epochs(state, samples, orders, params)
    first, _ = next(runs)
    runs.close()
    assert _same(first, one[0][0])
    assert not dev.read(SPEC["SOC_REG_CTRL"]) >> SPEC["SOC_CTRL_DONE_BIT"] & 1  # finished, acknowledged
    with pytest.raises(InputError, match="cannot load edges"):
        back.train_epoch(first, samples[orders[1]], params)
    again, _ = back.train_epoch(state, samples[orders[0]], params)
    assert _same(again, one[0][0])
    back.close()


def test_fit_runs_its_epochs_back_to_back_unless_it_may_stop_early(shared_dir, monkeypatch):
    """The estimator's fit on the model backend: without `tol` one `train_epochs` run of all its epochs,
    with it one run an epoch (the stop must see an epoch's error before the next starts); both give the
    graph and history of train_epoch over the estimator's own seeded shuffles."""
    from discmahn.gng.estimator import GrowingNeuralGas

    samples = _crop_samples(shared_dir, 40, 30)
    params = GngParams(max_nodes=20, n_iter_before_neuron_added=30)
    rng = np.random.default_rng(7)
    pick = samples[rng.choice(len(samples), params.n_start_nodes, replace=False)]
    s = GngState(pick.copy(), np.zeros(len(pick)), np.zeros((0, 3), np.int64), 0)
    ref, history = LoopBackend("model", lanes=4, n_max=32), []
    for _ in range(3):
        s, mean = ref.train_epoch(s, samples[rng.permutation(len(samples))], params)
        history.append(mean)
    runs = []
    original = LoopBackend.train_epochs

    def counted(self, state, x, orders, p):
        runs.append(1)
        yield from original(self, state, x, orders, p)

    monkeypatch.setattr(LoopBackend, "train_epochs", counted)
    for tol, calls in ((None, 1), (-1.0, 3)):  # a negative tol never stops: three epochs one at a time
        runs.clear()
        gng = GrowingNeuralGas(params, epochs=3, seed=7, backend=LoopBackend("model", lanes=4, n_max=32), tol=tol)
        gng.fit(samples)
        assert _same(gng.state_, s) and gng.history_ == history and len(runs) == calls, tol


def test_loop_trainer_counts_updates_and_distances_as_the_cpu_backend(shared_dir):
    """One epoch with min_distance_for_update 1.5 px (samples skipped) and no insertion, on the model and
    on the cpu backend from the same four nodes: the same choices (edges, n_updates exactly), and the mean
    distance within the fixed point's bound: each distance is off by less than 1/256 px (the floored root)
    plus sqrt(2) * (2**-SEARCH_FRAC_BITS - 2**-COORD_FRAC_BITS) px (the search floors the node to 1/32 px)
    plus the winner's distance from its float twin, and m moves put a node at most
    m * (sqrt(2)/512 + sqrt(2) * 2**-17 * span) px from its twin (rounded moves, Q1.16 rates); m <= the
    updates. A near tie within the search's 0.038 px can part the choices: over seeds 0-19 of this
    setup 16 runs at 1.5 px and 19 at 0 px keep the float choices (19 and 20 with a search at 1/256 px);
    seed 2, used before, parts at its third sample on a 0.024 px tie for the second. Seed 3 keeps them."""
    from discmahn.gng.cpu import CpuBackend
    from discmahn_driver.loop_training import LoopTrainer

    samples = _crop_samples(shared_dir, 40, 30)
    rng = np.random.default_rng(3)
    start = GngState(samples[rng.choice(len(samples), 4, replace=False)], np.zeros(4), np.zeros((0, 3), np.int64), 0)
    order = samples[rng.permutation(len(samples))[:120]]
    params = GngParams(min_distance_for_update=1.5, n_iter_before_neuron_added=10_000, max_nodes=4)
    cpu, cpu_mean = CpuBackend().train_epoch(start.copy(), order, params)
    fab = LoopTrainer(loop_device("model", lanes=4, n_max=16)).train_epoch(
        start.weights, start.errors, start.edges, 0, order, params)
    assert 0 < fab.n_updates == cpu.n_updates < len(order)  # some skipped, the same ones
    assert np.array_equal(fab.edges[:, :2], cpu.edges[:, :2])
    span = np.hypot(40, 30)
    search = np.sqrt(2) * (2.0 ** -SPEC["SEARCH_FRAC_BITS"] - 2.0 ** -SPEC["COORD_FRAC_BITS"])
    bound = 1 / 256 + search + cpu.n_updates * (np.sqrt(2) / 512 + np.sqrt(2) * 2.0 ** -17 * span)
    assert abs(fab.mean_distance - cpu_mean) <= bound, (fab.mean_distance, cpu_mean, bound)


def test_tol_stops_the_loop_backend_early(shared_dir):
    """The estimator's early stop on the model backend: the mean distances are numbers, so `tol` fires."""
    from discmahn.gng.estimator import GrowingNeuralGas

    samples = _crop_samples(shared_dir, 40, 30)
    gng = GrowingNeuralGas(GngParams(max_nodes=20, n_iter_before_neuron_added=30), epochs=30, seed=1,
                           backend=LoopBackend("model", lanes=4, n_max=32), tol=0.2, n_iter_no_change=1)
    gng.fit(samples)
    assert gng.stopped_early_ and len(gng.history_) < 30 and np.isfinite(gng.history_).all(), gng.history_


def test_loop_backend_refuses_what_the_loop_cannot_take(shared_dir):
    samples = _crop_samples(shared_dir, 40, 30)
    state, order = _start(samples, 0)
    backend = LoopBackend("model", lanes=4, n_max=64)
    with_edges = GngState(state.weights, state.errors, np.array([[0, 1, 0]]), 0)
    with pytest.raises(InputError, match="cannot load edges"):
        backend.train_epoch(with_edges, order, GngParams(max_nodes=30))
    with pytest.raises(InputError, match="max_nodes"):
        backend.train_epoch(state, order, GngParams(max_nodes=100))
    with pytest.raises(InputError, match="finite"):
        backend.train_epoch(state, np.where(order == order.max(), np.nan, order), GngParams(max_nodes=30))
    with pytest.raises(InputError):
        LoopBackend("fpga")


def test_sample_grid_puts_float_samples_on_the_loops_integer_pixels():
    """Integer pixels in range keep the identity; anything else gets a whole-pixel offset (the floor of its
    smallest coordinate) and the largest power-of-two scale that keeps its span within SAMPLE_MAX, and
    the way back is exact."""
    from discmahn_driver.fixedpoint import SampleGrid

    top = SPEC["SAMPLE_MAX"]
    assert SampleGrid.for_samples(np.array([[0.0, 5.0], [top, 7.0]])).is_identity()
    frac = np.array([[-0.375, 2.125], [159.625, 119.625]])  # a 640 px view downscaled by 4
    grid = SampleGrid.for_samples(frac)
    assert grid.offset == (-1.0, 2.0) and grid.scale == 16.0  # 160.625 * 16 <= 4095 < 160.625 * 32
    u = grid.points(frac)
    assert u.min() >= 0 and u.max() <= top and np.array_equal(grid.from_grid(u), frac)
    assert grid.points(frac) is not None and grid.points(frac + 300.0) is None
    assert SampleGrid.for_samples(np.array([[0.0, 0.0], [6000.0, 10.0]])).scale == 0.5  # a span over SAMPLE_MAX
    assert SampleGrid().points(frac) is None  # the identity takes whole pixels only
    from discmahn_driver.errors import DriverInputError

    with pytest.raises(DriverInputError, match="span"):  # finite, but their difference is not
        SampleGrid.for_samples(np.array([[-1e308, 0.0], [1e308, 0.0]]))


def test_loop_backend_trains_fractional_samples_on_their_grid(shared_dir):
    """GNG is equivariant under translation and scaling with the minimum distance scaled: pixel centres
    y = c + 0.5 get the grid u = (y - floor(min y)) * 64, so the model trained on y gives the graph trained
    on the integer pixels u themselves (identity grid) mapped back, bit for bit: nodes, edges, errors,
    updates (some skipped by the minimum distance) and mean distances."""
    from discmahn.gng.estimator import GrowingNeuralGas
    from discmahn_driver.fixedpoint import SampleGrid

    y = _crop_samples(shared_dir, 60, 40) + 0.5
    offset = np.floor(y.min(axis=0))
    assert SampleGrid.for_samples(y) == SampleGrid(tuple(offset), 64.0)  # a span of 57.5 px: 64 * 57.5 <= 4095
    u = (y - offset) * 64
    runs = []
    for samples, min_d in ((u, 100.0), (y, 100.0 / 64)):
        params = GngParams(max_nodes=30, n_iter_before_neuron_added=50, min_distance_for_update=min_d)
        runs.append(GrowingNeuralGas(params, epochs=2, seed=1, backend=LoopBackend("model", lanes=4, n_max=32))
                    .fit(samples))
    a, b = runs
    assert 2 < len(a.nodes_) == len(b.nodes_) and 0 < a.n_updates_ == b.n_updates_ < 2 * len(y)
    assert np.array_equal(a.nodes_ / 64 + offset, b.nodes_) and np.array_equal(a.edges_, b.edges_)
    assert np.array_equal(a.errors_ / 64, b.errors_) and np.array_equal(np.asarray(a.history_) / 64, b.history_)
    # the graph on chip keeps its grid while the samples fit it; samples that leave it would need a reload,
    # which a graph with edges cannot have
    more = LoopBackend("model", lanes=4, n_max=32)
    state, _ = more.train_epoch(GngState(y[:2].copy(), np.zeros(2), np.zeros((0, 3), np.int64), 0), y, params)
    state, _ = more.train_epoch(state, y[::2], params)  # a subset: the same grid, the graph stays on chip
    with pytest.raises(InputError, match="leave the sample grid"):
        more.train_epoch(state, y + 100.0, params)
    more.close()


def test_map_cli_model_backend_on_a_downscaled_view(tmp_path, shared_dir):
    """A 256 px view trains on its 160 px downscale, whose samples are fractional: the model backend runs
    it (it refused every view over 160 px before the sample grid) and gives about the cpu backend's
    graph."""
    common = ["map", "--movingai", str(shared_dir / "movingai" / "maze-32-32-4.map"), "--cell-px", "8",
              "--grid", "1x1", "--epochs", "1", "--max-nodes", "60", "--quiet", "--seed", "3"]
    counts = {}
    for backend in ("cpu", "model"):
        assert main(common + ["--backend", backend, "--out", str(tmp_path / backend)]) == 0
        graph = json.loads((tmp_path / backend / "graph.json").read_text())
        counts[backend] = sum(len(cam["waypoints"]) for cam in graph["cameras"])
    assert abs(counts["model"] - counts["cpu"]) <= 0.1 * counts["cpu"], counts


@pytest.mark.sim
def test_loop_backend_rtl_equals_model_bit_for_bit(shared_dir):
    """Two epochs with insertion on, the graph kept in gng_soc under Verilator (L = 16, N_MAX 1024, the
    map's build) and in the model: the same compact graph (weights, errors, edges with ages)."""
    samples = _crop_samples(shared_dir, 40, 30)
    state, order = _start(samples, 4)
    params = GngParams(max_nodes=30, n_iter_before_neuron_added=40)
    got = {}
    for kind in ("model", "rtl"):
        backend = LoopBackend(kind)
        try:
            s = state
            for _ in range(2):
                s, _ = backend.train_epoch(s, order, params)
        finally:
            backend.close()
        got[kind] = s
    m, r = got["model"], got["rtl"]
    assert len(m.weights) == 30 and len(m.edges) > 0
    assert np.array_equal(m.weights, r.weights) and np.array_equal(m.errors, r.errors)
    assert np.array_equal(m.edges, r.edges) and m.n_updates == r.n_updates == 2 * len(samples)
