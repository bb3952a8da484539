"""The `rtl` MMIO backend: the same driver code against gng_soc in a simulator.

RtlMmio builds the RTL (cached), starts the simulator in a child process whose cocotb module
(discmahn_sim.rtl_server) connects back over a UNIX socket in a private temporary folder, and turns
every read/write into an AXI4-Lite transaction there. Loopback only: nothing leaves the machine.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from discmahn_sim import simulator
from discmahn_sim.errors import SimulatorError
from discmahn_sim.rtl_server import (OP_MEM_READ, OP_MEM_WRITE, OP_QUIT, OP_READ, OP_WAIT_IRQ, OP_WRITE, REPLY,
                                     REQUEST)
from discmahn_models.spec import SPEC

TOPLEVEL = "gng_soc"
WORD_MASK = SPEC["WORD_MASK"]


class RtlMmio:
    """MMIO object backed by a running simulation of `toplevel` (gng_soc by default; close() it, or use
    `with`). `ddr_bytes` gives the toplevel an AxiRam of that size on its m_axi port (gng_soc)."""

    def __init__(self, lanes: int, n_max: int = SPEC["N_MAX"], sim: str = "verilator",
                 start_timeout: float = 600.0, toplevel: str = TOPLEVEL, ddr_bytes: int = 0):
        self.params = {"LANES": lanes, "N_MAX": n_max}
        self.sim = sim
        self.toplevel = toplevel
        simulator.build(toplevel, sim, self.params)
        self._dir = Path(tempfile.mkdtemp(prefix="discmahn-rtl-"))
        path = str(self._dir / "mmio.sock")
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(path)
        listener.listen(1)
        self.log_path = simulator.build_dir(toplevel, sim, self.params) / "mmio_server.log"
        env = {**simulator.simulator_env(), "GNG_MMIO_SOCKET": path, "GNG_DDR_BYTES": str(ddr_bytes or "")}
        with open(self.log_path, "w") as log:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "discmahn_sim.rtl_mmio", sim, str(lanes), str(n_max), toplevel],
                env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            self._sock = self._accept(listener, start_timeout)
        finally:
            listener.close()
        self._stream = self._sock.makefile("rwb")

    def _accept(self, listener: socket.socket, timeout: float) -> socket.socket:
        deadline = time.monotonic() + timeout
        listener.settimeout(0.2)
        while time.monotonic() < deadline:
            try:
                conn, _ = listener.accept()
                conn.settimeout(None)
                return conn
            except socket.timeout:
                if self._proc.poll() is not None:
                    self._cleanup()
                    raise SimulatorError(f"the {self.sim} simulation exited early: see {self.log_path}")
        self.close()
        raise SimulatorError(f"the {self.sim} simulation did not connect within {timeout:.0f} s")

    def _request(self, op: int, offset: int, value: int = 0) -> None:
        try:
            self._stream.write(REQUEST.pack(op, offset, value & WORD_MASK))
        except OSError as exc:
            raise SimulatorError(f"the {self.sim} simulation went away: see {self.log_path}") from exc

    def _reply(self) -> int:
        try:
            self._stream.flush()
            data = self._stream.read(REPLY.size)
        except OSError as exc:
            raise SimulatorError(f"the {self.sim} simulation went away: see {self.log_path}") from exc
        if len(data) < REPLY.size:
            raise SimulatorError(f"the {self.sim} simulation went away: see {self.log_path}")
        return REPLY.unpack(data)[0]

    def read(self, offset: int) -> int:
        self._request(OP_READ, offset)
        return self._reply()

    def write(self, offset: int, value: int) -> None:
        self._request(OP_WRITE, offset, value)

    def mem_write(self, address: int, data: bytes) -> None:
        """Bytes into the simulated DDR (a top served with `ddr_bytes`)."""
        self._request(OP_MEM_WRITE, address, len(data))
        self._stream.write(data)

    def mem_read(self, address: int, count: int) -> bytes:
        """Bytes out of the simulated DDR."""
        self._request(OP_MEM_READ, address, count)
        try:
            self._stream.flush()
            data = self._stream.read(count)
        except OSError as exc:
            raise SimulatorError(f"the {self.sim} simulation went away: see {self.log_path}") from exc
        if len(data) < count:
            raise SimulatorError(f"the {self.sim} simulation went away: see {self.log_path}")
        return data

    def wait_irq(self, max_cycles: int) -> bool:
        """Run the simulation until the irq line rises; False if it did not within `max_cycles`."""
        self._request(OP_WAIT_IRQ, 0, max_cycles)
        return bool(self._reply())

    def close(self) -> None:
        """Ask the simulation to finish and wait for it (idempotent)."""
        if getattr(self, "_stream", None) is not None:
            try:
                self._request(OP_QUIT, 0)
                self._reply()
            except SimulatorError:
                pass
            self._stream.close()
            self._sock.close()
            self._stream = None
        self._cleanup()

    def _cleanup(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> "RtlMmio":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve(sim: str, lanes: int, n_max: int, toplevel: str) -> int:
    """Child-process entry: run the MMIO server module against the cached build."""
    params = {"LANES": lanes, "N_MAX": n_max}
    out = simulator.build_dir(toplevel, sim, params)
    simulator.run(toplevel, sim, params, "discmahn_sim.rtl_server", out,
                  extra_env={"GNG_MMIO_SOCKET": os.environ["GNG_MMIO_SOCKET"],
                             "GNG_DDR_BYTES": os.environ.get("GNG_DDR_BYTES", "")},
                  results_name="mmio_results.xml")
    return 0


if __name__ == "__main__":
    sys.exit(_serve(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]))
