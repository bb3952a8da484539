"""Backends by name, so the estimator never knows whether its kernel is float, model or RTL."""
from __future__ import annotations

from typing import Protocol

import numpy as np

from discmahn.errors import InputError
from discmahn.gng.params import GngParams, GngState

BACKENDS = ("cpu", "model", "rtl")


class Backend(Protocol):
    """Runs one epoch of GNG updates over samples in the order given."""

    name: str

    def train_epoch(self, state: GngState, samples: np.ndarray, params: GngParams) -> tuple[GngState, float]:
        ...

    def close(self) -> None:
        """Release what the backend holds (the rtl backend's simulator); in-process ones hold nothing."""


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
