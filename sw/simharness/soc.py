"""gng_soc off the board: the device behind the driver's MMIO window, its DDR, DMA buffers and irq, either
the register-level model (discmahn_models.soc, in-process) or the RTL in a simulator (RtlMmio with an
AxiRam on the m_axi port). The driver (discmahn_driver.loop) sees what it sees on PYNQ: `read`/`write`,
buffers with `physical_address`, `flush()` and `invalidate()`, an interrupt with `wait()`.

A buffer's `flush()` copies it into the device's DDR and `invalidate()` copies the DDR back into it:
on the board these are cache maintenance, here they are where the bytes cross into the simulation.
"""
from __future__ import annotations

import numpy as np

from discmahn_models.soc import SocModel
from discmahn_models.spec import SPEC
from discmahn_sim.errors import SimulatorError
from discmahn_sim.rtl_mmio import RtlMmio

DDR_BYTES = 1 << 22         # the simulated DDR: 4 MB, enough for an epoch's samples and tables
BUFFER_BASE = 0x10000       # the first buffer's address (the allocator keeps them 4 KB aligned)
IRQ_WAIT_CYCLES = 1 << 30   # the longest an epoch may take before the irq wait gives up


class SimBuffer(np.ndarray):
    """A numpy array with a DDR address, like PYNQ's PynqBuffer; flush/invalidate move its bytes."""

    physical_address: int

    def __array_finalize__(self, obj) -> None:
        self.physical_address = getattr(obj, "physical_address", 0)
        self._device = getattr(obj, "_device", None)

    def flush(self) -> None:
        self._device.mem_write(self.physical_address, self.tobytes())

    def invalidate(self) -> None:
        data = self._device.mem_read(self.physical_address, self.nbytes)
        self[...] = np.frombuffer(data, self.dtype).reshape(self.shape)


class _Allocator:
    """PYNQ's `allocate(shape, dtype)`: 4 KB-aligned buffers in the device's DDR."""

    def __init__(self) -> None:
        self._next = BUFFER_BASE

    def allocate(self, shape: int | tuple[int, ...], dtype=np.uint32) -> SimBuffer:
        buf = np.zeros(shape, dtype).view(SimBuffer)
        if self._next + buf.nbytes > DDR_BYTES:
            raise SimulatorError(f"the simulated DDR ({DDR_BYTES} bytes) has no room for {buf.nbytes} more")
        buf.physical_address = self._next
        buf._device = self
        self._next += -(-buf.nbytes // 4096) * 4096
        return buf


class ModelSoc(_Allocator):
    """The register-level model: MMIO, DDR and an irq that is up as soon as the epoch was started."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"]):
        super().__init__()
        self.model = SocModel(lanes, n_max, memory_bytes=DDR_BYTES)

    def read(self, offset: int) -> int:
        return self.model.read(offset)

    def write(self, offset: int, value: int) -> None:
        self.model.write(offset, value)

    def mem_write(self, address: int, data: bytes) -> None:
        self.model.memory[address:address + len(data)] = data

    def mem_read(self, address: int, count: int) -> bytes:
        return bytes(self.model.memory[address:address + count])

    def wait(self) -> None:
        """The interrupt: the model finishes an epoch within the CTRL write that starts it."""
        if not self.model.irq:
            raise SimulatorError("wait for the irq with none pending and enabled")

    def close(self) -> None:
        """Nothing to stop (the RTL backend's close stops its simulator)."""


class RtlSoc(_Allocator):
    """gng_soc in a simulator (Verilator or Icarus), DDR an AxiRam there."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"], sim: str = "verilator"):
        super().__init__()
        self.rtl = RtlMmio(lanes, n_max, sim, toplevel="gng_soc", ddr_bytes=DDR_BYTES)

    def read(self, offset: int) -> int:
        return self.rtl.read(offset)

    def write(self, offset: int, value: int) -> None:
        self.rtl.write(offset, value)

    def mem_write(self, address: int, data: bytes) -> None:
        self.rtl.mem_write(address, data)

    def mem_read(self, address: int, count: int) -> bytes:
        return self.rtl.mem_read(address, count)

    def wait(self) -> None:
        """The interrupt: the simulation runs until the irq line rises."""
        if not self.rtl.wait_irq(IRQ_WAIT_CYCLES):
            raise SimulatorError(f"no irq within {IRQ_WAIT_CYCLES} cycles")

    def close(self) -> None:
        self.rtl.close()

    def __enter__(self) -> "RtlSoc":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
