# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motor bridge on the mock CAN backend: the protocol frame by frame, commands, faults, safety."""

import gc
import itertools
import struct
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from cdpc_ros.conversions import joint_positions, joint_state, WINCH_NAMES
from cdpc_ros.drives import cia402 as c
from cdpc_ros.drives.simulated import SimulatedDrives
from cdpc_ros.drives.sniffer import Sniffer
from cdpc_ros.motor_bridge_node import MotorBridgeNode
from cdpc_ros.qos import CONTROL_QOS, ESTOP_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
_channels = itertools.count()


class Bridge:
    """A MotorBridgeNode in this process with simulated drives, spun by a thread."""

    def __init__(self, **overrides):
        # the bridge's heartbeat consumer (150 ms) sees the simulated drives' producer threads,
        # which share this process's GIL, and a full collection of the test process's heap holds
        # it for up to 75 ms: collect now and freeze what exists (as node_common.run does for a
        # node), so that a collection during the test scans only what the test creates
        gc.collect()
        gc.freeze()
        self.channel = f'bridge_test_{next(_channels)}'
        params = {'can.interface': 'virtual', 'can.channel': self.channel,
                  'simulate_drives': True}
        params.update(overrides)
        self.sniffer = Sniffer(self.channel)
        self.node = MotorBridgeNode(
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        self.client = rclpy.create_node(f'bridge_client_{self.channel}')
        self.states, self.diags = [], []
        self.client.create_subscription(JointState, 'cdpc/winch_states', self.states.append,
                                        CONTROL_QOS)
        self.client.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.pub_cmd = self.client.create_publisher(JointState, 'cdpc/motor_commands',
                                                    CONTROL_QOS)
        self.pub_estop = self.client.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        self.srv = {name: self.client.create_client(Trigger, f'motor_bridge/{name}')
                    for name in ('enable', 'halt', 'recover')}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def up(self):
        assert self.node.trigger_configure() == SUCCESS, self.node.reason
        assert self.node.trigger_activate() == SUCCESS, self.node.reason

    def angles(self):
        """Winch angles the drives report (rad)."""
        return np.array([cfg.to_rad(self.node.drives.snapshot()[cfg.node_id].position)
                         for cfg in self.node.configs])

    def command(self, q, qd=(0.0, 0.0, 0.0), stamp=None):
        """Publish a motor command, stamped now or at ``stamp`` (s, the commander's time)."""
        when = self.client.get_clock().now() if stamp is None else \
            rclpy.time.Time(nanoseconds=int(round(stamp * 1e9)))
        self.pub_cmd.publish(joint_state(when.to_msg(), WINCH_NAMES, q, qd))

    def call(self, name):
        client = self.srv[name]
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.005)
        return future.result()

    def wait(self, predicate, timeout=3.0):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            time.sleep(0.002)
        return predicate()

    def close(self):
        if self.node.drives is not None:
            self.node.trigger_shutdown()
        self.executor.shutdown()
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        self.client.destroy_node()
        self.sniffer.close()


@pytest.fixture(scope='module', autouse=True)
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def bridge():
    b = Bridge()
    yield b
    b.close()


def _sdo_downloads(frames, node_id):
    """(index, subindex, value) of every expedited SDO download request to a node."""
    out = []
    for _, m in frames:
        if m.arbitration_id == 0x600 + node_id and m.data[0] & 0xE0 == 0x20:
            n = (m.data[0] >> 2) & 0x3 if m.data[0] & 0x01 else 0
            index, sub = struct.unpack_from('<HB', m.data, 1)
            value = int.from_bytes(bytes(m.data[4:8 - n]), 'little')
            out.append((index, sub, value))
    return out


def test_configure_and_activate_frame_by_frame(bridge):
    bridge.up()
    time.sleep(0.1)
    frames = bridge.sniffer.frames
    ids = [cfg.node_id for cfg in bridge.node.configs]
    first = {}
    for k, (_, m) in enumerate(frames):
        first.setdefault(('boot', m.arbitration_id - 0x700),
                         k) if 0x701 <= m.arbitration_id <= 0x77F and m.data[0] == 0 else None
        if m.arbitration_id == 0x000:
            first.setdefault(('nmt', m.data[0], m.data[1]), k)
        if m.arbitration_id == 0x080:
            first.setdefault('sync', k)
    for nid in ids:
        assert ('boot', nid) in first                      # boot-up of every drive
        writes = _sdo_downloads(frames, nid)
        d = {(i, s): v for i, s, v in writes}
        assert d[(c.MODES_OF_OPERATION, 0)] == c.MODE_CSP
        assert d[(c.COMM_CYCLE_PERIOD, 0)] == 5000          # 200 Hz
        assert d[(c.PRODUCER_HEARTBEAT_TIME, 0)] == 50
        # the PDO mapping: index << 16 | subindex << 8 | bits
        assert d[(0x1600, 0)] == 2 and d[(0x1600, 1)] == 0x60400010 \
            and d[(0x1600, 2)] == 0x607A0020
        assert d[(0x1601, 0)] == 1 and d[(0x1601, 1)] == 0x60B10020
        assert d[(0x1A00, 0)] == 2 and d[(0x1A00, 1)] == 0x60410010 \
            and d[(0x1A00, 2)] == 0x60640020
        assert d[(0x1A01, 0)] == 2 and d[(0x1A01, 1)] == 0x606C0020 \
            and d[(0x1A01, 2)] == 0x60770010
        for comm in (0x1400, 0x1401, 0x1800, 0x1801):
            assert d[(comm, 2)] == 1                            # synchronous
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids[-1] & 0x80000000 == 0                 # enabled at the end
        for comm in (0x1402, 0x1403, 0x1802, 0x1803):
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids and cobids[-1] & 0x80000000            # unused PDOs disabled
        # the drive holds exactly what was written
        sim = bridge.node.sim[nid]
        assert sim.od_value(c.MODES_DISPLAY) == c.MODE_CSP
        assert sim.od_value(c.PRODUCER_HEARTBEAT_TIME) == 50
        # NMT start after configuration, SYNC only after start
        start = first.get(('nmt', 0x01, nid))
        assert start is not None and start < first['sync']
        last_sdo = max(k for k, (_, m) in enumerate(frames) if m.arbitration_id == 0x600 + nid)
        assert last_sdo < start
        # controlwords in RPDO1: shutdown, switch on, enable operation, in this order; the target
        # is the present position (no jump)
        rpdo = [(k, struct.unpack_from('<Hi', m.data)) for k, (_, m) in enumerate(frames)
                if m.arbitration_id == 0x200 + nid]
        cws = [cw for _, (cw, _) in rpdo]
        order = [cws.index(cw) for cw in (c.CW_SHUTDOWN, c.CW_SWITCH_ON, c.CW_ENABLE_OPERATION)]
        assert order == sorted(order)
        assert all(abs(t - rpdo[0][1][1]) <= 1 for _, (_, t) in rpdo[:order[-1] + 1])
        tpdo = [struct.unpack_from('<Hi', m.data) for _, m in frames
                if m.arbitration_id == 0x180 + nid]
        assert c.state_of(tpdo[-1][0]) == c.OPERATION_ENABLED
        assert abs(tpdo[-1][1] - rpdo[0][1][1]) <= 1
        # heartbeats at the configured period
        hb = [t for t, m in frames if m.arbitration_id == 0x700 + nid and m.data[0] == 0x05]
        assert len(hb) >= 2 and 0.03 < np.median(np.diff(hb)) < 0.07


def test_command_reaches_the_drives_after_the_next_sync(bridge):
    bridge.up()
    q0 = bridge.angles()
    cfg = bridge.node.configs
    target = q0 + np.array([0.05, -0.05, 0.02])
    n0 = len(bridge.sniffer.frames)
    bridge.command(target)
    for k in range(1, 30):   # keep commanding, as the kinematics node does at its rate
        time.sleep(0.005)
        bridge.command(target)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    frames = bridge.sniffer.frames[n0:]
    for drive in cfg:
        counts = drive.to_counts(target[drive.node_id - 1])
        k_rpdo = next(k for k, (_, m) in enumerate(frames)
                      if m.arbitration_id == 0x200 + drive.node_id
                      and struct.unpack_from('<Hi', m.data)[1] == counts)
        k_sync = next(k for k in range(k_rpdo, len(frames)) if frames[k][1].arbitration_id == 0x80)
        k_tpdo = next(k for k in range(k_sync, len(frames))
                      if frames[k][1].arbitration_id == 0x180 + drive.node_id)
        assert k_rpdo < k_sync < k_tpdo
    # the measured angles come back on cdpc/winch_states, stamped with their SYNC
    assert bridge.wait(lambda: bridge.states and np.allclose(
        joint_positions(bridge.states[-1], WINCH_NAMES), target, atol=2e-4), 2.0)
    msg = bridge.states[-1]
    assert len(msg.effort) == 3 and len(msg.velocity) == 3
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    assert abs(stamp - time.time()) < 0.5


def test_a_command_goes_out_on_arrival_and_applies_at_the_next_sync():
    """At a slow SYNC (5 Hz) the RPDO of a command is on the bus long before the next SYNC."""
    b = Bridge(control_rate=5.0, command_timeout=1.0)
    try:
        b.up()
        sim = b.node.sim[1]
        drive = b.node.configs[0]
        n_sync = len([1 for _, m in b.sniffer.frames if m.arbitration_id == 0x80])
        assert b.wait(lambda: len([1 for _, m in b.sniffer.frames
                                   if m.arbitration_id == 0x80]) > n_sync, 1.0)
        q = b.angles() + np.array([0.01, -0.01, 0.005])
        before = sim.position
        t_pub = time.monotonic()
        b.command(q)
        counts = drive.to_counts(q[0])

        def rpdo():
            return next(((t, k) for k, (t, m) in enumerate(b.sniffer.frames)
                         if m.arbitration_id == 0x201
                         and struct.unpack_from('<Hi', m.data)[1] == counts), None)
        assert b.wait(lambda: rpdo() is not None, 1.0)
        t_rpdo, k = rpdo()
        assert t_rpdo - t_pub < 0.1                  # a cycle is 0.2 s: sent on arrival
        syncs_between = [1 for t, m in b.sniffer.frames[:k]
                         if m.arbitration_id == 0x80 and t > t_pub]
        assert not syncs_between and sim.position == before   # not applied yet ...
        assert b.wait(lambda: sim.target == counts and sim.position != before, 1.0)  # ... at SYNC
    finally:
        b.close()


@pytest.mark.parametrize('kwargs, topic', [
    ({'namespace': '/crane_a'}, '/crane_a/cdpc/motor_commands'),
    ({'cli_args': ['--ros-args', '-r', 'cdpc/motor_commands:=/planner/winch_cmd']},
     '/planner/winch_cmd'),
])
def test_commands_follow_namespace_and_remap_through_the_hidden_helper_node(kwargs, topic):
    node = MotorBridgeNode(**kwargs, parameter_overrides=[
        Parameter('can.interface', value='virtual'), Parameter('simulate_drives', value=True)])
    try:
        assert node._command_node.get_name().startswith('_')   # hidden in ros2 node list
        graph = node._command_node   # no remap rules of its own: asks for the names as given
        deadline = time.monotonic() + 5.0
        subs = []
        while not subs and time.monotonic() < deadline:
            subs = graph.get_subscriptions_info_by_topic(topic)
            time.sleep(0.05)
        assert [info.node_name for info in subs] == ['_motor_bridge_commands']
        assert not graph.get_subscriptions_info_by_topic('/cdpc/motor_commands')
    finally:
        node.destroy_node()


def test_malformed_commands_are_ignored_and_the_stream_goes_on(bridge):
    bridge.up()
    q0 = bridge.angles()
    stamp = bridge.client.get_clock().now().to_msg()
    bad = [joint_state(stamp, ['a', 'b', 'c'], q0),                    # unknown joints
           joint_state(stamp, WINCH_NAMES, [float('nan'), 0.0, 0.0]),   # not finite
           JointState(name=list(WINCH_NAMES), position=[1.0])]          # too few positions
    for msg in bad * 5:
        bridge.pub_cmd.publish(msg)
    target = q0 + np.array([0.02, -0.02, 0.01])
    for _ in range(40):
        bridge.command(target)
        time.sleep(0.005)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    assert bridge.node.mode == 'run' and bridge.node._command_thread.is_alive()


def test_deactivate_then_activate_follows_commands_once_per_frame(bridge):
    bridge.up()
    assert bridge.node.trigger_deactivate() == SUCCESS
    time.sleep(0.1)
    # counted while no RPDO is on the way: every one of the second activation is compared
    sim = bridge.node.sim[1]
    n0 = len(bridge.sniffer.frames)
    rx0 = sim.rpdos
    assert bridge.node.trigger_activate() == SUCCESS, bridge.node.reason
    assert len(sim.node.rpdo[1].callbacks) == 1    # the second NMT start did not add another
    q0 = bridge.angles()
    target = q0 + np.array([0.01, 0.01, -0.01])
    for _ in range(30):
        bridge.command(target)
        time.sleep(0.005)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    assert bridge.node.trigger_deactivate() == SUCCESS
    time.sleep(0.1)
    on_bus = sum(1 for _, m in bridge.sniffer.frames[n0:] if m.arbitration_id == 0x201)
    assert sim.rpdos - rx0 == on_bus


FAULTS = [
    ('emcy', lambda sim: sim.inject_emcy(0x4310), 'EMCY 0x4310'),
    ('fault', lambda sim: sim.inject_fault(0x2310), 'EMCY 0x2310'),
    ('error frame', lambda sim: sim.inject_bus_error(), 'CAN error frame'),
    ('heartbeat', lambda sim: sim.inject_heartbeat_loss(), 'heartbeat lost'),
]


@pytest.mark.parametrize('name, inject, words', FAULTS, ids=[f[0] for f in FAULTS])
def test_fault_quick_stops_every_drive_and_latches(bridge, name, inject, words):
    bridge.up()
    period = bridge.node.get_parameter('heartbeat_period').value
    timeout = bridge.node.get_parameter('heartbeat_timeout').value
    sim = bridge.node.sim
    t0 = time.monotonic()
    inject(sim[2])
    assert bridge.wait(lambda: bridge.node.mode == 'quick_stop', 2.0)
    assert words in bridge.node.reason and 'drive 2' in bridge.node.reason
    # every drive (the silent one cannot answer) leaves OPERATION ENABLED
    others = [1, 3] if name == 'heartbeat' else [1, 2, 3]
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in others), 1.0)
    stop = max(sim[n].quick_stop_time(t0) for n in others) - t0
    # bound: one heartbeat period after the fault is visible (heartbeat: after the consumer time)
    bound = period + (timeout if name == 'heartbeat' else 0.0)
    print(f'{name}: quick stop on all drives {stop * 1e3:.1f} ms after injection '
          f'(bound {bound * 1e3:.0f} ms)')
    assert stop <= bound
    # diagnostics: ERROR naming the drive and the cause

    def reported():
        return any(s.level == DiagnosticStatus.ERROR and 'drive 2' in s.name
                   and words in s.message for d in bridge.diags[-3:] for s in d.status)

    assert bridge.wait(reported, 2.0)
    # no motion command accepted until recover
    held = bridge.angles()
    bridge.command(held + 0.01)
    time.sleep(0.1)
    assert bridge.node.mode == 'quick_stop'
    assert np.allclose(bridge.angles(), held, atol=1e-3)
    assert not bridge.call('enable').success
    if name == 'heartbeat':
        res = bridge.call('recover')
        assert not res.success and 'heartbeat' in res.message
        sim[2].reconnect()
        assert bridge.wait(lambda: bridge.node.drives.heartbeat_age(2) < 0.5 * timeout, 2.0)
    res = bridge.call('recover')
    assert res.success, res.message
    assert bridge.node.mode == 'run'
    snap = bridge.node.drives.snapshot()
    assert all(st.cia402_state == c.OPERATION_ENABLED for st in snap.values())
    # re-enabled at the present position: a command next to it is followed
    q = bridge.angles()
    for _ in range(20):
        bridge.command(q + 0.01)
        time.sleep(0.005)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), q + 0.01, atol=2e-4), 1.0)


def test_estop_quick_stops_all_drives(bridge):
    bridge.up()
    t0 = time.monotonic()
    bridge.pub_estop.publish(Bool(data=True))
    sim = bridge.node.sim
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    assert 'emergency stop' in bridge.node.reason
    assert not bridge.call('recover').success        # estop still active
    bridge.pub_estop.publish(Bool(data=False))
    assert bridge.wait(lambda: not bridge.node.estop, 2.0)
    assert bridge.call('recover').success


def test_watchdog_holds_position(bridge):
    bridge.up()
    q = bridge.angles()
    for k in range(40):                  # a moving command stream ...
        bridge.command(q + 0.002 * k)
        t_last = time.monotonic()
        time.sleep(0.005)
    # ... that stops: the watchdog holds, not before command_timeout (less the publish call)
    assert bridge.wait(lambda: bridge.node.watchdog, 2.0), (bridge.node.mode, bridge.node.reason)
    assert time.monotonic() - t_last > bridge.node.get_parameter('command_timeout').value - 2e-3
    time.sleep(0.05)                     # the drives settle on the last target
    held = bridge.angles()
    time.sleep(0.1)
    assert np.allclose(bridge.angles(), held, atol=1e-9), bridge.angles() - held
    assert bridge.wait(lambda: any(s.level == DiagnosticStatus.WARN and 'run' in s.message
                                   for d in bridge.diags[-2:] for s in d.status), 2.0)


def _capture(bridge, q):
    """Stream commands at the held position until the bridge follows them; the last stamp."""
    for _ in range(10):
        stamp = time.time()
        bridge.command(q, stamp=stamp)
        time.sleep(0.005)
    assert bridge.wait(lambda: bridge.node.captured, 1.0)
    return stamp


def _targets_at_syncs(frames, drive):
    """The target position (counts) each SYNC applied to a drive: its last RPDO1 before it."""
    target, applied = None, []
    for _, m in frames:
        if m.arbitration_id == 0x200 + drive.node_id:
            target = struct.unpack_from('<Hi', m.data)[1]
        elif m.arbitration_id == 0x80 and target is not None:
            applied.append(target)
    return np.array(applied)


def _stream(bridge, q_of_t, stamps, pause=0.005):
    """Publish q_of_t(t - stamps[0]) stamped t for every t in stamps, at the given pace."""
    for t in stamps:
        bridge.command(q_of_t(t - stamps[0]), stamp=t)
        time.sleep(pause)


def _assert_per_sync_steps_within_the_winch_limit(bridge, frames):
    vmax, rate = bridge.node.crane.winch_max_velocity, bridge.node.drives.rate
    for drive in bridge.node.configs:
        steps = np.abs(np.diff(_targets_at_syncs(frames, drive)))
        assert len(steps) > 20
        # one cycle at the winch limit, plus a count of rounding
        assert steps.max() <= vmax / rate * abs(drive.counts_per_rad) + 1, drive.node_id


def test_first_command_far_from_the_hold_is_ignored(bridge):
    bridge.up()
    q = bridge.angles()
    for _ in range(20):
        bridge.command(q + 0.5)          # a commander that did not start at the drives
        time.sleep(0.005)
    assert bridge.node.mode == 'run' and bridge.node.waiting and not bridge.node.captured
    assert np.allclose(bridge.angles(), q, atol=1e-9)
    _capture(bridge, q)
    assert not bridge.node.waiting


def test_jump_and_overspeed_halt(bridge):
    bridge.up()
    q = bridge.angles()
    stamp = _capture(bridge, q)
    bridge.command(q + 1.0, stamp=stamp + 0.005)   # 1 rad in 5 ms: 200 rad/s
    assert bridge.wait(lambda: bridge.node.mode == 'halted', 1.0)
    assert 'jumps' in bridge.node.reason
    assert np.allclose(bridge.angles(), q, atol=1e-3)
    assert bridge.call('enable').success
    _capture(bridge, q)
    bridge.command(q, qd=(0.0, 99.0, 0.0))
    assert bridge.wait(lambda: bridge.node.mode == 'halted', 1.0)
    assert 'exceeds winches.max_velocity' in bridge.node.reason
    assert bridge.call('halt').success and bridge.call('enable').success


@pytest.mark.parametrize('overrides, words', [
    ({'drives.counts_per_revolution': [4096, 0, 4096]}, 'counts_per_revolution must be > 0'),
    ({'drives.node_ids': [1, 2]}, 'must name 3 drives'),
    ({'drives.node_ids': [1, 2, 200]}, 'node id 200 is not in 1..127'),
    ({'drives.sign': [1, 2, 1]}, 'sign must be 1 or -1'),
])
def test_bad_configuration_is_refused_at_configure(overrides, words):
    b = Bridge(**overrides)
    try:
        assert b.node.trigger_configure() == FAILURE
        assert words in b.node.reason
        assert b.node.drives is None      # bus closed, node alive
    finally:
        b.close()


def test_missing_drive_is_named_and_configure_can_be_retried():
    """Drives 1 and 2 on the bus as external devices (as hardware would be); 3 is missing."""
    b = Bridge(simulate_drives=False, boot_timeout=0.3)
    devices = SimulatedDrives(b.channel, [1, 2])
    try:
        devices.boot()
        assert b.node.trigger_configure() == FAILURE
        assert 'no boot-up or heartbeat from drive node id(s) [3]' in b.node.reason
        late = SimulatedDrives(b.channel, [3])   # the third drive is powered on
        try:
            late.boot()
            assert b.node.trigger_configure() == SUCCESS, b.node.reason
            assert b.node.trigger_activate() == SUCCESS, b.node.reason
            assert devices[1].od_value(c.MODES_DISPLAY) == c.MODE_CSP
        finally:
            b.node.trigger_shutdown()
            late.close()
    finally:
        devices.close()
        b.close()


def test_socketcan_absent_fails_clearly_then_virtual_configures():
    b = Bridge(**{'can.interface': 'socketcan', 'simulate_drives': False})
    try:
        assert b.node.trigger_configure() == FAILURE
        assert 'SocketCAN' in b.node.reason or 'can0' in b.node.reason
        b.node.set_parameters([Parameter('can.interface', value='virtual'),
                               Parameter('simulate_drives', value=True)])
        assert b.node.trigger_configure() == SUCCESS
        assert b.node.trigger_activate() == SUCCESS
    finally:
        b.close()


def test_a_gap_in_the_commands_is_caught_up_at_the_winch_limit(bridge):
    """Lost commands (a stalled process) do not halt, and do not reach the drives as a step.

    The commander moves 30 rad/s; 65 ms of its commands never arrive (1.95 rad on winch 1,
    more than six cycles at the 40 rad/s limit). The drive targets trail, close up at the
    winch limit, and end on the last command.
    """
    bridge.up()
    q0 = bridge.angles()
    t0 = _capture(bridge, q0) + 0.005
    v = np.array([30.0, -20.0, 10.0])
    n0 = len(bridge.sniffer.frames)
    before = [t0 + 0.005 * k for k in range(20)]
    after = [before[-1] + 0.065 + 0.005 * k for k in range(20)]
    _stream(bridge, lambda t: q0 + v * t, before)
    _stream(bridge, lambda t: q0 + v * (t + after[0] - t0), after)
    end = q0 + v * (after[-1] - t0)
    _stream(bridge, lambda t: end, [after[-1] + 0.005 * k for k in range(1, 40)])
    assert bridge.node.mode == 'run', bridge.node.reason
    assert bridge.wait(lambda: np.allclose(bridge.angles(), end, atol=2e-4), 2.0)
    assert bridge.node.max_lag_seen > 1.0 and bridge.node.catch_up_cycles >= 6
    assert bridge.node.lag == 0.0
    _assert_per_sync_steps_within_the_winch_limit(bridge, bridge.sniffer.frames[n0:])


def test_the_stream_resuming_after_the_watchdog_is_caught_up(bridge):
    """The bridge hears nothing for 0.25 s (its watchdog holds) while the commander goes on.

    The next command is 7.5 rad further on winch 1: within the commander's stamps (30 rad/s)
    and within max_lag (10 rad), so the drives catch up instead of halting.
    """
    bridge.up()
    q0 = bridge.angles()
    t0 = _capture(bridge, q0) + 0.005
    v = np.array([30.0, 15.0, -30.0])
    stamps = [t0 + 0.005 * k for k in range(20)]
    _stream(bridge, lambda t: q0 + v * t, stamps)
    assert bridge.wait(lambda: bridge.node.watchdog, 1.0)       # held after command_timeout
    held = bridge.angles()
    resume = [stamps[-1] + 0.25 + 0.005 * k for k in range(40)]
    end = q0 + v * (resume[0] - t0)
    _stream(bridge, lambda t: end, resume)
    assert bridge.node.mode == 'run', bridge.node.reason
    assert bridge.wait(lambda: np.allclose(bridge.angles(), end, atol=2e-4), 2.0)
    assert bridge.node.max_lag_seen > np.max(np.abs(end - held)) - 2 * 0.2


def test_an_estop_during_a_catch_up_ends_it(bridge):
    """The drives trail a command by ~8 rad (0.2 s to close) when the emergency stop comes."""
    bridge.up()
    q0 = bridge.angles()
    t0 = _capture(bridge, q0)
    bridge.command(q0 + np.array([8.0, -4.0, 2.0]), stamp=t0 + 0.25)   # 32 rad/s by the stamps
    assert bridge.wait(lambda: bridge.node.lag > 1.0, 1.0), bridge.node.reason
    bridge.pub_estop.publish(Bool(data=True))
    assert bridge.wait(lambda: bridge.node.mode == 'quick_stop', 1.0)
    assert bridge.node.lag == 0.0
    n = bridge.node.catch_up_cycles
    time.sleep(0.1)
    assert bridge.node.catch_up_cycles == n
    bridge.pub_estop.publish(Bool(data=False))


def test_a_burst_of_commands_reaches_the_drives_one_cycle_at_a_time(bridge):
    """Twelve queued commands handled at once (1.8 rad): no single SYNC applies them all."""
    bridge.up()
    q0 = bridge.angles()
    t0 = _capture(bridge, q0) + 0.005
    v = np.array([30.0, 0.0, -30.0])
    n0 = len(bridge.sniffer.frames)
    stamps = [t0 + 0.005 * k for k in range(1, 13)]
    _stream(bridge, lambda t: q0 + v * (t + 0.005), stamps, pause=0.0)
    end = q0 + v * 0.06
    _stream(bridge, lambda t: end, [stamps[-1] + 0.005 * k for k in range(1, 40)])
    assert bridge.node.mode == 'run', bridge.node.reason
    assert bridge.wait(lambda: np.allclose(bridge.angles(), end, atol=2e-4), 2.0)
    _assert_per_sync_steps_within_the_winch_limit(bridge, bridge.sniffer.frames[n0:])


def test_a_commander_faster_than_the_winches_halts_at_max_lag():
    """Commands at 1.3 x max_velocity pass the jump check (1.5 x) but the drives fall behind."""
    b = Bridge(max_lag=0.05)                # 2 rad at 40 rad/s
    try:
        b.up()
        q0 = b.angles()
        t0 = _capture(b, q0)
        v = 1.3 * b.node.crane.winch_max_velocity
        for k in range(1, 400):
            b.command(q0 + np.array([v, 0.0, 0.0]) * 0.005 * k, stamp=t0 + 0.005 * k)
            time.sleep(0.004)
            if b.node.mode != 'run':
                break
        assert b.node.mode == 'halted'
        assert 'trail the commands' in b.node.reason and 'max_lag' in b.node.reason
        assert b.node.max_lag_seen <= 2.0 + 1e-9
    finally:
        b.close()
