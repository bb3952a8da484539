"""Test markers by room, so `make test-fast` can run the camera software alone.

`sim`: the RTL benches under Icarus and Verilator (hw/cocotb_tests). `network`: real camera
processes over Zenoh (tests/test_network*.py). `slow`: single tests that take tens of seconds
(marked where they are defined). `make test` runs them all, on two workers; `make test-fast` none of them.
"""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent


# Tests that run gng_soc behind the driver share its builds (build/gng_soc_<sim>_L<L>_N<N>, one per
# configuration), and network tests start camera processes on free ports: under `pytest -n 2
# --dist loadgroup` (make test) each of these groups runs on one worker, in order, while the other
# worker takes the rest (the other RTL benches build configurations no other test builds).
SOC_BUILDERS = {"test_accel.py", "test_accel_bench.py", "test_driver.py"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        rel = Path(item.fspath).resolve().relative_to(ROOT)
        if rel.name in SOC_BUILDERS:
            item.add_marker(pytest.mark.xdist_group("gng_soc"))
        if rel.parts[:2] == ("hw", "cocotb_tests"):
            item.add_marker(pytest.mark.sim)
        elif rel.name.startswith("test_network"):
            item.add_marker(pytest.mark.network)
            item.add_marker(pytest.mark.xdist_group("network"))
