# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge node: the lifecycle face of the drives on ROS."""
