# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Winch drives over CAN: CiA 402 protocol, master, backends by name, simulated drives."""

from .backends import backend, REGISTRY  # noqa: F401
from .errors import (BusUnavailable, DriveConfigError, DriveError, DriveFault,  # noqa: F401
                     DriveNotResponding)
