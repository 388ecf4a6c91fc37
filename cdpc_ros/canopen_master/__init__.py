# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The CANopen master of the winch drives: NMT, SDO, PDO, SYNC, heartbeats, CiA 402."""
