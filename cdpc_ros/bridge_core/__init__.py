# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's policy without ROS: the command follower and the drive core."""
