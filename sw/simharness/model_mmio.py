"""The `model` MMIO backend: the register-level model of gng_accel in-process, behind `read`/`write`."""
from __future__ import annotations

from discmahn_models.device import GngDeviceModel
from discmahn_models.spec import SPEC


class ModelMmio:
    """The bit- and cycle-accurate model behind the MMIO interface."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"]):
        self.device = GngDeviceModel(lanes, n_max)

    def read(self, offset: int) -> int:
        return self.device.read(offset)

    def write(self, offset: int, value: int) -> None:
        self.device.write(offset, value)

    def close(self) -> None:
        """Nothing to release; present so every backend closes the same way."""
