# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Exception tree of the drive layer (as python-can's CanError tree)."""


class DriveError(Exception):
    """Base of every drive-layer error."""


class BusUnavailable(DriveError):
    """The CAN bus cannot be opened (no SocketCAN in the kernel, no interface, bad channel)."""


class DriveNotResponding(DriveError):
    """A drive sent no boot-up or heartbeat, or did not answer an SDO request."""


class DriveConfigError(DriveError, ValueError):
    """A drive refused its configuration, or the configuration itself is wrong (a ValueError)."""


class DriveFault(DriveError):
    """A drive reported a fault (EMCY, FAULT state) or was lost (heartbeat) during operation."""
