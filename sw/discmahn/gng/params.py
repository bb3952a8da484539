"""GNG hyper-parameters (defined with every other default in `discmahn.config`) and the training
state, shared by every backend (cpu, model, rtl)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from discmahn.config import GngParams

__all__ = ["GngParams", "GngState"]


@dataclass
class GngState:
    """The graph a backend trains, in float64 whatever the backend computes in.

    `edges` rows are (i, j, age) with i < j; nodes are indexed 0..K-1 with no gaps.
    `n_updates` counts NeuPy's updates (samples not skipped), which times node insertion.
    """

    weights: np.ndarray  # (K, 2) float64
    errors: np.ndarray  # (K,) float64
    edges: np.ndarray  # (E, 3) int64
    n_updates: int = 0

    def copy(self) -> "GngState":
        return GngState(self.weights.copy(), self.errors.copy(), self.edges.copy(), self.n_updates)
