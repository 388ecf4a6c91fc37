# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""make bench: every benchmark in one run (``--quick`` for a short pass)."""

import sys

from bench import bridge_bench, model_bench, plant_bench, ros_bench


def main():
    """Run the model, DDS, bridge and plant benchmarks in turn."""
    args = sys.argv[1:]
    model_bench.main(args)
    ros_bench.main(args)
    bridge_bench.main(args)
    plant_bench.main(args)


if __name__ == '__main__':
    main()
