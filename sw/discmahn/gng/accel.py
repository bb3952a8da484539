"""The `model` and `rtl` GNG backends: the sample loop in fabric (gng_soc) behind the backend protocol
the estimator calls (`train_epoch(state, samples, params)`).

`loop_device(kind, ...)` opens gng_soc: `model` its bit- and cycle-exact model in-process, `rtl` the
Verilog in a simulator (Verilator by default), started on first use and stopped by close() or at exit.
`LoopBackend` runs the estimator's epochs on it through the ARM-side driver
(discmahn_driver.loop_training: the graph kept on chip, insertion in the fabric).
"""
from __future__ import annotations

import atexit
from collections.abc import Iterable, Iterator

import numpy as np

from discmahn.config import AccelOptions
from discmahn.errors import DiscmahnError, InputError
from discmahn.gng.params import GngParams, GngState
from discmahn_driver.errors import DeviceError, DriverError
from discmahn_driver.loop_training import LoopTrainer
from discmahn_models.spec import SPEC

KINDS = ("model", "rtl")


def _check_kind(kind: str, lanes: int, n_max: int) -> None:
    """Refused before anything starts: an unknown kind, a lane count the RTL does not build."""
    if kind not in KINDS:
        raise InputError(f"unknown accelerator backend {kind!r}: choose one of {', '.join(KINDS)}")
    if lanes not in (1, 2, 4, 8, 16, 32, 64) or lanes > n_max:
        raise InputError(f"lanes must be a power of two up to 64 and at most n_max, got {lanes}")


def loop_device(kind: str = "model", lanes: int = AccelOptions.lanes, n_max: int = SPEC["N_MAX"],
                sim: str = "verilator"):
    """gng_soc behind MMIO with its DDR allocator and irq: the model in-process or the RTL in a simulator
    (close() it)."""
    _check_kind(kind, lanes, n_max)
    from discmahn_sim.soc import ModelSoc, RtlSoc

    return ModelSoc(lanes, n_max) if kind == "model" else RtlSoc(lanes, n_max, sim)


class LoopBackend:
    """GNG epochs on the sample loop in fabric (model or simulated RTL of gng_soc), the graph kept on chip
    from one epoch to the next (close() loses it). The device opens on first use (a simulator is stopped
    at exit). Its n_updates and mean distance come from the write-back's tail
    (discmahn_driver.loop_training), so `tol` stops it early as it does the cpu one."""

    def __init__(self, kind: str = "model", lanes: int = AccelOptions.lanes, n_max: int = SPEC["N_MAX"],
                 sim: str = "verilator"):
        _check_kind(kind, lanes, n_max)
        self.name = kind
        self.lanes, self.n_max, self.sim = lanes, n_max, sim
        self._device = None
        self._trainer: LoopTrainer | None = None

    def _ensure(self) -> LoopTrainer:
        if self._trainer is None:
            self._device = loop_device(self.name, self.lanes, self.n_max, self.sim)
            self._trainer = LoopTrainer(self._device)
            if self.name == "rtl":
                atexit.register(self.close)
        return self._trainer

    def train_epoch(self, state: GngState, samples: np.ndarray, params: GngParams) -> tuple[GngState, float]:
        """One epoch in the accelerator's fixed point; the graph comes back in float64, compacted."""
        *_, last = self.train_epochs(state, samples, [None], params)
        return last

    def train_epochs(self, state: GngState, samples: np.ndarray, orders: Iterable[np.ndarray | None],
                     params: GngParams) -> Iterator[tuple[GngState, float]]:
        """Epochs back to back, epoch k over samples[orders[k]] (None: as given; LoopTrainer.train_epochs: the samples put
        into the fabric's form once, each result decoded while the fabric runs the next), each epoch's
        graph and mean distance as train_epoch would give them one after the other."""
        try:
            runs = self._ensure().train_epochs(state.weights, state.errors, state.edges, state.n_updates,
                                               samples, orders, params)
            for result in runs:
                yield GngState(result.weights, result.errors, result.edges, result.n_updates), result.mean_distance
        except DeviceError as exc:
            raise DiscmahnError(f"accelerator ({self.name}): {exc}") from exc
        except DriverError as exc:
            raise InputError(f"accelerator ({self.name}): {exc}") from exc

    def close(self) -> None:
        """Stop the simulator, if one runs (safe to call more than once)."""
        if self._device is not None:
            self._device.close()
        self._device = None
        self._trainer = None
