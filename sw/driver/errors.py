"""Driver exceptions: plain Python types, so the driver depends on nothing in `discmahn`."""


class DriverError(Exception):
    """Base class of every failure the driver reports in one line."""


class DriverInputError(DriverError, ValueError):
    """A command argument out of the range the accelerator can represent; raised before any write."""


class DeviceError(DriverError):
    """The accelerator answered in a way the driver cannot use (for example fewer than two nodes)."""
