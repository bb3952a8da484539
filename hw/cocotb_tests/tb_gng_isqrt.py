"""cocotb bench for gng_isqrt: floor(sqrt(v)) for random and boundary values and for squares and their
neighbours of every root width, in exactly ceil(OUT_BITS / PER_CYCLE) cycles from start to done."""
from __future__ import annotations

import math
import os
import random

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge

IN_BITS = int(os.environ["GNG_IN_BITS"])
PER_CYCLE = int(os.environ["GNG_PER_CYCLE"])
STEPS = math.ceil((IN_BITS + 1) // 2 / PER_CYCLE)


@cocotb.test()
async def roots_and_latency(dut) -> None:
    Clock(dut.clk, 10, unit="ns").start()
    dut.rst.value = 1
    dut.start.value = 0
    await ClockCycles(dut.clk, 2)
    await FallingEdge(dut.clk)
    dut.rst.value = 0
    top = (1 << IN_BITS) - 1
    rng = random.Random(5)
    values = [v for v in (0, 1, 2, 3, 4, top, top - 1, math.isqrt(top) ** 2, math.isqrt(top) ** 2 - 1) if v <= top]
    values += [rng.randrange(0, top + 1) >> rng.randrange(0, IN_BITS) for _ in range(2000)]
    # squares and their neighbours, roots of every width: where a digit's trial is met exactly or just not
    for width in range(1, (IN_BITS + 1) // 2 + 1):
        k = rng.randrange(1 << (width - 1), 1 << width)
        values += [v for v in (k * k - 1, k * k, k * k + 1, (k + 1) ** 2 - 1) if 0 <= v <= top]
    for value in values:
        dut.value.value = value
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        for cycle in range(1, STEPS + 2):
            await FallingEdge(dut.clk)
            if int(dut.done.value):
                break
        assert cycle == STEPS, f"sqrt({value}) took {cycle} cycles, expected {STEPS}"
        assert int(dut.root.value) == math.isqrt(value), f"sqrt({value}) = {int(dut.root.value)}"
