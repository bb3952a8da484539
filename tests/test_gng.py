"""The float GNG: NeuPy's semantics exactly (against the NumPy transcription), warm starts, seeds."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from discmahn.errors import InputError
from discmahn.gng import GngParams, GngState, GrowingNeuralGas
from discmahn.paper import nodes_by_rule
from discmahn.gng.cpu import CpuBackend
from discmahn.gng.reference import ReferenceBackend


@pytest.fixture(scope="module")
def paper_pixels(shared_dir):
    img = cv2.imread(str(shared_dir / "paper_subview_160x120.png"), cv2.IMREAD_GRAYSCALE)
    ys, xs = np.nonzero(img > 127)
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _same(a: GngState, b: GngState) -> None:
    assert a.n_updates == b.n_updates
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_allclose(a.errors, b.errors, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.edges, b.edges)


@pytest.mark.parametrize("params", [
    GngParams(max_nodes=40, n_iter_before_neuron_added=30, max_edge_age=20),
    GngParams(max_nodes=200, n_iter_before_neuron_added=10, max_edge_age=8, step=0.5, neighbour_step=0.1),
    GngParams(n_start_nodes=5, max_nodes=25, n_iter_before_neuron_added=50, min_distance_for_update=1.5),
])
def test_cpu_matches_neupy_transcription(paper_pixels, params):
    rng = np.random.default_rng(3)
    samples = paper_pixels[rng.permutation(len(paper_pixels))[:3000]]
    start = paper_pixels[rng.choice(len(paper_pixels), params.n_start_nodes, replace=False)]
    state = GngState(start, np.zeros(len(start)), np.zeros((0, 3), dtype=np.int64), 0)
    a, ma = CpuBackend().train_epoch(state, samples, params)
    b, mb = ReferenceBackend().train_epoch(state, samples, params)
    _same(a, b)
    assert ma == pytest.approx(mb, rel=1e-12)
    # and a second epoch continues from the exported state identically
    a2, _ = CpuBackend().train_epoch(a, samples[::-1], params)
    b2, _ = ReferenceBackend().train_epoch(b, samples[::-1], params)
    _same(a2, b2)


def test_edges_die_and_nodes_with_them(paper_pixels):
    """With a tiny max_edge_age edges expire and nodes left alone are removed, as in NeuPy."""
    params = GngParams(max_nodes=60, n_iter_before_neuron_added=5, max_edge_age=2)
    samples = paper_pixels[np.random.default_rng(0).permutation(len(paper_pixels))[:2000]]
    state = GngState(samples[:2].copy(), np.zeros(2), np.zeros((0, 3), dtype=np.int64), 0)
    a, _ = CpuBackend().train_epoch(state, samples, params)
    b, _ = ReferenceBackend().train_epoch(state, samples, params)
    _same(a, b)
    assert len(a.weights) < 2 + 2000 // 5  # removals happened
    assert a.edges[:, 2].max() <= params.max_edge_age + 1


def test_fit_is_seeded_and_partial_fit_warm_starts(paper_pixels):
    whole = GrowingNeuralGas(epochs=4, seed=7).fit(paper_pixels)
    again = GrowingNeuralGas(epochs=4, seed=7).fit(paper_pixels)
    np.testing.assert_array_equal(whole.nodes_, again.nodes_)
    split = GrowingNeuralGas(epochs=2, seed=7).fit(paper_pixels).partial_fit(paper_pixels, epochs=2)
    np.testing.assert_array_equal(whole.nodes_, split.nodes_)
    np.testing.assert_array_equal(whole.edges_, split.edges_)
    other = GrowingNeuralGas(epochs=4, seed=8).fit(paper_pixels)
    assert not np.array_equal(whole.nodes_, other.nodes_)


def test_paper_run_fills_the_free_space(paper_pixels):
    gng = GrowingNeuralGas(epochs=20, seed=0).fit(paper_pixels)
    assert len(gng.nodes_) == 1000  # the paper's max_nodes is reached
    assert gng.quantisation_error(paper_pixels) < 2.0
    assert gng.history_[-1] < gng.history_[0]
    assert gng.n_updates_ == 20 * len(paper_pixels)


def test_early_stop(paper_pixels):
    gng = GrowingNeuralGas(epochs=50, seed=0, tol=0.05, n_iter_no_change=2).fit(paper_pixels)
    assert gng.stopped_early_ and len(gng.history_) < 50


@pytest.mark.parametrize("bad, message", [
    (np.zeros((5, 3)), "shape"),
    (np.zeros((1, 2)), "at least"),
    (np.array([[0.0, np.nan], [1.0, 1.0]]), "NaN"),
])
def test_bad_samples(bad, message):
    with pytest.raises(InputError, match=message):
        GrowingNeuralGas().fit(bad)


def test_bad_params_fail_in_fit_not_init(paper_pixels):
    """scikit-learn's rule: the constructor only stores; fit checks."""
    for gng, message in ((GrowingNeuralGas(GngParams(step=1.5)), "step"), (GrowingNeuralGas(backend="gpu"), "backend"),
                         (GrowingNeuralGas(epochs=-1), "epochs"), (GrowingNeuralGas(seed=-1), "seed")):
        with pytest.raises(InputError, match=message):
            gng.fit(paper_pixels)


def test_get_and_set_params_round_trip(paper_pixels):
    gng = GrowingNeuralGas(GngParams(max_nodes=50), epochs=2, seed=3)
    params = gng.get_params()
    assert params["params"].max_nodes == 50 and params["epochs"] == 2 and params["seed"] == 3
    other = GrowingNeuralGas().set_params(**params)
    assert other.get_params() == params
    a, b = gng.fit(paper_pixels), other.fit(paper_pixels)
    assert np.array_equal(a.nodes_, b.nodes_) and np.array_equal(a.edges_, b.edges_)
    with pytest.raises(InputError, match="no parameters"):
        gng.set_params(lr=0.1)


def test_node_count_follows_the_papers_rule(paper_pixels):
    """Table 2's rule: one node every 100 updates, so |S_free|/100 more nodes per epoch until the cap."""
    counts = []
    GrowingNeuralGas(epochs=9, seed=1).fit(paper_pixels, on_epoch=lambda e, s, m: counts.append(len(s.weights)))
    p = GngParams()
    assert counts == [nodes_by_rule(len(paper_pixels), e, p.n_start_nodes, p.n_iter_before_neuron_added, p.max_nodes)
                      for e in range(1, 10)]
    assert counts[-1] == 1000 and counts[0] == 2 + len(paper_pixels) // 100


def test_warm_start_goes_on_from_a_given_graph():
    """A camera relearning part of its view starts from the nodes it had there."""
    nodes = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    gng = GrowingNeuralGas(GngParams(max_nodes=3), seed=1).warm_start(nodes, np.array([[1, 0], [1, 2]]))
    assert np.array_equal(gng.nodes_, nodes) and gng.edges_.tolist() == [[0, 1], [1, 2]]
    samples = np.random.default_rng(0).uniform(20, 30, (400, 2))
    gng.partial_fit(samples, epochs=3)
    assert len(gng.nodes_) == 3 and (gng.nodes_ > 15).all()  # pulled onto the new samples, no node added
    with pytest.raises(InputError, match="at least 2 nodes"):
        GrowingNeuralGas().warm_start(nodes[:1], np.zeros((0, 2)))
