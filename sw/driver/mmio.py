"""MMIO objects, PYNQ style: `read(offset) -> int` and `write(offset, value)`. On the board that is PYNQ's
`MMIO`; in this repository the model and the simulated RTL (package `discmahn_sim`). `CountingMmio`
counts accesses for the benchmark."""
from __future__ import annotations

import time
from typing import Protocol


class Mmio(Protocol):
    def read(self, offset: int) -> int: ...

    def write(self, offset: int, value: int) -> None: ...


class CountingMmio:
    """Wraps another MMIO object; counts reads and writes and the seconds spent inside them, so that the
    driver's own software time (everything else) can be told apart from the device's."""

    def __init__(self, inner: Mmio):
        self.inner = inner
        self.reads = 0
        self.writes = 0
        self.inner_seconds = 0.0

    def reset_counts(self) -> None:
        self.reads = self.writes = 0
        self.inner_seconds = 0.0

    def read(self, offset: int) -> int:
        self.reads += 1
        t0 = time.perf_counter()
        value = self.inner.read(offset)
        self.inner_seconds += time.perf_counter() - t0
        return value

    def write(self, offset: int, value: int) -> None:
        self.writes += 1
        t0 = time.perf_counter()
        self.inner.write(offset, value)
        self.inner_seconds += time.perf_counter() - t0
