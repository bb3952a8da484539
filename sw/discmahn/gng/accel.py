"""The `model` and `rtl` GNG backends: the accelerator driver's fixed-point training loop, behind the
backend protocol the estimator calls (`train_epoch(state, samples, params)`).

`model` runs the bit-accurate kernel model in-process; `rtl` runs the same driver code against the
Verilog in a simulator (Verilator by default), started on first use and stopped by close() or at exit.

`loop_device(kind, ...)` opens the sample loop in fabric (gng_soc) the same two ways, for the per-epoch
driver (discmahn_driver.loop). The map's backends stay on the per-sample design until the loop has
insertion: at a fixed node count it cannot run Fritzke's GNG.
"""
from __future__ import annotations

import atexit

import numpy as np

from discmahn.config import AccelOptions
from discmahn.errors import DiscmahnError, InputError
from discmahn.gng.params import GngParams, GngState
from discmahn_driver.accelerator import Accelerator
from discmahn_driver.errors import DeviceError, DriverError
from discmahn_driver.training import GngTrainer
from discmahn_models.spec import SPEC
from discmahn_sim.model_mmio import ModelMmio

KINDS = ("model", "rtl")


def loop_device(kind: str = "model", lanes: int = AccelOptions.lanes, n_max: int = SPEC["N_MAX"],
                sim: str = "verilator"):
    """gng_soc behind MMIO with its DDR allocator and irq: the model in-process or the RTL in a simulator
    (close() it)."""
    if kind not in KINDS:
        raise InputError(f"unknown accelerator backend {kind!r}: choose one of {', '.join(KINDS)}")
    if lanes not in (1, 2, 4, 8, 16, 32, 64) or lanes > n_max:
        raise InputError(f"lanes must be a power of two up to 64 and at most n_max, got {lanes}")
    from discmahn_sim.soc import ModelSoc, RtlSoc

    return ModelSoc(lanes, n_max) if kind == "model" else RtlSoc(lanes, n_max, sim)


class AccelBackend:
    """GNG epochs on the accelerator (model or simulated RTL) with `lanes` distance lanes."""

    def __init__(self, kind: str = "model", lanes: int = AccelOptions.lanes, n_max: int = SPEC["N_MAX"],
                 sim: str = "verilator"):
        if kind not in KINDS:
            raise InputError(f"unknown accelerator backend {kind!r}: choose one of {', '.join(KINDS)}")
        if lanes not in (1, 2, 4, 8, 16, 32, 64) or lanes > n_max:
            raise InputError(f"lanes must be a power of two up to 64 and at most n_max, got {lanes}")
        self.name = kind
        self.lanes, self.n_max, self.sim = lanes, n_max, sim
        self._mmio = None
        self._trainer: GngTrainer | None = None

    def _ensure(self) -> GngTrainer:
        if self._trainer is None:
            if self.name == "model":
                self._mmio = ModelMmio(self.lanes, self.n_max)
            else:
                from discmahn_sim.rtl_mmio import RtlMmio

                self._mmio = RtlMmio(self.lanes, self.n_max, self.sim)
                atexit.register(self.close)
            self._trainer = GngTrainer(Accelerator(self._mmio))
        return self._trainer

    def train_epoch(self, state: GngState, samples: np.ndarray, params: GngParams) -> tuple[GngState, float]:
        """One epoch in the accelerator's fixed point; the graph comes back in float64, compacted."""
        try:
            result = self._ensure().train_epoch(state.weights, state.errors, state.edges, state.n_updates,
                                                samples, params)
        except DeviceError as exc:
            raise DiscmahnError(f"accelerator ({self.name}): {exc}") from exc
        except DriverError as exc:
            raise InputError(f"accelerator ({self.name}): {exc}") from exc
        return GngState(result.weights, result.errors, result.edges, result.n_updates), result.mean_distance

    def close(self) -> None:
        """Stop the simulator, if one runs (safe to call more than once)."""
        if self._mmio is not None:
            self._mmio.close()
        self._mmio = None
        self._trainer = None
