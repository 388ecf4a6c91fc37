# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the nodes share on ROS: parameters, diagnostics, estop, QoS, messages, spinning."""
