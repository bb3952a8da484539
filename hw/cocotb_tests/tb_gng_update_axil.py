"""cocotb bench for gng_update_axil, the update engine as a peripheral: the same epochs as tb_gng_update
(cocotbext-axi stream source and sink with random pauses, every output word and the working cycles
compared with discmahn_models.update), but clear, irq acknowledge, MAX_AGE and CYCLES go through the
AXI4-Lite register file with cocotbext-axi's AxiLiteMaster, every channel stalled at random
(discmahn_sim.axil); the irq line is checked against CTRL's pending bit and the enable; INFO and
MAX_AGE read back."""
from __future__ import annotations

import os

import cocotb
from cocotb.triggers import FallingEdge
from discmahn_sim.axil import AxilPort
from tb_gng_update import DEG, N_MAX, Harness, _pairs, _start, random_epochs_on, reset_mid_epoch_on

from discmahn_models.spec import SPEC

N_PAIRS = int(os.environ.get("GNG_TB_PAIRS", "300"))
CTRL, MAX_AGE, CYCLES, INFO = (SPEC[f"UPD_REG_{k}"] for k in ("CTRL", "MAX_AGE", "CYCLES", "INFO"))
CLEAR = 1 << SPEC["UPD_CTRL_CLEAR_BIT"]
IRQ = 1 << SPEC["UPD_CTRL_IRQ_BIT"]
BUSY = 1 << SPEC["UPD_CTRL_BUSY_BIT"]
IRQ_EN = 1 << SPEC["UPD_CTRL_IRQ_EN_BIT"]


class AxilHarness(Harness):
    """Harness whose control goes through the AXI4-Lite registers (a quarter of the cycles stalled)."""

    irq_enabled = True

    def _control_init(self) -> None:
        self.port = AxilPort(self.dut, seed=31, pause_share=0.25)  # starts the clock, holds reset

    async def reset(self) -> None:
        """Reset clears the irq enable too: written again, as a driver would after a reset."""
        await super().reset()
        await self.port.write(CTRL, self._ctrl(0))

    def _ctrl(self, bits: int) -> int:
        return bits | (IRQ_EN if self.irq_enabled else 0)

    async def set_max_age(self, value: int) -> None:
        await self.port.write(MAX_AGE, value)
        assert await self.port.read(MAX_AGE) == value

    async def pulse_clear(self) -> None:
        await self.port.write(CTRL, self._ctrl(CLEAR))

    async def busy(self) -> bool:
        return bool(await self.port.read(CTRL) & BUSY)

    async def cycles(self) -> int:
        return await self.port.read(CYCLES)

    async def irq(self) -> bool:
        ctrl = await self.port.read(CTRL)
        pending = bool(ctrl & IRQ)
        assert bool(ctrl & IRQ_EN) == self.irq_enabled, f"CTRL {ctrl:#x}"
        assert int(self.dut.irq.value) == int(pending and self.irq_enabled), \
            f"irq line {int(self.dut.irq.value)}, pending {pending}, enabled {self.irq_enabled}"
        return pending

    async def ack_irq(self) -> None:
        await self.port.write(CTRL, self._ctrl(IRQ))


@cocotb.test()
async def random_epochs_through_registers(dut) -> None:
    await random_epochs_on(await _start(dut, 41, harness=AxilHarness), N_PAIRS)


@cocotb.test()
async def reset_mid_epoch_through_registers(dut) -> None:
    await reset_mid_epoch_on(await _start(dut, 42, harness=AxilHarness))


@cocotb.test()
async def info_and_irq_enable(dut) -> None:
    h = await _start(dut, 43, harness=AxilHarness)
    assert await h.port.read(INFO) == (N_MAX << SPEC["INFO_NMAX_LSB"]) | DEG
    # irq disabled: the epoch completes, CTRL shows it pending, the line stays low; acknowledged
    h.irq_enabled = False
    await h.port.write(CTRL, h._ctrl(0))
    await h.epoch(_pairs(h.rng, min(10, N_MAX), 30), 5)
    # enabled again: the line follows the pending bit
    h.irq_enabled = True
    await h.port.write(CTRL, h._ctrl(0))
    await h.epoch(_pairs(h.rng, min(10, N_MAX), 30), 5)
    await FallingEdge(dut.clk)
    assert not int(dut.irq.value)


@cocotb.test()
@cocotb.parametrize(first=["aw", "w"], gap=[1, 3])
async def split_write_is_not_lost(dut, first: str, gap: int) -> None:
    """gng_accel's regression on this top's slave (gng_axil_regs): AW accepted `gap` cycles before W (and
    W before AW) still writes, with one BRESP."""
    h = await _start(dut, 44, harness=AxilHarness)
    value = 0x5A5A0000 | gap << 4 | (first == "aw")
    await h.port.split_write(MAX_AGE, value, first, gap)
    assert await h.port.read(MAX_AGE) == value & ((1 << SPEC["AGE_BITS"]) - 1)
