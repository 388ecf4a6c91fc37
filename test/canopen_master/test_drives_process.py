# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated drives in another process over udp_multicast, as hardware, and the master.

The drives' own events (their monotonic clock, the same clock as this process's) tell what they
did. The motor bridge's processes killed and hung: test/motor_bridge/test_bridge_processes.py.
"""

import time

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.config import MasterConfig
from cdpc_ros.canopen_master.master import DriveConfig, WinchDrives
from helpers.drives_process import DrivesProcess, udp_channel

CONSUMER = 0.15     # s: the default master.consumer_time, 3 x master.heartbeat_period


def test_master_configures_and_enables_drives_of_another_process():
    channel = udp_channel()
    drives = DrivesProcess(channel, ids=(4, 5, 6), counts=(100, 200, 300))
    master = WinchDrives([DriveConfig(i, 4096, 10.0, 1, 0, 1.0) for i in (4, 5, 6)],
                         MasterConfig(interface='udp_multicast', channel=channel,
                                      boot_timeout=3.0))
    try:
        master.open()
        master.wait_for_drives()       # they booted before: an NMT reset brings the boot-ups
        master.configure()
        assert master.positions() == {4: 100, 5: 200, 6: 300}
        held = master.enable()
        assert all(st.cia402_state == c.OPERATION_ENABLED for st in master.snapshot().values())
        moved = {nid: p + 50 for nid, p in held.items()}
        for _ in range(10):
            master.heartbeat()
            master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in moved}, moved)
            time.sleep(0.01)
        assert master.positions() == moved
        assert all(master.heartbeat_age(nid) < 0.2 for nid in moved)
        assert master.check(enabled=True) == {}
        assert master.goodbye() == []
        assert drives.wait(lambda: all(drives.state_of(n) == c.SWITCH_ON_DISABLED
                                       for n in (4, 5, 6)), 2.0)
        time.sleep(2 * CONSUMER)        # a planned goodbye is not a lost master
        assert not [e for e in drives.events if e[2] == 'MASTER HEARTBEAT LOST']
    finally:
        master.close()
        assert drives.stop() == 0
