# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Timing without ROS: fixed-rate loops, idle-time jobs, clocks that place stamps."""
