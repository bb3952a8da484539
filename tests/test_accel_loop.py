"""The loop's models against the pieces they stand for: the sequencer's mark words are the driver's MARK
register words, its marks and cycles follow from the adjacency model's rows, the adjacency's edge step is
the cpu GNG's, and the whole loop in fabric (discmahn_models.loop, insertion included) trains the paper
subview as the float GNG does; the errors' lazy gain (hw/gng_spec.toml GAIN_*) tracks the float decay."""
from __future__ import annotations

import math
import random

import cv2
import numpy as np
import pytest

from discmahn.gng.cpu import CpuBackend
from discmahn.gng.params import GngParams, GngState
from discmahn_driver.fixedpoint import ERR_SCALE, gain_to_float, inv_decay_to_fixed, min_dist2_fixed, rate_to_fixed
from discmahn_models.adjacency import AdjacencyModel
from discmahn_models.kernel import KernelModel
from discmahn_models.loop import LoopModel, sample_word
from discmahn_models.loop_seq import UPDATE, LoopSequencerModel, pack_marks, result_word
from discmahn_models.spec import SPEC


def _slots(words: list[int]) -> list[int]:
    """The node slots of MARK words, in order (the kernel's decoding)."""
    bits = SPEC["MARK_ENTRY_BITS"]
    return [(w >> (p * bits)) & ((1 << bits) - 1) for w in words for p in range(w >> SPEC["MARK_COUNT_LSB"])]


def test_mark_packing_round_trips() -> None:
    """MARKS_PER_WORD slots a word with the count on top: decoding gives the slots back in order, and
    every word but the last is full."""
    rng = random.Random(5)
    for _ in range(200):
        slots = [rng.randrange(SPEC["N_MAX"]) for _ in range(rng.randrange(0, SPEC["LIST_MAX"] + 1))]
        words = pack_marks(slots)
        assert _slots(words) == slots
        assert all(w >> SPEC["MARK_COUNT_LSB"] == SPEC["MARKS_PER_WORD"] for w in words[:-1])


def test_marks_are_the_winners_row_and_the_isolated_nodes() -> None:
    rng = random.Random(6)
    seq = LoopSequencerModel(16, SPEC["DEG_MAX"])
    per = SPEC["MARKS_PER_WORD"]
    for _ in range(500):
        a, b = rng.sample(range(12), 2)
        before = {n: set(int(x) for x, v in zip(seq.adj.nb[n], seq.adj.valid[n]) if v) for n in range(16)}
        max_age = rng.randrange(0, 6)
        cycles = seq.command(UPDATE, result_word(a, b), max_age=max_age)
        row = {int(x) for x, v in zip(seq.adj.nb[a], seq.adj.valid[a]) if v}
        moves = [w for kill, w in seq.marks if not kill]
        kills = [w for kill, w in seq.marks if kill]
        assert set(_slots(moves)) == row and len(_slots(moves)) == len(row)
        # the winner stays, whatever it lost; b counts as having had the edge (max_age 0 removes it)
        lost = {n for n in range(16) if n != a and (before[n] or n == b) and not seq.adj.valid[n].any()}
        assert set(_slots(kills)) == lost and len(_slots(kills)) == len(lost)
        assert len(moves) == -(-len(row) // per) and (b in row) == (max_age > 0)
        # the moves go out while the adjacency's tasks run (no cycles of their own), the kills after them
        assert cycles == (SPEC["SEQ_UPDATE_OVERHEAD"] + seq.adj.cycles + SPEC["SEQ_WORD_CYCLES"] * len(kills))
    # no update: not found, skipped, or the same node twice
    for word in (result_word(1, 2, found=False), result_word(1, 2, skipped=True), result_word(3, 3)):
        assert seq.command(UPDATE, word) == SPEC["SEQ_SKIP_CYCLES"] and not seq.updated and seq.marks == []


def _cpu_edge_step(adj: dict[int, dict[int, int]], a: int, b: int, max_age: int) -> set[int]:
    """The cpu GNG's edge step (sw/discmahn/gng/cpu.py `_train`, NeuPy's order): link (a, b) at age 0,
    then drop every edge of a aged >= max_age (removing a neighbour left without edges), age the rest.
    Returns the removed nodes."""
    adj[a][b] = adj[b][a] = 0
    removed = set()
    for n in list(adj[a]):
        if adj[a][n] >= max_age:
            del adj[a][n], adj[n][a]
            if not adj[n]:
                removed.add(n)
        else:
            adj[a][n] = adj[n][a] = adj[a][n] + 1
    return removed


def test_adjacency_update_is_the_cpu_gngs_edge_step() -> None:
    """Ages, removals and isolated nodes as the float GNG has them, the refreshed (a, b) at age 1; with
    fewer nodes than DEG_MAX + 1 the degree limit never binds, so the two must agree exactly."""
    deg = SPEC["DEG_MAX"]
    rng = random.Random(7)
    for nodes, ages in ((deg + 1, (1, 2, 3, 5, 20)), (5, (0, 1, 2)), (3, (0, 1))):
        adj_model = AdjacencyModel(16, deg)
        cpu: dict[int, dict[int, int]] = {n: {} for n in range(16)}
        kills = 0
        for _ in range(2000):
            a, b = rng.sample(range(nodes), 2)
            max_age = rng.choice(ages)
            removed = _cpu_edge_step(cpu, a, b, max_age)
            adj_model.execute(SPEC["ADJ_OP_UPDATE"], a, b, max_age)
            iso = {int(adj_model.iso_node[t]) for t in range(deg + 2) if adj_model.iso[t]}
            assert iso == removed
            kills += len(removed)
            want = {(i, j, age) for i in cpu for j, age in cpu[i].items() if i < j}
            assert adj_model.edges() == want
        assert kills  # removals occurred


ONE = SPEC["GAIN_ONE"]
STEPS = 20_000  # decay steps in an epoch of the paper's subview (about one a sample)


@pytest.mark.parametrize("decay", [0.995, 0.9, 0.6, 0.5 + 2 ** -20, 1.0])
def test_the_gain_drifts_from_the_float_decay_by_far_less_than_one_percent(decay: float) -> None:
    """20,000 decay steps of the kernel's gain H (floor(H * INV_DECAY) each, halved when it reaches 2)
    against the float product decay**-k: H / 2**shifts stays within k * 2**-30 (the products' floors,
    H >= 1) + shifts * 2**-30 (the halvings' floors) + k * 2**-31 (1 / decay rounded) of it, about 5e-5
    at most; H stays in [1, 4), and the shifts are log2(1 / decay) a step (one a sweep at most by
    construction: decay_step halves once)."""
    kern = KernelModel(1, 4)
    inv = inv_decay_to_fixed("decay", decay)
    assert ONE <= inv <= SPEC["INV_DECAY_MAX"] and abs(inv / ONE - 1 / decay) <= 2 ** -31
    shifts = 0
    for k in range(1, STEPS + 1):
        shifts += kern.decay_step(inv)
        assert ONE <= kern.gain < 4 * ONE
    drift = math.log(gain_to_float(kern.gain)) + shifts * math.log(2) + STEPS * math.log(decay)
    bound = (STEPS + shifts) * 2 ** -30 + STEPS * 2 ** -31
    assert abs(drift) <= bound < 1e-4, (drift, bound)
    assert abs(shifts - STEPS * math.log2(1 / decay)) <= 2, shifts
    assert (shifts == 0) == (decay == 1.0) and (kern.gain == ONE) == (decay == 1.0)


@pytest.mark.parametrize("decay, steps", [(0.995, 3000), (0.6, 400), (1.0, 300)])
def test_the_errors_decoded_are_the_float_errors_of_the_same_roots(decay: float, steps: int) -> None:
    """The kernel's own searches (a decay before every search but the first, the flush sweep last) against
    NeuPy's error arithmetic in float on the same winners and roots: E_w += root, then every E *= decay.
    The decoded E = e' / H differs by at most one LSB (1/256 px) per floor: each add's product, each of its
    shifts (two at most) and each renormalisation of the node; H's drift is below 1e-4 of E."""
    rng = random.Random(17)
    kern = KernelModel(4, 16)
    op, valid, frac = SPEC["CMD_OP_LSB"], 1 << SPEC["ARG0_VALID_BIT"], SPEC["COORD_FRAC_BITS"]
    cfg = {"n_active": 8, "rate_win": 0, "rate_neigh": 0, "inv_decay": inv_decay_to_fixed("decay", decay),
           "min_dist2": 0}
    for slot in range(8):
        kern.execute(SPEC["OP_WRITE"] << op, (slot | valid, rng.randrange(64) << frac, rng.randrange(64) << frac, 0), cfg)
    want, adds = np.zeros(8), np.zeros(8)
    dsum = kern.dsum
    for k in range(steps):
        x, y = rng.randrange(64), rng.randrange(64)
        want *= decay if k else 1.0  # the decay of the last sample, applied by this sweep
        kern.execute((SPEC["OP_SWEEP"] << op) | (1 << SPEC["CMD_SEARCH_BIT"]) | (int(k > 0) << SPEC["CMD_DECAY_BIT"])
                     | (x << SPEC["CMD_X_LSB"]) | (y << SPEC["CMD_Y_LSB"]), (0, 0, 0, 0), cfg)
        win = kern.res_win & (SPEC["N_MAX"] - 1)
        want[win] += (kern.dsum - dsum) / ERR_SCALE  # the root, Q.8
        adds[win] += 1
        dsum = kern.dsum
    want *= decay
    kern.execute((SPEC["OP_SWEEP"] << op) | (1 << SPEC["CMD_DECAY_BIT"]), (0, 0, 0, 0), cfg)  # the flush
    got = []
    for slot in range(8):
        kern.execute(SPEC["OP_READ"] << op, (slot, 0, 0, 0), cfg)
        got.append(kern.res_err / ERR_SCALE / gain_to_float(kern.gain))
    bound = (3 * adds + kern.shifts) / ERR_SCALE + 1e-4 * want
    assert np.all(np.abs(np.array(got) - want) <= bound), (got, want, bound)
    assert (kern.shifts > 0) == (decay < 1.0) and want.max() > 100 / ERR_SCALE


def _quantisation_error(samples: np.ndarray, nodes: np.ndarray) -> float:
    best = np.full(len(samples), np.inf)
    for c in range(0, len(nodes), 256):
        best = np.minimum(best, ((samples[:, None, :] - nodes[None, c:c + 256, :]) ** 2).sum(axis=2).min(axis=1))
    return float(np.sqrt(best).mean())


def _fabric_nodes(frame: list[int], n: int) -> np.ndarray:
    """The valid nodes of a write-back frame (three words a slot), in pixels."""
    frac = SPEC["COORD_FRAC_BITS"]
    rows = [(frame[3 * i] & SPEC["COORD_MAX"], frame[3 * i + 1]) for i in range(n)
            if frame[3 * i] >> SPEC["LOOP_NODE_VALID_BIT"] & 1]
    return np.array(rows, np.float64).reshape(-1, 2) / (1 << frac)


@pytest.mark.slow
def test_the_loop_in_fabric_trains_like_the_float_gng(shared_dir) -> None:
    """20 epochs on the paper subview with the paper's parameters, the graph kept in the loop across
    epochs (no reload): the same node count as the cpu backend and a quantisation error within 1 %.
    (Measured with the lazy error gain: 1000 nodes each, 1.4720 px against 1.4673, +0.32 %; about 20 s
    of model time.)"""
    img = cv2.imread(str(shared_dir / "paper_subview_160x120.png"), cv2.IMREAD_GRAYSCALE)
    ys, xs = np.nonzero(img > 127)
    samples = np.stack([xs, ys], axis=1).astype(np.float64)
    params = GngParams()
    rng = np.random.default_rng(7)
    start = samples[rng.choice(len(samples), 2, replace=False)]
    cpu = GngState(start.copy(), np.zeros(2), np.zeros((0, 3), np.int64), 0)
    op, frac = SPEC["CMD_OP_LSB"], SPEC["COORD_FRAC_BITS"]
    loop = LoopModel(16, SPEC["N_MAX"], SPEC["DEG_MAX"])
    cfg = {"n_active": 2, "rate_win": rate_to_fixed("step", params.step),
           "rate_neigh": rate_to_fixed("neighbour_step", params.neighbour_step),
           "inv_decay": inv_decay_to_fixed("error_decay_rate", params.error_decay_rate),
           "min_dist2": min_dist2_fixed(params.min_distance_for_update), "max_age": params.max_edge_age,
           "lam": params.n_iter_before_neuron_added, "max_nodes": params.max_nodes,
           "split": rate_to_fixed("after_split_error_decay_rate", params.after_split_error_decay_rate)}
    loop.host(SPEC["OP_CLEAR"] << op, (0, 0, 0, 0), cfg)
    loop.clear_edges()
    for slot, (x, y) in enumerate(start.astype(np.int64)):
        loop.host(SPEC["OP_WRITE"] << op, (slot | (1 << SPEC["ARG0_VALID_BIT"]), int(x) << frac, int(y) << frac, 0), cfg)
    frame: list[int] = []
    for _ in range(20):
        order = samples[rng.permutation(len(samples))]
        cpu, _ = CpuBackend().train_epoch(cpu, order, params)
        words = [sample_word(int(x), int(y)) for x, y in order]
        for k, word in enumerate(words):
            frame = loop.sample(word, k == len(words) - 1, cfg) or frame
    nodes = _fabric_nodes(frame, loop.n_cur)
    assert loop.outcomes["new"] > 0 and loop.outcomes["cap"] > 0  # it grew, and stopped at max_nodes
    assert len(nodes) == len(cpu.weights) == params.max_nodes
    q_cpu, q_fab = _quantisation_error(samples, cpu.weights), _quantisation_error(samples, nodes)
    assert abs(q_fab - q_cpu) / q_cpu < 0.01, (q_fab, q_cpu)
