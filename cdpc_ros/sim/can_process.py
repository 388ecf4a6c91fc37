# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's CAN process with simulated drives in it: the mock CAN backend.

``python -m cdpc_ros.sim.can_process --ipc-fd N`` is what the motor bridge node runs at
configure when ``simulate_drives`` is true: the CAN process of cdpc_ros.bridge_core.can_process,
which boots three simulated CiA 402 drives (cdpc_ros.sim.drives) on a python-can ``virtual``
channel of its own process before it looks for them, then drives them over that bus exactly as
it drives hardware.
"""

import sys

from cdpc_ros.bridge_core.can_process import main as can_process_main
from cdpc_ros.sim.drives import SimulatedDrives


def simulated_drives(configs, simulation):
    """Boot simulated drives for ``configs`` from a configure's ``simulation`` settings."""
    return SimulatedDrives.for_crane(simulation['crane'], configs, simulation['channel'],
                                     simulation['initial_angles'], simulation['home'])


def main(argv=None):
    """Run the CAN process with simulated drives."""
    return can_process_main(argv, simulator=simulated_drives)


if __name__ == '__main__':
    sys.exit(main())
