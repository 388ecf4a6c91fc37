# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Kinetostatics of the planar cable-driven parallel crane (numpy and scipy only).

Lessanibahri, Cardou, Caro, "Kinetostatic Analysis of a Simple Cable-Driven Parallel Crane",
IDETC 2018. Units are SI, angles in radians; conventions are in docs/model.md.
"""

from .params import CraneParams, GRAVITY, load_yaml  # noqa: F401
