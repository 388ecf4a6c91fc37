# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Either side of the motor bridge killed (SIGKILL) or hung (SIGSTOP) while its drives are enabled.

The installed motor bridge runs as ``ros2 run`` starts it, its CAN process beside it, and drives
simulated in another process over udp_multicast, as hardware on a bus: their own events (their
monotonic clock, the same clock as this process's) tell when each left OPERATION ENABLED.

- the node's process killed: its CAN process sees the pipe close and quick-stops the drives at
  once (within master.consumer_time), then says goodbye and ends;
- the node hung: the CAN process hears nothing for node_timeout and does the same;
- the CAN process killed or hung: the drives stop by their own heartbeat consumers (0x1016:01,
  0x6007) and the node reports the CAN process dead on cdpc/bridge_state and /diagnostics within
  a second; nothing moves again until the bridge is cleaned up and configured.
"""

import itertools
import os
import signal
import time

from cdpc_interfaces.msg import BridgeState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import pytest
import rclpy
from std_srvs.srv import Trigger

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.client.calls import call, spin_until
from cdpc_ros.client.launching import child_pids, NodeProcess
from cdpc_ros.ros.qos import LATCHED_QOS
from helpers.drives_process import DrivesProcess, udp_channel
from helpers.ros_fixtures import CONFIG

CONSUMER = 0.15     # s: the default master.consumer_time, 3 x master.heartbeat_period
NODE_TIMEOUT = 0.5  # s: the default node_timeout


def alive(pid):
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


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
        self.states, self.diags = [], []
        self.client.create_subscription(BridgeState, f'{self.ns}/cdpc/bridge_state',
                                        self.states.append, LATCHED_QOS)
        self.client.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)

    def transition(self, tid):
        cli = self.client.create_client(ChangeState, f'{self.ns}/motor_bridge/change_state')
        res = call(self.client, cli, ChangeState.Request(transition=Transition(id=tid)), 30.0)
        assert res.success, self.node_proc.output()[-2000:]

    def trigger(self, name):
        cli = self.client.create_client(Trigger, f'{self.ns}/motor_bridge/{name}')
        return call(self.client, cli, Trigger.Request(), 20.0)

    def up(self):
        self.transition(Transition.TRANSITION_CONFIGURE)
        self.transition(Transition.TRANSITION_ACTIVATE)
        kids = child_pids(self.node_proc.proc.pid)
        assert len(kids) == 1, kids
        self.can_pid = kids[0]

    def until(self, predicate, timeout):
        return spin_until(self.client, predicate, timeout)

    def close(self):
        if self.client is None:
            return self.node_proc.proc.returncode
        self.client.destroy_node()
        self.client = None
        for pid in (self.node_proc.proc.pid, getattr(self, 'can_pid', None)):
            if pid is not None and alive(pid):
                os.kill(pid, signal.SIGCONT)
        return self.node_proc.stop()


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def _all_enabled(drives):
    return all(drives.state_of(n) == c.OPERATION_ENABLED for n in drives.ids)


def _up(ros, tmp_path):
    channel = udp_channel()
    drives = DrivesProcess(channel)
    bridge = BridgeProcess(channel, tmp_path)
    bridge.up()
    assert drives.wait(lambda: _all_enabled(drives), 5.0), _story(drives, bridge)
    time.sleep(0.3)
    return drives, bridge


def _story(drives, bridge):
    """What a failed wait shows: the drives' last events and the bridge's last output."""
    events = '\n'.join(f'{t:.3f} {n} {w}' for t, n, w in drives.events[-24:])
    return f'the drives:\n{events}\nthe bridge:\n{bridge.node_proc.output()[-3000:]}'


def _stopped_after(drives, bridge, t0):
    """Seconds from t0 until the last drive left OPERATION ENABLED (by the drives' events)."""
    assert drives.wait(lambda: all(drives.first(c.QUICK_STOP_ACTIVE, t0).values()), 3.0), \
        f't0 {t0:.3f}\n' + _story(drives, bridge)
    return max(drives.first(c.QUICK_STOP_ACTIVE, t0).values()) - t0


@pytest.mark.parametrize('how', ['SIGKILL', 'SIGSTOP'])
def test_the_can_process_stops_the_drives_when_the_node_dies_or_hangs(ros, tmp_path, how):
    drives, bridge = _up(ros, tmp_path)
    try:
        t0 = time.monotonic()
        os.kill(bridge.node_proc.proc.pid, getattr(signal, how))
        stop = _stopped_after(drives, bridge, t0)
        bound = CONSUMER if how == 'SIGKILL' else NODE_TIMEOUT + CONSUMER
        print(f'node {how}: the last drive left OPERATION ENABLED {stop * 1e3:.0f} ms after the '
              f'signal (bound {bound * 1e3:.0f} ms)')
        assert stop <= bound
        # the CAN process said goodbye (disabled, pre-operational, 0x1016 cleared: not a lost
        # master) and ended
        assert drives.wait(lambda: all(drives.first(c.SWITCH_ON_DISABLED, t0).values()), 3.0)
        assert drives.wait(lambda: not alive(bridge.can_pid), 5.0)
        time.sleep(2 * CONSUMER)
        assert not any(drives.first('MASTER HEARTBEAT LOST', t0).values()), drives.events
        if how == 'SIGSTOP':
            os.kill(bridge.node_proc.proc.pid, signal.SIGCONT)   # the node comes back ...
            assert bridge.until(lambda: bridge.states and 'CAN process ended'
                                in bridge.states[-1].reason, 5.0)
            res = bridge.trigger('recover')                       # ... and refuses to go on
            assert not res.success and 'CAN process ended' in res.message
            assert not any(drives.first(c.OPERATION_ENABLED, t0).values()), drives.events
    finally:
        bridge.close()
        drives.stop()


@pytest.mark.parametrize('how', ['SIGKILL', 'SIGSTOP'])
def test_the_drives_stop_by_themselves_when_the_can_process_dies_or_hangs(ros, tmp_path, how):
    drives, bridge = _up(ros, tmp_path)
    try:
        t0 = time.monotonic()
        os.kill(bridge.can_pid, getattr(signal, how))
        stop = _stopped_after(drives, bridge, t0)
        print(f'CAN process {how}: the last drive left OPERATION ENABLED {stop * 1e3:.0f} ms '
              f'after the signal (consumer time {CONSUMER * 1e3:.0f} ms)')
        # generous here (a loaded machine); bench/bridge_bench.py --master-loss measures it
        assert CONSUMER - 0.06 <= stop <= CONSUMER + 0.25
        assert all(drives.first('MASTER HEARTBEAT LOST', t0).values())

        def reported():
            return bool(bridge.states) and bridge.states[-1].state == BridgeState.STOPPED \
                and 'CAN process ended' in bridge.states[-1].reason

        assert bridge.until(reported, 5.0)
        told = time.monotonic() - t0
        print(f'CAN process {how}: reported on cdpc/bridge_state after {told * 1e3:.0f} ms')
        assert told < 1.0 + 0.5        # its silence is judged after 1 s; the way to this test
        assert bridge.until(lambda: any(
            s.level == DiagnosticStatus.ERROR and s.name.endswith('bridge')
            and 'CAN process ended' in s.message for d in bridge.diags[-2:] for s in d.status),
            3.0)
        assert not alive(bridge.can_pid)          # a hung one is killed: it cannot come back
        res = bridge.trigger('recover')
        assert not res.success and 'cleanup and configure' in res.message
        time.sleep(0.3)
        assert not any(drives.first(c.OPERATION_ENABLED, t0).values()), drives.events
        # cleanup and configure: a new CAN process, the drives enabled again
        bridge.transition(Transition.TRANSITION_DEACTIVATE)
        bridge.transition(Transition.TRANSITION_CLEANUP)
        bridge.up()
        assert drives.wait(lambda: _all_enabled(drives), 5.0), drives.events
        t1 = time.monotonic()
        assert bridge.close() == 0
        # the goodbye of a clean exit: quick stop, disable; not a lost master
        assert all(drives.first(c.SWITCH_ON_DISABLED, t1).values()), drives.events
        assert not any(drives.first('MASTER HEARTBEAT LOST', t1).values())
    finally:
        bridge.close()
        drives.stop()
