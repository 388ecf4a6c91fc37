# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated drives in another process over udp_multicast, driven by the master as hardware."""

import signal
import subprocess
import sys
import time

from cdpc_ros.drives import cia402 as c
from cdpc_ros.drives.master import DriveConfig, WinchDrives

GROUP = '239.74.163.2'


def test_master_configures_and_enables_drives_of_another_process():
    proc = subprocess.Popen([sys.executable, '-m', 'cdpc_ros.drives.simulated', '--interface',
                             'udp_multicast', '--channel', GROUP, '--ids', '4', '5', '6',
                             '--counts', '100', '200', '300'], stdout=subprocess.PIPE, text=True)
    master = WinchDrives([DriveConfig(i, 4096, 10.0, 1, 0, 1.0) for i in (4, 5, 6)],
                         interface='udp_multicast', channel=GROUP, boot_timeout=3.0)
    try:
        assert proc.stdout.readline().strip() == 'ready'
        master.open()
        master.wait_for_drives()       # they booted before: an NMT reset brings the boot-ups
        master.configure()
        assert {nid: st.position for nid, st in master.snapshot().items()} == \
            {4: 100, 5: 200, 6: 300}
        master.start()
        hold = {nid: st.position for nid, st in master.snapshot().items()}
        for cw in (c.CW_SHUTDOWN, c.CW_SWITCH_ON, c.CW_ENABLE_OPERATION):
            for _ in range(5):
                master.send_cycle({nid: cw for nid in hold}, hold)
                time.sleep(0.01)
        assert all(st.cia402_state == c.OPERATION_ENABLED for st in master.snapshot().values())
        moved = {nid: p + 50 for nid, p in hold.items()}
        for _ in range(10):
            master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in moved}, moved)
            time.sleep(0.01)
        assert {nid: st.position for nid, st in master.snapshot().items()} == moved
        assert all(master.heartbeat_age(nid) < 0.2 for nid in moved)
        assert master.check() == {}
    finally:
        master.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
