"""cocotb module run inside the simulator by RtlMmio: serves MMIO requests from a UNIX socket by real
AXI4-Lite transactions on the toplevel's s_axil port (gng_soc, gng_loop; cocotbext-axi's AxiLiteMaster,
no stalls: the benches cover those). With GNG_DDR_BYTES set (gng_soc) the toplevel's m_axi port gets
cocotbext-axi's AxiRam of that size as its DDR, which the client reads and writes (its DMA buffers), and
the client can wait for the irq line. The simulation is paused while it waits for the next request.

Wire format (little endian): request = op u8, offset u32, value u32. Ops: 0 read (answered with its u32
value), 1 write (not answered: the stream keeps order), 2 quit (answered with u32 0), 3 memory write
(offset = address, value = byte count, the bytes follow; not answered), 4 memory read (answered with
the bytes), 5 wait for irq (value = most cycles; answered with u32 1 when the line rose, 0 when not).
"""
from __future__ import annotations

import os
import socket
import struct

import cocotb
from cocotb.triggers import ClockCycles, First, RisingEdge
from cocotbext.axi import AxiBus, AxiRam

from discmahn_sim.axil import AxilPort

REQUEST = struct.Struct("<BII")
REPLY = struct.Struct("<I")
OP_READ, OP_WRITE, OP_QUIT, OP_MEM_WRITE, OP_MEM_READ, OP_WAIT_IRQ = 0, 1, 2, 3, 4, 5


@cocotb.test()
async def serve_mmio(dut) -> None:
    """Reset the accelerator, then answer requests until the client quits or disconnects."""
    bus = AxilPort(dut)
    ddr = None
    if os.environ.get("GNG_DDR_BYTES"):
        ddr = AxiRam(AxiBus.from_prefix(dut, "m_axi"), dut.clk, dut.rst, size=int(os.environ["GNG_DDR_BYTES"]))
    await bus.reset()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(os.environ["GNG_MMIO_SOCKET"])
    stream = sock.makefile("rwb")
    try:
        while True:
            header = stream.read(REQUEST.size)
            if len(header) < REQUEST.size:
                return
            op, offset, value = REQUEST.unpack(header)
            if op == OP_WRITE:
                await bus.write(offset, value)
            elif op == OP_READ:
                stream.write(REPLY.pack(await bus.read(offset)))
                stream.flush()
            elif op == OP_MEM_WRITE and ddr is not None:
                ddr.write(offset, stream.read(value))
            elif op == OP_MEM_READ and ddr is not None:
                stream.write(ddr.read(offset, value))
                stream.flush()
            elif op == OP_WAIT_IRQ:
                if dut.irq.value != 1:
                    await First(RisingEdge(dut.irq), ClockCycles(dut.clk, value))
                stream.write(REPLY.pack(int(dut.irq.value == 1)))
                stream.flush()
            else:
                stream.write(REPLY.pack(0))
                stream.flush()
                return
    finally:
        stream.close()
        sock.close()
