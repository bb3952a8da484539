"""Harness exceptions; a SimulatorError is a DriverError, so callers of the driver catch it the same way."""
from discmahn_driver.errors import DriverError


class SimulatorError(DriverError):
    """A simulator that is missing, too old, fails to build, or dies while serving MMIO."""
