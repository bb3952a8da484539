"""cocotb module run inside the simulator by RtlMmio: serves MMIO requests from a UNIX socket by real
AXI4-Lite transactions on gng_accel (cocotbext-axi's AxiLiteMaster, no stalls: the benches cover those).
The simulation is paused while it waits for the next request.

Wire format (little endian): request = op u8 (0 read, 1 write, 2 quit), offset u32, value u32;
a read is answered with its u32 value, quit with u32 0; writes are not answered (the stream keeps order).
"""
from __future__ import annotations

import os
import socket
import struct

import cocotb

from discmahn_sim.axil import AxilPort

REQUEST = struct.Struct("<BII")
REPLY = struct.Struct("<I")
OP_READ, OP_WRITE, OP_QUIT = 0, 1, 2


@cocotb.test()
async def serve_mmio(dut) -> None:
    """Reset the accelerator, then answer requests until the client quits or disconnects."""
    bus = AxilPort(dut)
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
            else:
                stream.write(REPLY.pack(0))
                stream.flush()
                return
    finally:
        stream.close()
        sock.close()
