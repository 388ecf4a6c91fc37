# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Calibration without ROS: the crane as built, from still poses an instrument saw."""
