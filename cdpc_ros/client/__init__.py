# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The client side: the CraneCommander API, the demo, recorder, bag analysis, plots, live view."""
