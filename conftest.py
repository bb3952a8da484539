"""Test markers by room, so `make test-fast` can run the camera software alone.

`sim`: the RTL benches under Icarus and Verilator (hw/cocotb_tests). `network`: real camera
processes over Zenoh (tests/test_network*.py). `slow`: single tests that take tens of seconds
(marked where they are defined). `make test` runs them all; `make test-fast` none of them.
"""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        rel = Path(item.fspath).resolve().relative_to(ROOT)
        if rel.parts[:2] == ("hw", "cocotb_tests"):
            item.add_marker(pytest.mark.sim)
        elif rel.name.startswith("test_network"):
            item.add_marker(pytest.mark.network)
