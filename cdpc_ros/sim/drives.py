# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated CiA 402 drives on a bus of their own (:class:`SimulatedDrives`), and their process.

One drive is a :class:`~.simulated_drive.SimulatedDrive` (a canopen LocalNode behind the real
protocol; its module tells what it implements). ``python -m cdpc_ros.sim.drives`` runs
drives alone in a process (benches, tests); with ``--plant`` the process becomes the simulated
crane (``cdpc_ros.sim.process``: the drives move the MuJoCo plant).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import logging
import os
import sys
import threading
import time

import canopen

from cdpc_ros.canopen_master.backends import attach, backend
from cdpc_ros.sim.drive import frame_time, SimulatedDrive
from cdpc_ros.canopen_master.config import DriveConfig
from cdpc_ros.model.params import CraneParams

log = logging.getLogger(__name__)


class SimulatedDrives:
    """Three (or more) simulated drives on one bus of their own, with a master-loss monitor.

    ``interface='virtual'`` (default) shares a python-can virtual channel with the master in this
    process; ``udp_multicast`` puts them in another process (``python -m
    cdpc_ros.sim.drives``).
    """

    #: How often the monitor thread looks at the master's heartbeat age (s).
    MONITOR_PERIOD = 0.005

    def __init__(self, channel: str, node_ids: Sequence[int],
                 positions: Sequence[int] | None = None, max_velocity: float = 1e9,
                 max_acceleration: float = 1e12, interface: str = 'virtual',
                 eds: str | None = None,
                 on_event: Callable[[float, int, str], None] | None = None):
        self.network = canopen.Network(backend(interface).open(channel, 1_000_000))
        self.network.NOTIFIER_CYCLE = 0.05   # closing waits at most this for the receive thread
        self.network.connect()
        attach(self.network)
        positions = positions or [0] * len(node_ids)
        self.drives = {nid: SimulatedDrive(self.network, nid, pos, max_velocity, max_acceleration,
                                           eds, on_event)
                       for nid, pos in zip(node_ids, positions)}
        self._stop = threading.Event()
        self._monitor = threading.Thread(target=self._watch, name='sim-drives-monitor',
                                         daemon=True)
        self._monitor.start()

    @classmethod
    def for_crane(cls, crane: CraneParams, configs: Sequence[DriveConfig], channel: str,
                  initial_angles: Sequence[float] | None = None,
                  home: Sequence[float] = (0.0, 1.4, 2.4), interface: str = 'virtual',
                  eds: str | None = None,
                  on_event: Callable[[float, int, str], None] | None = None) -> SimulatedDrives:
        """Drives for a crane: positions of its pose at power-on, its winch limits in counts.

        Parameters
        ----------
        crane : CraneParams
        configs : list of DriveConfig
            Units of each drive (node id, counts, gear, sign, offset).
        initial_angles : array_like, shape (3,), optional
            Winch angles at power-on (rad); default the IK of ``home``.
        home : (float, float, float)
            Payload x, y and platform height (m) of the pose at power-on.
        """
        import numpy as np

        from cdpc_ros.model.kinematics import inverse_kinematics

        if initial_angles is None or len(initial_angles) != len(configs):
            ex, ey, py = home
            initial_angles = inverse_kinematics(crane, (ex, ey), 0.0, py).motor_angles
        scale = min(abs(cfg.counts_per_rad) for cfg in configs)
        return cls(channel, [cfg.node_id for cfg in configs],
                   [cfg.to_counts(q) for cfg, q in zip(configs, np.asarray(initial_angles))],
                   max_velocity=scale * crane.winch_max_velocity * 1.05,
                   max_acceleration=scale * crane.winch_max_acceleration,
                   interface=interface, eds=eds, on_event=on_event)

    def _watch(self):
        while not self._stop.wait(self.MONITOR_PERIOD):
            now = time.monotonic()
            for d in list(self.drives.values()):
                try:
                    d.watch_master(now)
                except Exception as err:  # noqa: B902 - the monitor must go on
                    log.warning('drive %d: master monitor: %s', d.id, err)

    def boot(self) -> None:
        """Power every drive on (boot-up messages)."""
        for d in self.drives.values():
            d.boot()

    def __getitem__(self, node_id):
        return self.drives[node_id]

    def close(self) -> None:
        """Stop the monitor and the heartbeats, and disconnect."""
        self._stop.set()
        self._monitor.join(timeout=1.0)
        for d in self.drives.values():
            d.node.nmt.stop_heartbeat()
        self.network.disconnect()


def main(argv: Sequence[str] | None = None) -> None:
    """Run simulated drives in their own process until SIGINT or SIGTERM (benches, tests).

    ``python -m cdpc_ros.sim.drives --interface udp_multicast --ids 1 2 3 --counts 0 0 0``.
    Prints ``ready`` once they are on the bus, and with ``--events`` one line per state change
    or fault: ``event <time.monotonic()> <node id> <what>``. With ``--plant`` the drives move
    the MuJoCo plant of the crane (cdpc_ros.sim.process has its options).
    """
    import argparse
    import signal

    argv = sys.argv[1:] if argv is None else argv
    if '--plant' in argv:               # this process becomes the crane (cdpc_ros.sim.process)
        os.execv(sys.executable, [sys.executable, '-m', 'cdpc_ros.sim.process', *argv])
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel', default='239.74.163.2')
    p.add_argument('--ids', type=int, nargs='+', default=[1, 2, 3])
    p.add_argument('--counts', type=int, nargs='+', default=None, help='initial positions')
    p.add_argument('--max-velocity', type=float, default=1e9, help='counts/s')
    p.add_argument('--max-acceleration', type=float, default=1e12, help='counts/s^2')
    p.add_argument('--eds', default=None, help='EDS of the drives (default: the shipped one)')
    p.add_argument('--events', action='store_true', help='print state changes and faults')
    args = p.parse_args(argv)
    lock = threading.Lock()

    def event(t, nid, what):
        with lock:
            print(f'event {t:.6f} {nid} {what}', flush=True)

    drives = SimulatedDrives(args.channel, args.ids, args.counts, args.max_velocity,
                             args.max_acceleration, interface=args.interface, eds=args.eds,
                             on_event=event if args.events else None)
    drives.boot()
    print('ready', flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    stop.wait()
    drives.close()


if __name__ == '__main__':
    main()


__all__ = ['frame_time', 'SimulatedDrive', 'SimulatedDrives']
