"""The ARM-side driver against the model of gng_soc: spec/header agreement, the register map, bad input
rejected before any write, fixed-point GNG training that tracks the float GNG on the paper's subview,
and the per-epoch driver's buffers and decoding against the loop model."""
from __future__ import annotations

import importlib.util
import re

import cv2
import numpy as np
import pytest

from discmahn.gng.cpu import CpuBackend
from discmahn.gng.params import GngParams, GngState
from discmahn.paths import REPO_ROOT
from discmahn_driver.errors import DriverInputError
from discmahn_driver.fixedpoint import inv_decay_to_fixed
from discmahn_driver.loop import LOOP_REGS, SOC_REGS, NodeWord
from discmahn_driver.loop_training import LoopTrainer
from discmahn_driver.mmio import CountingMmio
from discmahn_models.kernel import KernelModel
from discmahn_models.spec import SPEC
from discmahn_sim.soc import ModelSoc

_END_COUNT = (1 << SPEC["LOOP_END_COUNT_BITS"]) - 1  # END's edge count field
_COORD = (1 << SPEC["COORD_BITS"]) - 1
_VALID = SPEC["LOOP_NODE_VALID_BIT"]    # a slot's first word: {valid, x}
_NODE = (1 << SPEC["MARK_ENTRY_BITS"]) - 1
_AGE = (1 << SPEC["AGE_BITS"]) - 1


def _slots(frame: list[int], n: int) -> list[list[int]]:
    """The write-back's first n slots, decoded from the spec's word fields (not with the driver's code)."""
    return [[frame[3 * s] & _COORD, frame[3 * s + 1], frame[3 * s + 2], frame[3 * s] >> _VALID & 1] for s in range(n)]


def _free_pixels(shared_dir, crop: tuple[int, int] | None = None) -> np.ndarray:
    img = cv2.imread(str(shared_dir / "paper_subview_160x120.png"), cv2.IMREAD_GRAYSCALE)
    if crop is not None:
        img = img[:crop[1], :crop[0]]
    ys, xs = np.nonzero(img > 127)
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _start(samples: np.ndarray, seed: int, k: int = 2) -> tuple[GngState, np.random.Generator]:
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(samples), k, replace=False)
    return GngState(samples[pick].copy(), np.zeros(k), np.zeros((0, 3), np.int64), 0), rng


def test_generated_header_is_current():
    spec = importlib.util.spec_from_file_location("gen", REPO_ROOT / "hw" / "gen_spec_header.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert gen.HEADER_PATH.read_text() == gen.render_header(), "run python hw/gen_spec_header.py"


@pytest.mark.parametrize("top, regs, low", [("gng_loop", LOOP_REGS, 0), ("gng_soc", SOC_REGS, SPEC["SOC_DMA_BASE"])])
def test_register_map_fits_the_port(top: str, regs: dict[str, int], low: int):
    """Every register offset is distinct, word aligned and inside the slave's address space (the width of
    s_axil_awaddr); gng_soc's own registers sit above the window it forwards to gng_loop."""
    port = re.search(r"\[(\d+):0\]\s+s_axil_awaddr", (REPO_ROOT / "hw" / "rtl" / f"{top}.v").read_text())
    addr_bits = int(port[1]) + 1
    offsets = list(regs.values())
    assert len(set(offsets)) == len(offsets), "two registers share an offset"
    assert all(off % 4 == 0 and low <= off < 1 << addr_bits for off in offsets), offsets
    assert max(LOOP_REGS.values()) < SPEC["SOC_DMA_BASE"]
    info = ModelSoc(4, 16).read(LOOP_REGS["INFO"])
    assert info & SPEC["INFO_LANES_MASK"] == 4 and info >> SPEC["INFO_NMAX_LSB"] == 16


@pytest.mark.parametrize("prefix", ["LOOP_CTRL_", "SOC_CTRL_"])
def test_ctrl_bits_do_not_overlap(prefix: str):
    bits = [v for k, v in SPEC.items() if k.startswith(prefix) and k.endswith("_BIT")]
    assert len(bits) >= 3 and len(set(bits)) == len(bits) and max(bits) < SPEC["WORD_BITS"]


def test_the_search_floors_each_node_to_its_fraction():
    """The kernel searches on Q12.5 (SEARCH_FRAC_BITS): node 0, 1 + 7/256 px from the sample, is floored to
    1 px and ties node 1 at exactly 1 px, so the lower index wins where exact distances would pick node 1;
    dist2 stays Q25.16 (1 px is 1 << 16: skipped only by a larger MIN_DIST2)."""
    kernel = KernelModel(4, 16)
    op, valid = SPEC["CMD_OP_LSB"], 1 << SPEC["ARG0_VALID_BIT"]
    frac = SPEC["COORD_FRAC_BITS"]
    search = (SPEC["OP_SWEEP"] << op) | (1 << SPEC["CMD_SEARCH_BIT"]) | (10 << SPEC["CMD_X_LSB"]) \
        | (10 << SPEC["CMD_Y_LSB"])
    one_px = 1 << (2 * frac)
    for min_dist2, skipped in ((one_px, 0), (one_px + 1, 1)):
        cfg = {"n_active": 2, "rate_win": 0, "rate_neigh": 0, "inv_decay": SPEC["GAIN_ONE"], "min_dist2": min_dist2}
        kernel.execute(SPEC["OP_WRITE"] << op, (valid, (11 << frac) + (1 << SPEC["SEARCH_SHIFT"]) - 1, 10 << frac, 0), cfg)
        kernel.execute(SPEC["OP_WRITE"] << op, (1 | valid, 9 << frac, 10 << frac, 0), cfg)
        kernel.execute(search, (0, 0, 0, 0), cfg)
        assert kernel.res_win == (1 << SPEC["RES_FOUND_BIT"]) | (1 << SPEC["RES_SECOND_LSB"]) \
            | (skipped << SPEC["RES_SKIP_BIT"]), hex(kernel.res_win)


@pytest.mark.parametrize("samples", [np.array([[0.5, 1.0]]), np.array([[4096.0, 1.0]]), np.zeros((3, 3))])
def test_bad_samples_are_rejected(samples):
    state, _ = _start(np.array([[1.0, 1.0], [5.0, 5.0]]), 0)
    trainer = LoopTrainer(ModelSoc(4, 16))
    with pytest.raises(DriverInputError):
        trainer.train_epoch(state.weights, state.errors, state.edges, 0, samples, GngParams())


def test_first_updates_track_the_float_gng(shared_dir):
    """Before the first insertion the fixed-point GNG makes the float GNG's choices: same winners,
    node positions within the rounding of 100 moves."""
    samples = _free_pixels(shared_dir)
    state, rng = _start(samples, 3, k=4)
    order = samples[rng.permutation(len(samples))[:99]]
    params = GngParams()
    cpu, cpu_mean = CpuBackend().train_epoch(state.copy(), order, params)
    fixed = LoopTrainer(ModelSoc(16)).train_epoch(state.weights, state.errors, state.edges, 0, order, params)
    assert len(fixed.weights) == len(cpu.weights) == 4
    assert np.abs(fixed.weights - cpu.weights).max() < 0.02
    assert np.array_equal(fixed.edges[:, :2], cpu.edges[:, :2])
    assert abs(fixed.mean_distance - cpu_mean) < 0.01
    # each update floors the square root and its product with the gain (at most 2 LSB of 1/256), so the
    # difference is bounded by 2/256 / (1 - error_decay_rate); under the lazy gain it has either sign
    bound = 2 / 256 / (1 - params.error_decay_rate)
    assert np.all(np.abs(cpu.errors - fixed.errors) < bound)


def _quantisation_error(samples: np.ndarray, nodes: np.ndarray) -> float:
    d = np.linalg.norm(samples[:, None, :] - nodes[None, :, :], axis=2)
    return float(d.min(axis=1).mean())


def test_fixed_point_gng_matches_float_quality(shared_dir):
    """Three epochs on the paper's subview: same node count, quantisation error within 3 %."""
    samples = _free_pixels(shared_dir)
    state, rng = _start(samples, 7)
    params = GngParams()
    cpu_state, fixed = state.copy(), state.copy()
    trainer = LoopTrainer(ModelSoc(16))
    for _ in range(3):
        order = samples[rng.permutation(len(samples))]
        cpu_state, _ = CpuBackend().train_epoch(cpu_state, order, params)
        r = trainer.train_epoch(fixed.weights, fixed.errors, fixed.edges, fixed.n_updates, order, params)
        fixed = GngState(r.weights, r.errors, r.edges, r.n_updates)
    assert fixed.n_updates == cpu_state.n_updates == 3 * len(samples)
    assert abs(len(fixed.weights) - len(cpu_state.weights)) <= 2
    q_cpu = _quantisation_error(samples, cpu_state.weights)
    q_fix = _quantisation_error(samples, fixed.weights)
    assert abs(q_fix - q_cpu) / q_cpu < 0.03, (q_fix, q_cpu)


# ---------------------------------------------------------------- the loop in fabric (gng_soc), per epoch
def _loop_driver(n_max: int = 16, interrupt: bool = True):
    from discmahn_driver.loop import LoopDriver, table_words

    dev = ModelSoc(4, n_max)
    mmio = CountingMmio(dev)
    drv = LoopDriver(mmio, dev.allocate(4096), dev.allocate(table_words(n_max, SPEC["DEG_MAX"])),
                     interrupt=dev if interrupt else None)
    return dev, mmio, drv


def test_loop_driver_epochs_equal_the_loop_model():
    """The driver's register sequence, buffers and decoding against the loop model run directly: the
    same nodes and edges after each of three epochs with the graph kept on chip, by irq and by poll."""
    from discmahn_models.loop import LoopModel, sample_word

    rng = np.random.default_rng(3)
    nodes = [NodeWord(int(x) << 8, int(y) << 8, 0, True) for x, y in rng.integers(0, 64, (12, 2))]
    cfg = {"n_active": 12, "rate_win": 30000, "rate_neigh": 3000, "inv_decay": inv_decay_to_fixed("decay", 0.6),
           "min_dist2": 0, "max_age": 3}  # decay 0.6: the gain renormalises every two or three updates
    epochs = [rng.integers(0, 64, (150, 2)) for _ in range(3)]
    for interrupt in (True, False):
        _, _, drv = _loop_driver(interrupt=interrupt)
        drv.configure(**cfg)
        drv.load(nodes)
        ref = LoopModel(4, 16, SPEC["DEG_MAX"])
        ref.host(SPEC["OP_CLEAR"] << SPEC["CMD_OP_LSB"], (0, 0, 0, 0), cfg)
        ref.clear_edges()
        for slot, n in enumerate(nodes):
            ref.host(SPEC["OP_WRITE"] << SPEC["CMD_OP_LSB"], (slot | 1 << SPEC["ARG0_VALID_BIT"], n.x, n.y, 0), cfg)
        dead = 0
        for points in epochs:
            got = drv.run_epoch(points)
            frame = [ref.sample(sample_word(int(x), int(y)), k == len(points) - 1, cfg)
                     for k, (x, y) in enumerate(points)][-1]
            want = _slots(frame, 12)
            assert got.nodes.tolist() == want
            edges = [[(w >> SPEC["LOOP_EDGE_A_LSB"]) & _NODE, w & _NODE, (w >> SPEC["LOOP_EDGE_AGE_LSB"]) & _AGE]
                     for w in frame[36:-5]]
            assert got.edges.tolist() == edges and len(edges) == frame[-1] & _END_COUNT and got.bytes == 4 * len(frame)
            assert (got.updates, got.distance_sum, got.gain) == (frame[-5], frame[-4] | frame[-3] << 32, frame[-2])
            assert all(a < b for a, b, _ in edges)
            dead += int((got.nodes[:, 3] == 0).sum())
        assert dead > 0  # max_age 3 kills nodes: the valid bits are decoded, not assumed


def test_loop_driver_with_insertion_grows_the_graph_like_the_loop_model():
    """lambda, max_nodes and split through the driver: from 3 nodes the table grows by insertion to the
    cap (and stays there), each epoch's tables equal the loop model run directly with the same
    parameters, the slot count decoded from the frame equals NODES, and the registers read back."""
    from discmahn_models.loop import LoopModel, sample_word

    rng = np.random.default_rng(5)
    nodes = [NodeWord(int(x) << 8, int(y) << 8, 0, True) for x, y in rng.integers(0, 64, (3, 2))]
    cfg = {"n_active": 3, "rate_win": 13107, "rate_neigh": 393, "inv_decay": inv_decay_to_fixed("decay", 0.995),
           "min_dist2": 0, "max_age": 20}
    ins = {"lam": 25, "max_nodes": 11, "split": 32768}
    dev, _, drv = _loop_driver()
    drv.configure(**cfg, **ins)
    assert [dev.read(SPEC[f"LOOP_REG_{r}"]) for r in ("LAMBDA", "MAX_NODES", "SPLIT")] == [25, 11, 32768]
    drv.load(nodes)
    assert drv.nodes() == 3
    ref = LoopModel(4, 16, SPEC["DEG_MAX"])
    ref.host(SPEC["OP_CLEAR"] << SPEC["CMD_OP_LSB"], (0, 0, 0, 0), {**cfg, **ins})
    ref.clear_edges()
    for slot, n in enumerate(nodes):
        ref.host(SPEC["OP_WRITE"] << SPEC["CMD_OP_LSB"], (slot | 1 << SPEC["ARG0_VALID_BIT"], n.x, n.y, 0),
                 {**cfg, **ins})
    counts = []
    for _ in range(3):
        points = rng.integers(0, 64, (120, 2))
        got = drv.run_epoch(points)
        frame = [ref.sample(sample_word(int(x), int(y)), k == len(points) - 1, {**cfg, **ins})
                 for k, (x, y) in enumerate(points)][-1]
        n = ref.n_cur
        want = _slots(frame, n)
        assert got.nodes.tolist() == want and got.bytes == 4 * len(frame)
        assert len(got.edges) == frame[-1] & _END_COUNT
        assert drv.nodes() == len(got.nodes) == n
        counts.append(int(got.nodes[:, 3].sum()))
    assert counts[0] > 3 and counts[-1] == 11  # grown by insertion, held at max_nodes
    assert ref.outcomes["new"] > 0 and ref.outcomes["cap"] > 0


def test_loop_driver_epochs_back_to_back_equal_one_after_the_other():
    """`run_epochs` (double-buffered: epoch k+1's words written while k runs, k's tables decoded while
    k+1 runs) gives run_epoch's tables epoch for epoch, with the same register accesses an epoch; a
    refused epoch in the sequence yields the running one's tables first, then raises, and the device
    is idle for the next run."""
    from discmahn_driver.loop import table_words

    rng = np.random.default_rng(21)
    nodes = [NodeWord(int(x) << 8, int(y) << 8, 0, True) for x, y in rng.integers(0, 64, (10, 2))]
    epochs = [rng.integers(0, 64, (int(n), 2)) for n in (120, 7, 300, 60)]
    runs = {}
    for mode in ("one", "back"):
        dev, mmio, drv = _loop_driver()
        drv.configure(10, 30000, 3000, inv_decay_to_fixed("decay", 0.99), 0, 4)
        drv.load(nodes)
        mmio.reset_counts()
        if mode == "one":
            runs[mode] = [drv.run_epoch(p) for p in epochs]
        else:
            runs[mode] = list(drv.run_epochs(epochs, dev.allocate(4096), dev.allocate(table_words(16, 8))))
        assert (mmio.writes, mmio.reads) == (6 * len(epochs), 3 * len(epochs)), mode
    assert runs["one"] == runs["back"] and len(runs["back"]) == len(epochs)
    dev, _, drv = _loop_driver()
    drv.configure(10, 30000, 3000, inv_decay_to_fixed("decay", 0.99), 0, 4)
    drv.load(nodes)
    got = []
    with pytest.raises(DriverInputError, match="integer pixels"):
        for tables in drv.run_epochs([epochs[0], np.array([[0, 4096]])], dev.allocate(4096),
                                     dev.allocate(table_words(16, 8))):
            got.append(tables)
    assert got == runs["one"][:1]
    assert drv.run_epoch(epochs[1]) == runs["one"][1]  # the device took the next epoch
    with pytest.raises(DriverInputError, match="smaller"):
        next(drv.run_epochs(epochs, dev.allocate(4096), dev.allocate(8)))


def test_loop_driver_takes_an_epoch_as_points_or_as_their_words():
    """The stream words `sample_words` makes (a trainer packs its samples once and gathers each epoch's
    order from them) give the same epoch as the points they came from."""
    from discmahn_driver.loop import sample_words

    rng = np.random.default_rng(5)
    nodes = [NodeWord(int(x) << 8, int(y) << 8, 0, True) for x, y in rng.integers(0, 64, (6, 2))]
    points = rng.integers(0, 64, (80, 2))
    runs = []
    for epoch in (points, sample_words(points)):
        _, _, drv = _loop_driver()
        drv.configure(6, 30000, 3000, inv_decay_to_fixed("decay", 0.99), 0, 4)
        drv.load(nodes)
        runs.append(drv.run_epoch(epoch))
    assert runs[0] == runs[1] and runs[0].updates == len(points)


def test_loop_driver_costs_a_few_accesses_an_epoch_whatever_its_length():
    _, mmio, drv = _loop_driver()
    drv.configure(4, 30000, 3000, SPEC["GAIN_ONE"], 0, 10)
    drv.load([NodeWord(10 << 8, 10 << 8, 0, True), NodeWord(50 << 8, 50 << 8, 0, True),
              NodeWord(10 << 8, 50 << 8, 0, True), NodeWord(50 << 8, 10 << 8, 0, True)])
    counts = []
    for n in (10, 1000):
        mmio.reset_counts()
        drv.run_epoch(np.random.default_rng(n).integers(0, 64, (n, 2)))
        counts.append((mmio.writes, mmio.reads))
    assert counts == [(6, 3), (6, 3)]


@pytest.mark.parametrize("call", [
    lambda d: d.run_epoch(np.array([[0, 4096]])),
    lambda d: d.run_epoch(np.array([[0.5, 1.0]])),
    lambda d: d.run_epoch(np.zeros((5000, 2), np.int64)),  # more than the sample buffer
    lambda d: d.run_epoch(np.array([1 << 24], np.uint32)),  # a word with bits beyond its two fields
    lambda d: d.run_epoch(np.array([], np.uint32)),
    lambda d: d.configure(17, 0, 0, SPEC["GAIN_ONE"], 0, 0),
    lambda d: d.configure(4, SPEC["RATE_ONE"] + 1, 0, SPEC["GAIN_ONE"], 0, 0),
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"] - 1, 0, 0),  # 1 / decay below 1: decay above 1
    lambda d: d.configure(4, 0, 0, SPEC["INV_DECAY_MAX"] + 1, 0, 0),  # 1 / decay 2: decay 0.5
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 256),
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 0, lam=1 << 16),
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 0, lam=10, max_nodes=17),
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 0, lam=10, max_nodes=1),
    lambda d: d.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 0, split=SPEC["RATE_ONE"] + 1),
    lambda d: d.load([NodeWord(0, 0, 0, True)]),
    lambda d: d.load([NodeWord(1 << 20, 0, 0, True)] * 2),
])
def test_loop_driver_refuses_bad_input_before_any_write(call):
    _, mmio, drv = _loop_driver()
    mmio.reset_counts()
    with pytest.raises(DriverInputError):
        call(drv)
    assert mmio.writes == 0


def test_loop_tables_that_are_not_a_whole_frame_are_device_errors():
    from discmahn_driver.errors import DeviceError
    from discmahn_driver.loop import decode_tables

    end, edge = 3 << 30, 2 << 30
    nodes = [1 << _VALID | 5, 6, 7] * 2
    gain = 3 << (SPEC["GAIN_FRAC_BITS"] - 1)  # H = 1.5
    stats = [9, 0xFFFF_FFFF, 0x1234, gain]  # updates, distance sum low and high, the errors' gain
    good = decode_tables(np.array(nodes + [edge | 1 << 10 | 0] + stats + [end | 1]), 48)
    assert good.nodes.tolist() == [[5, 6, 7, 1]] * 2 and good.edges.tolist() == [[1, 0, 0]]
    assert good.updates == 9 and good.distance_sum == 0x1234_FFFF_FFFF and good.gain == gain
    assert good.errors().tolist() == [7 / 256 / 1.5] * 2  # E = e' / H
    low, high = stats[:3] + [SPEC["GAIN_ONE"] - 1], stats[:3] + [4 * SPEC["GAIN_ONE"]]
    for bad in (nodes + [edge] + stats + [end | 2], nodes + [edge, 1 << 30] + stats + [end | 2],
                nodes + [end, edge] + stats, nodes[:5] + stats + [end], nodes + [edge, end | 1],
                nodes + low + [end], nodes + high + [end]):
        with pytest.raises(DeviceError):
            decode_tables(np.array(bad), 4 * len(bad))


def test_loop_driver_refuses_a_table_buffer_too_small_and_reports_dma_errors():
    from discmahn_driver.errors import DeviceError
    from discmahn_driver.loop import LoopDriver
    from discmahn_sim.soc import ModelSoc

    dev = ModelSoc(4, 16)
    small = dev.allocate(8)
    drv = LoopDriver(dev, dev.allocate(64), small, interrupt=dev)
    with pytest.raises(DriverInputError):
        drv.configure(4, 0, 0, SPEC["GAIN_ONE"], 0, 10)
    # the device's own check: a table descriptor the S2MM engine cannot take is refused, STATUS raised
    dev.write(SPEC["LOOP_REG_N_ACTIVE"], 4)
    drv.n_active = 4
    small.physical_address += 2  # not on a beat boundary
    with pytest.raises(DeviceError, match="STATUS"):
        drv.run_epoch(np.array([[1, 1]]))
