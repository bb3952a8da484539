"""Simulation harness of the GNG accelerator: RTL builds (cocotb runner, Icarus and Verilator), the
cocotbext-axi bus models the benches and the MMIO server drive, the register-level model behind the MMIO
interface, and the `rtl` MMIO backend. None of it runs on the ARM: the driver (`discmahn_driver`) does."""
