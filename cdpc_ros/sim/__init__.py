# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated crane: CiA 402 drives and the MuJoCo plant; production code never imports it."""
