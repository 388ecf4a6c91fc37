# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated crane: a MuJoCo plant behind the simulated drives."""
