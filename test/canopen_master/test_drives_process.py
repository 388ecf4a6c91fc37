# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated drives in another process over udp_multicast, as hardware: the master, and the
installed motor bridge killed (SIGKILL) or hung (SIGSTOP) while its drives are enabled.

The drives' own events (their monotonic clock, the same clock as this process's) tell when each
left OPERATION ENABLED.
"""

import itertools
import os
import signal
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import pytest
import rclpy
from std_srvs.srv import Trigger

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.config import MasterConfig
from cdpc_ros.canopen_master.master import DriveConfig, WinchDrives
from cdpc_ros.client.calls import call
from cdpc_ros.client.launching import NodeProcess
from helpers.drives_process import DrivesProcess, udp_channel
from helpers.ros_fixtures import CONFIG

CONSUMER = 0.15     # s: the default master.consumer_time, 3 x master.heartbeat_period
PERIOD = 0.005      # s: SYNC at 200 Hz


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


class BridgeProcess:
    """The installed motor bridge on udp_multicast, configured and activated by this test."""

    _runs = itertools.count()

    def __init__(self, channel, log_dir):
        # a namespace of its own: a killed bridge's services linger in discovery for a while
        self.ns = f'/bridge_{os.getpid()}_{next(self._runs)}'
        self.node_proc = NodeProcess('motor_bridge_node', CONFIG, [
            '-r', f'__ns:={self.ns}', '-p', 'can.interface:=udp_multicast',
            '-p', f'can.channel:={channel}', '-p', 'boot_timeout:=5.0'], log_dir=str(log_dir))
        self.client = rclpy.create_node('bridge_process_test')

    def transition(self, tid):
        cli = self.client.create_client(ChangeState, f'{self.ns}/motor_bridge/change_state')
        res = call(self.client, cli, ChangeState.Request(transition=Transition(id=tid)), 20.0)
        assert res.success, self.node_proc.output()[-2000:]

    def trigger(self, name):
        cli = self.client.create_client(Trigger, f'{self.ns}/motor_bridge/{name}')
        return call(self.client, cli, Trigger.Request(), 20.0)

    def up(self):
        self.transition(Transition.TRANSITION_CONFIGURE)
        self.transition(Transition.TRANSITION_ACTIVATE)

    def signal(self, sig):
        os.kill(self.node_proc.proc.pid, sig)

    def close(self):
        self.client.destroy_node()
        if self.node_proc.alive():
            self.node_proc.proc.send_signal(signal.SIGCONT)
        return self.node_proc.stop()


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _all_enabled(drives):
    return all(drives.state_of(n) == c.OPERATION_ENABLED for n in drives.ids)


@pytest.mark.parametrize('how', ['SIGKILL', 'SIGSTOP'])
def test_the_drives_stop_by_themselves_when_the_bridge_dies_or_hangs(ros, tmp_path, how):
    channel = udp_channel()
    drives = DrivesProcess(channel)
    bridge = BridgeProcess(channel, tmp_path)
    try:
        bridge.up()
        assert drives.wait(lambda: _all_enabled(drives), 5.0), drives.events
        time.sleep(0.3)
        t0 = time.monotonic()
        bridge.signal(getattr(signal, how))
        assert drives.wait(lambda: all(drives.first(c.QUICK_STOP_ACTIVE, t0).values()), 2.0), \
            drives.events
        stop = max(drives.first(c.QUICK_STOP_ACTIVE, t0).values()) - t0
        print(f'{how}: the last drive left OPERATION ENABLED {stop * 1e3:.0f} ms after the '
              f'signal (consumer time {CONSUMER * 1e3:.0f} ms)')
        # generous here (a loaded machine); bench/bridge_bench.py --master-loss measures it
        assert CONSUMER - 0.06 <= stop <= CONSUMER + 0.25
        assert all(drives.first('MASTER HEARTBEAT LOST', t0).values())
        if how == 'SIGSTOP':
            bridge.signal(signal.SIGCONT)   # its heartbeat resumes: nothing is re-enabled ...
            time.sleep(0.5)
            assert not any(drives.first(c.OPERATION_ENABLED, t0).values()), drives.events
            res = bridge.trigger('recover')        # ... until its own recover
            assert res.success, res.message
            assert drives.wait(lambda: _all_enabled(drives), 3.0), drives.events
            t1 = time.monotonic()
            assert bridge.close() == 0
            # the goodbye of a clean exit: quick stop, disable; not a lost master
            assert all(drives.first(c.SWITCH_ON_DISABLED, t1).values()), drives.events
            assert not any(drives.first('MASTER HEARTBEAT LOST', t1).values())
    finally:
        bridge.close()
        assert drives.stop() == 0
