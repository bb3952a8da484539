"""The driver against the model backend: spec/header agreement, bad input rejected before any write,
and fixed-point GNG training that tracks the float GNG on the paper's subview."""
from __future__ import annotations

import importlib.util
import re

import cv2
import numpy as np
import pytest

from discmahn.gng.cpu import CpuBackend
from discmahn.gng.params import GngParams, GngState
from discmahn.paths import REPO_ROOT
from discmahn_driver.accelerator import Accelerator, NodeWord
from discmahn_driver.errors import DriverInputError
from discmahn_driver.fixedpoint import inv_decay_to_fixed
from discmahn_driver.mmio import CountingMmio
from discmahn_driver.regmap import REGS
from discmahn_driver.training import GngTrainer
from discmahn_models.kernel import KernelModel
from discmahn_models.spec import SPEC
from discmahn_sim.model_mmio import ModelMmio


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


def test_register_map_fits_the_port():
    """Every register offset is distinct, word aligned and inside the slave's address space (the width of s_axil_awaddr)."""
    port = re.search(r"\[(\d+):0\]\s+s_axil_awaddr", (REPO_ROOT / "hw" / "rtl" / "gng_accel.v").read_text())
    addr_bits = int(port[1]) + 1
    offsets = list(REGS.values())
    assert len(set(offsets)) == len(offsets), "two registers share an offset"
    assert all(off % 4 == 0 and 0 <= off < 1 << addr_bits for off in offsets), offsets
    info = ModelMmio(lanes=4).read(REGS["INFO"])
    assert info & SPEC["INFO_LANES_MASK"] == 4 and info >> SPEC["INFO_NMAX_LSB"] == SPEC["N_MAX"]


def test_ctrl_fields_do_not_overlap():
    """The CTRL word's single-bit flags and its two index fields occupy disjoint bits of one word."""
    width = SPEC["CTRL_INDEX_BITS"]
    fields = [(SPEC[f"CTRL_{name}_BIT"], 1) for name in ("START", "DONE", "IDLE", "DROP", "SKIP", "FOUND")]
    fields += [(SPEC["CTRL_WIN_LSB"], width), (SPEC["CTRL_SECOND_LSB"], width)]
    used = 0
    for lsb, bits in fields:
        mask = ((1 << bits) - 1) << lsb
        assert not used & mask and lsb + bits <= SPEC["WORD_BITS"], f"field at bit {lsb} overlaps"
        used |= mask
    assert 1 << width >= SPEC["N_MAX"], "CTRL's index fields cannot name every node slot"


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


@pytest.mark.parametrize("call", [
    lambda a: a.sweep(SPEC["SAMPLE_MAX"] + 1, 0, search=True),
    lambda a: a.sweep(0, -1, search=True),
    lambda a: a.write_node(SPEC["N_MAX"], NodeWord(0, 0, 0, True)),
    lambda a: a.write_node(0, NodeWord(SPEC["COORD_MAX"] + 1, 0, 0, True)),
    lambda a: a.write_node(0, NodeWord(0, 0, SPEC["ERR_MAX"] + 1, True)),
    lambda a: a.push_marks(list(range(SPEC["LIST_MAX"] + 1)), []),
    lambda a: a.push_marks([SPEC["N_MAX"]], []),
    lambda a: a.configure(2, SPEC["RATE_ONE"] + 1, 0, 0, 0),
    lambda a: a.configure(0, 0, 0, 0, 0),
    lambda a: a.read_node(-1),
])
def test_bad_command_raises_before_any_write(call):
    mmio = CountingMmio(ModelMmio(lanes=4))
    accel = Accelerator(mmio)
    with pytest.raises(DriverInputError):
        call(accel)
    assert mmio.writes == 0


@pytest.mark.parametrize("samples", [np.array([[0.5, 1.0]]), np.array([[4096.0, 1.0]]), np.zeros((3, 3))])
def test_bad_samples_are_rejected(samples):
    state, _ = _start(np.array([[1.0, 1.0], [5.0, 5.0]]), 0)
    trainer = GngTrainer(Accelerator(ModelMmio(lanes=4)))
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
    fixed = GngTrainer(Accelerator(ModelMmio(lanes=16))).train_epoch(
        state.weights, state.errors, state.edges, 0, order, params)
    assert len(fixed.weights) == len(cpu.weights) == 4
    assert np.abs(fixed.weights - cpu.weights).max() < 0.02
    assert np.array_equal(fixed.edges[:, :2], cpu.edges[:, :2])
    assert abs(fixed.mean_distance - cpu_mean) < 0.01
    # each update floors the decay and the square root (at most 2 LSB of 1/256 lost), so the bias is
    # bounded by 2/256 / (1 - error_decay_rate); it is always a shortfall
    bound = 2 / 256 / (1 - params.error_decay_rate)
    assert np.all(cpu.errors - fixed.errors > -1e-9) and np.all(cpu.errors - fixed.errors < bound)


def _quantisation_error(samples: np.ndarray, nodes: np.ndarray) -> float:
    d = np.linalg.norm(samples[:, None, :] - nodes[None, :, :], axis=2)
    return float(d.min(axis=1).mean())


def test_fixed_point_gng_matches_float_quality(shared_dir):
    """Three epochs on the paper's subview: same node count, quantisation error within 3 %."""
    samples = _free_pixels(shared_dir)
    state, rng = _start(samples, 7)
    params = GngParams()
    cpu_state, fixed = state.copy(), state.copy()
    trainer = GngTrainer(Accelerator(ModelMmio(lanes=16)))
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


def test_more_neighbours_than_the_mark_list(shared_dir):
    """A winner with 20 neighbours (more than LIST_MAX marks) still moves them all, as the float GNG."""
    angles = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    leaves = np.stack([50 + 10 * np.cos(angles), 50 + 10 * np.sin(angles)], axis=1)
    weights = np.vstack([[50.0, 50.0], leaves])
    edges = np.array([[0, i, 3] for i in range(1, 21)], np.int64)
    state = GngState(weights, np.zeros(21), edges, 0)
    order = np.array([[51.0, 50.0], [49.0, 50.0]])
    cpu, _ = CpuBackend().train_epoch(state.copy(), order, GngParams())
    fixed = GngTrainer(Accelerator(ModelMmio(lanes=4))).train_epoch(
        weights, state.errors, edges, 0, order, GngParams())
    assert SPEC["LIST_MAX"] < 20
    assert np.abs(fixed.weights - cpu.weights).max() < 0.01
    assert np.array_equal(fixed.edges, cpu.edges)


def test_edge_engine_buffers_round_trip_through_the_model():
    """The epoch's input buffer drives the update engine's model; decoding its output frame gives back
    the model's edge table and the nodes it isolated, in order."""
    from discmahn_driver.edges import decode_frame, pair_buffer
    from discmahn_models.update import ISO_WORD, UpdateEngineModel

    n_max = 64
    rng = np.random.default_rng(3)
    winners = rng.integers(0, 12, 400)
    seconds = (winners + rng.integers(1, 12, 400)) % 12  # never equal to the winner
    buf = pair_buffer(winners, seconds, n_max)
    model = UpdateEngineModel(n_max)
    model.clear()
    frame = None
    for k, word in enumerate(buf):
        frame = model.pair(int(word), 2, k == len(buf) - 1)
    out = decode_frame(np.asarray(frame, dtype=np.uint32))
    assert set(out.edges) == model.edges() and len(out.edges) == len(model.edges()) > 0
    isolated = [w & 0xFFFF for w in frame if w >> SPEC["UPD_TAG_LSB"] == ISO_WORD >> SPEC["UPD_TAG_LSB"]]
    assert out.freed == isolated and len(out.freed) > 0  # max_age 2 over 12 nodes isolates some


def test_edge_engine_bad_pairs_and_bad_frames_are_refused():
    from discmahn_driver.edges import decode_frame, pair_buffer
    from discmahn_driver.errors import DeviceError
    from discmahn_models.update import END_WORD, edge_word

    with pytest.raises(DriverInputError, match="second 64 is outside 0..63"):
        pair_buffer(np.array([1, 2]), np.array([3, 64]), 64)
    with pytest.raises(DriverInputError, match="must be equal"):
        pair_buffer(np.array([1, 2]), np.array([3]), 64)
    good = [edge_word(1, 5, 7), END_WORD | 1]
    assert decode_frame(good).edges == [(1, 5, 7)]
    for bad, why in (([edge_word(1, 5, 7)], "no END"), ([edge_word(1, 5, 7), END_WORD | 2], "END counts 2"),
                     ([END_WORD, edge_word(1, 5, 7)], "END at word 0"), ([0, END_WORD], "no known tag")):
        with pytest.raises(DeviceError, match=why):
            decode_frame(bad)


# ---------------------------------------------------------------- the loop in fabric (gng_soc), per epoch
def _loop_driver(n_max: int = 16, interrupt: bool = True):
    from discmahn_driver.loop import LoopDriver, table_words
    from discmahn_sim.soc import ModelSoc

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
            want = [[frame[3 * s] & 0xFFFFF, frame[3 * s + 1], frame[3 * s + 2], frame[3 * s] >> 31] for s in range(12)]
            assert got.nodes.tolist() == want
            edges = [[(w >> 10) & 0x3FF, w & 0x3FF, (w >> 20) & 0xFF] for w in frame[36:-5]]
            assert got.edges.tolist() == edges and len(edges) == frame[-1] & 0xFFFF and got.bytes == 4 * len(frame)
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
        want = [[frame[3 * s] & 0xFFFFF, frame[3 * s + 1], frame[3 * s + 2], frame[3 * s] >> 31] for s in range(n)]
        assert got.nodes.tolist() == want and got.bytes == 4 * len(frame)
        assert len(got.edges) == frame[-1] & 0xFFFF
        assert drv.nodes() == len(got.nodes) == n
        counts.append(int(got.nodes[:, 3].sum()))
    assert counts[0] > 3 and counts[-1] == 11  # grown by insertion, held at max_nodes
    assert ref.outcomes["new"] > 0 and ref.outcomes["cap"] > 0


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
    nodes = [1 << 31 | 5, 6, 7] * 2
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
