# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node: goals, parameters, the control loop, its topics and markers."""
