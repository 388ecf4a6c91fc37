# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motion planning without ROS: task-space plans, input shaping, the motion controller."""
