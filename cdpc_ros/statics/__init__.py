# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The statics node: tension distribution, inclination and workspace services."""
