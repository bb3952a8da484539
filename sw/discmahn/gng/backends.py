"""Backends by name, so the estimator never knows whether its kernel is float, model or RTL."""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Protocol

import numpy as np

from discmahn.errors import InputError
from discmahn.gng.params import GngParams, GngState

BACKENDS = ("cpu", "model", "rtl")


class Backend(Protocol):
    """Runs one epoch of GNG updates over samples in the order given. A backend may also run several
    epochs back to back (`train_epochs(state, samples, orders, params)`, epoch k over samples[orders[k]],
    yielding what `train_epoch` would return for each): the accelerator's puts the samples into the
    fabric's form once for all of them and overlaps the ARM's work between epochs with the fabric's."""

    name: str

    def train_epoch(self, state: GngState, samples: np.ndarray, params: GngParams) -> tuple[GngState, float]:
        ...

    def close(self) -> None:
        """Release what the backend holds (the rtl backend's simulator); in-process ones hold nothing."""


def train_epochs(backend: Backend, state: GngState, samples: np.ndarray, orders: Iterable[np.ndarray],
                 params: GngParams) -> Iterator[tuple[GngState, float]]:
    """Each epoch's (graph, mean distance) in turn, epoch k over samples[orders[k]]: through the backend's
    own `train_epochs` when it has one, else one `train_epoch` after another."""
    own = getattr(backend, "train_epochs", None)
    if own is not None:
        yield from own(state, samples, orders, params)
        return
    for order in orders:
        state, mean_error = backend.train_epoch(state, samples[order], params)
        yield state, mean_error


def make_backend(name: str) -> Backend:
    """A backend by name: `cpu` (float, Numba), `model` / `rtl`: the sample loop in fabric (gng_soc)
    as its model or its RTL in a simulator."""
    if name == "cpu":
        from discmahn.gng.cpu import CpuBackend

        return CpuBackend()
    if name in ("model", "rtl"):
        from discmahn.gng.accel import LoopBackend

        return LoopBackend(kind=name)
    raise InputError(f"unknown GNG backend {name!r}: choose one of {', '.join(BACKENDS)}")
