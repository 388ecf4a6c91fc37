# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A DriveBridge without ROS over simulated drives on a virtual bus, its SYNC loop in a thread."""

import itertools
import threading
import time

import numpy as np

from cdpc_ros.bridge_core.core import DriveBridge
from cdpc_ros.motor_bridge import parameters as bp
from cdpc_ros.paths import default_crane
from cdpc_ros.sim.drives import SimulatedDrives

_channels = itertools.count()


def wait(predicate, timeout=2.0):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.002)
    return predicate()


class Rig:
    """A DriveBridge, its SYNC loop in a thread, and what it reported."""

    def __init__(self, interface='virtual', tpdo_timeout_cycles=3):
        self.crane = default_crane()
        self.channel = channel = f'drive_bridge_test_{next(_channels)}'
        values = {name: default for name, default, *_ in bp.PARAMETERS}
        values.update({'can.interface': interface, 'can.channel': channel,
                       'heartbeat_timeout': 0.5, 'master.consumer_time': 0.5,
                       'tpdo_timeout_cycles': tpdo_timeout_cycles})
        self.configs, master, limits = bp.validate(values, self.crane)
        self.logs, self.states, self.published = [], 0, []
        self.core = DriveBridge(lambda level, text, every: self.logs.append((level, text)),
                                self._state, lambda *a: self.published.append(a))
        self.core.open(self.configs, master, limits)
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._run, daemon=True)
        self._loop.start()
        self.core.configure(lambda configs: SimulatedDrives.for_crane(
            self.crane, configs, channel, [], (0.0, 1.4, 2.4)))

    def _state(self):
        self.states += 1

    def _run(self):
        while not self._stop.wait(0.005):
            self.core.cycle()

    def angles(self):
        """Winch angles the simulated drives are at (rad)."""
        sim = self.core.sim
        return np.array([cfg.to_rad(sim[cfg.node_id].position) for cfg in self.configs])

    def stream(self, q_of_k, n):
        for k in range(n):
            self.core.on_command(time.monotonic(), q_of_k(k), None, 0, None)
            time.sleep(0.005)

    def close(self):
        self.core.goodbye()
        self._stop.set()
        self._loop.join(timeout=2.0)
        self.core.close()
