"""GNG training on the sample loop in fabric (gng_soc): the graph stays on chip across epochs.

The first epoch (or one whose graph is not the one this trainer returned last) loads it: `configure`
(10 writes) and `load` (the nodes; the edges cleared). Every epoch after that is the samples buffer,
the DMA descriptors and start, the irq and the write-back read (6 writes + 3 reads, nothing per sample);
insertion, edge ageing and removal, decay and the max_nodes cap all run in the fabric. The write-back
is compacted into the estimator's form: valid slots in slot order, edges renumbered.

Epochs back to back (`train_epochs`, what the estimator's `fit` runs without an early stop): the samples
go onto the sample grid and into stream words once, each epoch's words are a gather of its order, and
the ARM's work of an epoch (the next one's words, the last one's tables decoded and compacted) runs
while the fabric runs the epoch between them (`LoopDriver.run_epochs`), not between two epochs.

The loop takes integer pixels; the estimator's samples are floats (a downscaled view's are fractional).
They go to the fabric on a sample grid (fixedpoint.SampleGrid: whole-pixel offset, power-of-two scale,
the identity for integer pixels in range), the graph is loaded and comes back through it, and the
minimum distance, the errors and the mean distance scale with it, so the graph is NeuPy's up to the
grid's rounding of each sample (half a grid step) and the fixed point.

The write-back's tail carries the epoch's statistics the estimator needs:
- its updates (samples not skipped by min_distance_for_update), added to `n_updates`: exact with any
  minimum distance;
- the sum of its winners' distances (each floor(sqrt(dist2)) in Q.8 pixels, skipped samples included, as
  the cpu backend sums them), so the mean distance is that sum over the samples: the estimator's `tol`
  early stop works as on the cpu backend. Against the float GNG making the same choices (winners, edges,
  skips), each distance is off by less than 1/256 px (the floored root), plus sqrt(2) * 7/256 px (the
  search floors the node to 1/32 px, SEARCH_FRAC_BITS), plus the distance of the winner from its float
  twin (each move rounds a coordinate by at most 1/512 px and the Q1.16 rates are off by at
  most 2**-17, so m moves put a node at most m * (sqrt(2)/512 + 2**-17 * sqrt(2) * span) px from its twin,
  span the largest sample-to-node distance).
- the error gain H: the fabric decays lazily (each node's error word is e' = E * H, H the product of
  1 / decay over the decay steps since the load, renormalised by halving), so the errors handed back
  are e' / H in float; the graph on chip keeps e' and H, and a load (CLEAR: H = 1.0) writes E itself.
What it does not carry:
- the insertion phase: the fabric counts updates from the load, so a graph loaded with n_updates not a
  multiple of lambda inserts at another phase than NeuPy would; from a fresh fit (n_updates 0) it agrees.
Edges cannot be loaded (the loop has no edge write), so a graph with edges that is not the one on chip
is refused.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from discmahn_driver.errors import DeviceError, DriverInputError
from discmahn_driver.fixedpoint import (COORD_SCALE, SampleGrid, coords_to_fixed, errors_to_fixed,
                                        inv_decay_to_fixed, min_dist2_fixed, rate_to_fixed)
from discmahn_driver.loop import BEAT_BYTES, LoopDriver, LoopTables, NodeWord, sample_words, table_words
from discmahn_models.spec import SPEC


@dataclass
class EpochResult:
    """The trained graph in float, compact indices (slot order), plus NeuPy's mean winner distance."""

    weights: np.ndarray
    errors: np.ndarray
    edges: np.ndarray
    n_updates: int
    mean_distance: float


def _check_params(params, k: int, n_max: int) -> None:
    """Refused before any register is written: what the fabric's slots and counters cannot hold."""
    if not 2 <= k <= n_max:
        raise DriverInputError(f"the accelerator trains 2..{n_max} nodes, got {k}")
    if params.max_nodes > n_max:
        raise DriverInputError(f"max_nodes {params.max_nodes} exceeds the accelerator's {n_max} node slots")
    if params.n_iter_before_neuron_added < 1 or params.max_edge_age < 0:
        raise DriverInputError("n_iter_before_neuron_added must be >= 1 and max_edge_age >= 0")


def configure(driver: LoopDriver, k: int, params, insertion: bool = True, scale: float = 1.0) -> None:
    """The loop's parameters from the estimator's (NeuPy's names) in the fabric's fixed point, for a graph
    of k nodes; without `insertion` (lambda 0) it keeps its k nodes. `scale` is the sample grid's
    (SampleGrid): the minimum distance is in grid pixels."""
    ins = {"lam": params.n_iter_before_neuron_added, "max_nodes": params.max_nodes,
           "split": rate_to_fixed("after_split_error_decay_rate", params.after_split_error_decay_rate)}
    driver.configure(k, rate_to_fixed("step", params.step), rate_to_fixed("neighbour_step", params.neighbour_step),
                     inv_decay_to_fixed("error_decay_rate", params.error_decay_rate),
                     min_dist2_fixed(params.min_distance_for_update * scale), params.max_edge_age,
                     **(ins if insertion else {}))


_NO_ORDER = object()  # train_epochs without an epoch (None is an order: the samples as given)


class LoopBuffers(NamedTuple):
    """A trainer's DMA buffers: the pair an epoch runs on, and the spare pair of epochs back to back."""

    samples: object
    tables: object
    spare_samples: object
    spare_tables: object


class LoopTrainer:
    """NeuPy-GNG epochs on gng_soc behind `device` (MMIO `read`/`write`, PYNQ-style `allocate`, the
    irq's `wait`): discmahn_sim.soc's ModelSoc or RtlSoc off the board."""

    def __init__(self, device):
        self.device = device
        n_max = device.read(SPEC["LOOP_REG_INFO"]) >> SPEC["INFO_NMAX_LSB"]
        self._tables = device.allocate(table_words(n_max, SPEC["DEG_MAX"]))
        self._samples = device.allocate(1)
        # the second buffer pair of epochs back to back (run_epochs)
        self._spare_tables = device.allocate(table_words(n_max, SPEC["DEG_MAX"]))
        self._spare_samples = device.allocate(1)
        self.driver = LoopDriver(device, self._samples, self._tables, interrupt=device)
        self._held: EpochResult | None = None  # the graph on chip, as last returned
        self._grid = SampleGrid()                # the held graph's sample grid
        self._params = None

    @property
    def buffers(self) -> LoopBuffers:
        """Its DMA buffers (new sample buffers when an epoch is longer than any before)."""
        return LoopBuffers(self._samples, self._tables, self._spare_samples, self._spare_tables)

    def holds(self, weights: np.ndarray, errors: np.ndarray, edges: np.ndarray) -> bool:
        """True when these are the arrays of the last result: the graph on chip is that graph."""
        h = self._held
        return h is not None and weights is h.weights and errors is h.errors and edges is h.edges

    def train_epoch(self, weights: np.ndarray, errors: np.ndarray, edges: np.ndarray, n_updates: int,
                    samples: np.ndarray, params) -> EpochResult:
        """One pass over `samples` (float pixels, in the order given) from the given graph, on the held
        graph's sample grid while the samples fit it, else on theirs (SampleGrid)."""
        *_, result = self.train_epochs(weights, errors, edges, n_updates, samples, [None], params)
        return result

    def train_epochs(self, weights: np.ndarray, errors: np.ndarray, edges: np.ndarray, n_updates: int,
                     samples: np.ndarray, orders: Iterable[np.ndarray | None], params) -> Iterator[EpochResult]:
        """Epochs back to back from the given graph, epoch k a pass over samples[orders[k]] (float pixels;
        an order is an index array, or None for the samples as given: no index to check, no gather), through `LoopDriver.run_epochs`: each result is yielded while the
        fabric runs the next epoch, so the ARM's work (the next epoch's words, this one's tables) stands
        beside the fabric's, not between its epochs, and the samples go onto the sample grid once for all
        the epochs. The results are those of `train_epoch` over samples[order] one epoch after the other.
        An order that is not indices into the samples (or longer than they are: the sample buffers hold
        that many) stops the run with a DriverInputError after the epoch before it. Stopped early by the
        caller, the epoch already started has run on chip but is not returned, so the graph on chip is no
        longer the last result: the next epoch from that result loads it again (refused when it has
        edges). Not reentrant."""
        it = iter(orders)
        first = next(it, _NO_ORDER)
        if first is _NO_ORDER:
            return
        points, grid = self._prepare(weights, errors, edges, samples, params)
        words = sample_words(points)  # once for all the epochs: each is a gather of them
        sizes: list[int] = []

        def epochs() -> Iterator[np.ndarray]:
            for order in itertools.chain([first], it):
                if order is None:
                    sizes.append(len(words))
                    yield words
                    continue
                index = np.asarray(order)
                if (index.ndim != 1 or not len(index) or not np.issubdtype(index.dtype, np.integer)
                        or index.min() < 0 or index.max() >= len(words)):
                    raise DriverInputError(f"an epoch's order must be 1 to {len(words)} indices into the samples")
                sizes.append(len(index))
                yield words[index]

        self._held = None  # until the run ends: the graph on chip runs ahead of the results
        count, result = n_updates, None
        runs = self.driver.run_epochs(epochs(), self._spare_samples, self._spare_tables)
        try:
            for k, tables in enumerate(runs):
                count += tables.updates
                result = _compact(tables, count, sizes[k], grid)
                yield result
        finally:
            runs.close()  # stopped early: the epoch running is finished (the device idle), not returned
        self._held = result

    def _prepare(self, weights: np.ndarray, errors: np.ndarray, edges: np.ndarray, samples: np.ndarray,
                 params) -> tuple[np.ndarray, SampleGrid]:
        """The samples' grid pixels and their sample grid: the held graph's grid while the samples fit
        it, else theirs, loading the graph (refused when it has edges); the parameters written when they
        changed; sample buffers for all of them."""
        k = len(weights)
        _check_params(params, k, self.driver.n_max)
        on_chip = self.holds(weights, errors, edges)
        points = self._grid.points(samples) if on_chip else None  # the held graph's grid, if it holds them
        held = points is not None
        grid = self._grid if held else SampleGrid.for_samples(samples)
        if not held:
            points = grid.points(samples)
        if len(points) == 0:
            raise DriverInputError("an epoch needs at least one sample")
        if not held:
            if len(np.asarray(edges).reshape(-1, 3)):
                why = ("these samples leave the sample grid of the graph on chip" if on_chip else
                       "it starts a graph without them and keeps its own on chip")
                raise DriverInputError(f"the loop in fabric cannot load edges: {why} (train a graph with "
                                       "edges on cpu)")
            nodes = zip(coords_to_fixed(grid.to_grid(weights)), errors_to_fixed(np.asarray(errors) * grid.scale))
            self._held, self._grid = None, grid  # a failed load leaves no graph held
            self._configure(k, params)
            self.driver.load([NodeWord(int(x), int(y), int(e), True) for (x, y), e in nodes])
        elif params != self._params:
            self._configure(k, params)  # N_ACTIVE is taken only at a load: the graph on chip stays
        self._ensure_samples(len(points))
        return points, grid

    def _configure(self, k: int, params) -> None:
        configure(self.driver, k, params, scale=self._grid.scale)
        self._params = params

    def _ensure_samples(self, count: int) -> None:
        """Both sample buffers at least `count` words (new ones when the epoch is longer than any before)."""
        if self._samples.nbytes < count * BEAT_BYTES:
            self._samples = self.device.allocate(count)
            self._spare_samples = self.device.allocate(count)
            self.driver.samples = self._samples


def _compact(tables: LoopTables, n_updates: int, n_samples: int, grid: SampleGrid) -> EpochResult:
    """The write-back as the estimator's graph (valid slots in slot order, edges renumbered, i < j, sorted)
    with the epoch's mean winner distance, from the sample grid back to pixels. The frame has a < b in
    every edge and renumbering keeps the slots' order, so one sort on a single integer key (i, j, age)
    orders the edges; the frame's rows are in slot order already, so a stable (merge) sort of it is
    quick: this runs on the ARM every epoch."""
    valid = tables.nodes[:, 3] == 1
    index = np.cumsum(valid) - 1
    slot_a, slot_b, age = tables.edges.T
    if len(age) and not (valid[slot_a].all() and valid[slot_b].all() and (slot_a < slot_b).all()):
        raise DeviceError("the write-back has an edge to a slot that is not valid, or one with a >= b")
    a, b = index[slot_a], index[slot_b]
    order = np.argsort((a * len(valid) + b) << SPEC["AGE_BITS"] | age, kind="stable")  # rows come in order
    rows = np.empty((len(order), 3), np.int64)
    rows[:, 0], rows[:, 1], rows[:, 2] = a[order], b[order], age[order]
    return EpochResult(grid.from_grid(tables.nodes[valid, :2] / COORD_SCALE),
                       tables.errors()[valid] / grid.scale, rows, n_updates,
                       tables.distance_sum / COORD_SCALE / n_samples / grid.scale)
