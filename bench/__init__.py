# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Benchmarks, run on demand (make bench), printing ratios against a baseline of the same run."""
