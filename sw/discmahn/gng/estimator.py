"""GrowingNeuralGas as a scikit-learn style estimator over 2-D points (free pixels).

The estimator owns everything random (start nodes, the shuffle of every epoch) so that every
backend sees exactly the same inputs; backends only run the update rule.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from discmahn.config import MappingOptions, check_seed, default_of
from discmahn.errors import InputError
from discmahn.gng.backends import Backend, make_backend, train_epochs
from discmahn.gng.params import GngParams, GngState

EpochCallback = Callable[[int, GngState, float], None]
_PARAM_NAMES = ("params", "epochs", "seed", "backend", "tol", "n_iter_no_change")


class GrowingNeuralGas:
    """Fritzke's growing neural gas with NeuPy's GrowingNeuralGas semantics.

    Every epoch visits the samples in a fresh seeded shuffle. NeuPy's default is
    `shuffle_data=False` (the samples in the order given, every epoch); the paper's runs shuffled,
    and it matters: after 5 epochs from the same start on the paper subview the unshuffled run has
    a mean quantisation error of 5.7 px against 2.0 px shuffled.
    `fit` starts from `n_start_nodes` distinct random samples; `partial_fit` continues from the
    current graph (warm start), drawing shuffles from the same seeded generator, so
    `fit(X, epochs=a)` then `partial_fit(X, epochs=b)` equals `fit(X, epochs=a + b)`.
    Optional early stop: after `n_iter_no_change` epochs whose mean quantisation error improved
    by less than `tol` (relative), training stops (`stopped_early_` is then True).
    """

    def __init__(
        self,
        params: GngParams = GngParams(),
        epochs: int = default_of(MappingOptions, "epochs"),
        seed: int = 0,
        backend: str | Backend = "cpu",
        tol: float | None = None,
        n_iter_no_change: int = 2,
    ) -> None:
        # scikit-learn's rule: store the parameters as given; `fit` checks them.
        self.params = params
        self.epochs = epochs
        self.seed = seed
        self.backend = backend
        self.tol = tol
        self.n_iter_no_change = n_iter_no_change
        self.state_: GngState | None = None

    def get_params(self, deep: bool = True) -> dict:
        """The constructor's parameters, as scikit-learn's `get_params`."""
        return {name: getattr(self, name) for name in _PARAM_NAMES}

    def set_params(self, **params: object) -> "GrowingNeuralGas":
        """Change constructor parameters (checked at the next `fit`); returns self."""
        unknown = sorted(set(params) - set(_PARAM_NAMES))
        if unknown:
            raise InputError(f"GrowingNeuralGas has no parameters {unknown}")
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def close(self) -> None:
        """Stop the backend's simulator now, not at exit (rtl backend); the graph stays readable."""
        if getattr(self, "backend_", None) is not None:
            self.backend_.close()

    def fit(self, X: np.ndarray, epochs: int | None = None, on_epoch: EpochCallback | None = None) -> "GrowingNeuralGas":
        """Train from scratch for `epochs` (default: the constructor's) over the rows of X."""
        self._check()
        X = _check_samples(X, self.params.n_start_nodes)
        self._rng = np.random.default_rng(self.seed)
        start = X[self._rng.choice(len(X), size=self.params.n_start_nodes, replace=False)]
        self.state_ = GngState(start.copy(), np.zeros(len(start)), np.zeros((0, 3), dtype=np.int64), 0)
        self.history_: list[float] = []
        self.stopped_early_ = False
        return self._run(X, self.epochs if epochs is None else epochs, on_epoch)

    def warm_start(self, nodes: np.ndarray, edges: np.ndarray) -> "GrowingNeuralGas":
        """Take an existing graph (nodes (K, 2), edges (E, 2)) as the current one, errors and edge
        ages zero, so `partial_fit` goes on from it: a camera relearning the part of its view that
        changed starts from the nodes it already had there."""
        self._check()
        nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
        if len(nodes) < 2:
            raise InputError(f"a warm start needs at least 2 nodes, got {len(nodes)}")
        pairs = np.sort(np.asarray(edges, dtype=np.int64).reshape(-1, 2), axis=1)
        ages = np.zeros((len(pairs), 1), dtype=np.int64)
        self.state_ = GngState(nodes.copy(), np.zeros(len(nodes)), np.hstack([pairs, ages]), 0)
        self._rng = np.random.default_rng(self.seed)
        self.history_ = []
        self.stopped_early_ = False
        return self

    def partial_fit(self, X: np.ndarray, epochs: int = 1, on_epoch: EpochCallback | None = None) -> "GrowingNeuralGas":
        """Continue training the current graph for `epochs` more; starts fresh if not fitted yet."""
        if self.state_ is None:
            return self.fit(X, epochs, on_epoch)
        return self._run(_check_samples(X, 1), epochs, on_epoch)

    def _check(self) -> None:
        """The parameters, checked when training starts (scikit-learn checks in `fit`, not `__init__`)."""
        if not isinstance(self.params, GngParams):
            raise InputError(f"params must be a GngParams, got {type(self.params).__name__}")
        self.params.check()
        if not isinstance(self.epochs, int) or self.epochs < 0:
            raise InputError(f"epochs must be an integer, at least 0, got {self.epochs!r}")
        check_seed(self.seed)
        if getattr(self, "backend_", None) is None or self.backend_.name != getattr(self.backend, "name", self.backend):
            self.backend_ = make_backend(self.backend) if isinstance(self.backend, str) else self.backend

    def _run(self, X: np.ndarray, epochs: int, on_epoch: EpochCallback | None) -> "GrowingNeuralGas":
        """The epochs back to back (backends.train_epochs: the accelerator overlaps the ARM's work with
        the fabric's), or one at a time with an early stop, which must see an epoch's error before the
        next one starts."""
        self.stopped_early_ = False
        for n in [1] * epochs if self.tol is not None else [epochs]:
            orders = (self._rng.permutation(len(X)) for _ in range(n))
            for self.state_, mean_error in train_epochs(self.backend_, self.state_, X, orders, self.params):
                self.history_.append(mean_error)
                if on_epoch is not None:
                    on_epoch(len(self.history_), self.state_, mean_error)
            if self._converged():
                self.stopped_early_ = True
                break
        return self

    def _converged(self) -> bool:
        """True when the last `n_iter_no_change` epochs each improved by less than `tol`."""
        n = self.n_iter_no_change
        if self.tol is None or len(self.history_) <= n:
            return False
        recent = self.history_[-(n + 1):]
        return all(prev - cur < self.tol * prev for prev, cur in zip(recent, recent[1:]))

    @property
    def nodes_(self) -> np.ndarray:
        return self._fitted().weights

    @property
    def edges_(self) -> np.ndarray:
        """(E, 2) node index pairs, i < j."""
        return self._fitted().edges[:, :2]

    @property
    def errors_(self) -> np.ndarray:
        return self._fitted().errors

    @property
    def n_updates_(self) -> int:
        return self._fitted().n_updates

    def quantisation_error(self, X: np.ndarray) -> float:
        """Mean distance from each row of X to its nearest node."""
        nodes = self.nodes_
        X = np.asarray(X, dtype=np.float64)
        best = np.full(len(X), np.inf)
        for chunk in range(0, len(nodes), 256):
            d = ((X[:, None, :] - nodes[None, chunk:chunk + 256, :]) ** 2).sum(axis=2)
            best = np.minimum(best, d.min(axis=1))
        return float(np.sqrt(best).mean())

    def _fitted(self) -> GngState:
        if self.state_ is None:
            raise InputError("the GNG is not fitted yet: call fit first")
        return self.state_


def _check_samples(X: np.ndarray, n_min: int) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 2:
        raise InputError(f"GNG samples must be an (n, 2) array of points, got shape {X.shape}")
    if len(X) < max(n_min, 2):
        raise InputError(f"GNG needs at least {max(n_min, 2)} samples (free pixels), got {len(X)}")
    if not np.isfinite(X).all():
        raise InputError("GNG samples contain NaN or infinity")
    return np.ascontiguousarray(X)
