# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motor bridge on the mock CAN backend: the protocol frame by frame, commands, faults, safety.

The drives are simulated behind the real CANopen protocol on a python-can virtual channel; a
Sniffer on the same channel sees every frame as a third device would. The follower's rules are
tested with time passed in (test_drives_follower.py); here they are checked end to end.
"""

import gc
import itertools
import struct
import threading
import time

from cdpc_interfaces.msg import BridgeState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from cdpc_ros.ros.conversions import joint_positions, joint_state, WINCH_NAMES
from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.errors import DriveConfigError
from cdpc_ros.canopen_master import can_errors as ce
from cdpc_ros.sim.drives import SimulatedDrives
from cdpc_ros.client.sniffer import Sniffer
from cdpc_ros.motor_bridge.node import MotorBridgeNode
from cdpc_ros.ros.qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS
from helpers.eds import OPTIONAL_OBJECTS, without

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
_channels = itertools.count()
MASTER_HB = 0x700 + 127


class Bridge:
    """A MotorBridgeNode in this process with simulated drives, spun by a thread."""

    def __init__(self, **overrides):
        # the heartbeat consumers (150 ms) see producer threads that share this process's GIL,
        # and a full collection of the test process's heap holds it for up to 75 ms: collect
        # now and freeze what exists (as cdpc_ros.ros.spin.run does for a node)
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
        self.states, self.diags, self.bridge_states = [], [], []
        self.client.create_subscription(JointState, 'cdpc/winch_states', self.states.append,
                                        CONTROL_QOS)
        self.client.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.client.create_subscription(BridgeState, 'cdpc/bridge_state',
                                        self.bridge_states.append, LATCHED_QOS)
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
        assert self.node.trigger_configure() == SUCCESS, self.node.core.reason
        assert self.node.trigger_activate() == SUCCESS, self.node.core.reason

    def angles(self):
        """Winch angles the drives report (rad)."""
        return np.array([cfg.to_rad(self.node.core.drives.snapshot()[cfg.node_id].position)
                         for cfg in self.node.core.configs])

    def command(self, q, qd=(0.0, 0.0, 0.0), stamp=None):
        """Publish a motor command, stamped now or at ``stamp`` (s, the sender's claim)."""
        when = self.client.get_clock().now() if stamp is None else \
            rclpy.time.Time(nanoseconds=int(round(stamp * 1e9)))
        self.pub_cmd.publish(joint_state(when.to_msg(), WINCH_NAMES, q, qd))

    def stream(self, q_of_k, n, pause=0.005):
        """Publish q_of_k(k) for k in range(n), one every pause (as a commander would)."""
        for k in range(n):
            self.command(q_of_k(k))
            time.sleep(pause)

    def capture(self, q=None):
        """Stream commands at the held position until the bridge follows them."""
        q = self.angles() if q is None else q
        self.stream(lambda k: q, 10)
        assert self.wait(lambda: self.node.core.follower.captured, 1.0)
        return q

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

    def frames(self, since=0, cob=None):
        out = self.sniffer.frames[since:]
        return out if cob is None else [(t, m) for t, m in out if m.arbitration_id == cob]

    def close(self):
        if self.node.core.drives is not None:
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
    """(index, subindex, raw bytes as an unsigned int) of every expedited SDO download."""
    out = []
    for _, m in frames:
        if m.arbitration_id == 0x600 + node_id and m.data[0] & 0xE0 == 0x20:
            n = (m.data[0] >> 2) & 0x3 if m.data[0] & 0x01 else 0
            index, sub = struct.unpack_from('<HB', m.data, 1)
            value = int.from_bytes(bytes(m.data[4:8 - n]), 'little')
            out.append((index, sub, value))
    return out


def _first(frames, predicate):
    return next((k for k, (_, m) in enumerate(frames) if predicate(m)), None)


def test_configure_and_activate_frame_by_frame(bridge):
    bridge.up()
    time.sleep(0.1)
    frames = bridge.frames()
    first_sdo = _first(frames, lambda m: 0x601 <= m.arbitration_id <= 0x67F)
    first_hb = _first(frames, lambda m: m.arbitration_id == MASTER_HB)
    assert first_hb is not None and first_hb < first_sdo     # the master is seen from the start
    assert all(bytes(m.data) == b'\x05' for _, m in bridge.frames(cob=MASTER_HB))
    for drive in bridge.node.core.configs:
        nid = drive.node_id
        assert _first(frames, lambda m: m.arbitration_id == 0x700 + nid and m.data[0] == 0) \
            is not None                                        # boot-up
        writes = _sdo_downloads(frames, nid)
        d = {(i, s): v for i, s, v in writes}
        assert d[(c.MODES_OF_OPERATION, 0)] == c.MODE_CSP
        assert d[(c.INTERPOLATION_PERIOD, 1)] == 5                       # 5 x 10^-3 s
        assert struct.unpack('<b', bytes([d[(c.INTERPOLATION_PERIOD, 2)]]))[0] == -3
        assert d[(c.COMM_CYCLE_PERIOD, 0)] == 5000                       # us
        assert d[(c.PRODUCER_HEARTBEAT_TIME, 0)] == 50
        assert d[(c.CONSUMER_HEARTBEAT_TIME, 1)] == (127 << 16) | 150     # 3 x 50 ms
        assert d[(c.ABORT_CONNECTION_OPTION, 0)] == 3                    # quick stop
        # the PDO mapping: index << 16 | subindex << 8 | bits
        assert d[(0x1600, 0)] == 2 and d[(0x1600, 1)] == 0x60400010 \
            and d[(0x1600, 2)] == 0x607A0020
        assert d[(0x1A00, 0)] == 2 and d[(0x1A00, 1)] == 0x60410010 \
            and d[(0x1A00, 2)] == 0x60640020
        assert d[(0x1A01, 0)] == 2 and d[(0x1A01, 1)] == 0x606C0020 \
            and d[(0x1A01, 2)] == 0x60770010
        for comm in (0x1400, 0x1800, 0x1801):
            assert d[(comm, 2)] == 1                                      # synchronous
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids[-1] & 0x80000000 == 0                           # enabled at the end
        for comm in (0x1401, 0x1402, 0x1403, 0x1802, 0x1803):
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids and cobids[-1] & 0x80000000                     # disabled
        sim = bridge.node.core.sim[nid]
        assert sim.od_value(c.MODES_DISPLAY) == c.MODE_CSP
        assert sim.consumer_time == pytest.approx(0.15) and sim.master_seen is not None
        assert sim.cycle_time(0.0) == pytest.approx(0.005)
        # NMT start after configuration, SYNC only after start
        start = _first(frames, lambda m: m.arbitration_id == 0 and list(m.data) == [1, nid])
        sync = _first(frames, lambda m: m.arbitration_id == 0x80)
        last_sdo = max(k for k, (_, m) in enumerate(frames) if m.arbitration_id == 0x600 + nid)
        assert last_sdo < start < sync
        # controlwords in RPDO1: shutdown, switch on, enable operation in this order, the target
        # the present position (no jump)
        rpdo = [struct.unpack_from('<Hi', m.data) for _, m in frames
                if m.arbitration_id == 0x200 + nid]
        cws = [cw for cw, _ in rpdo]
        order = [cws.index(cw) for cw in (c.CW_SHUTDOWN, c.CW_SWITCH_ON, c.CW_ENABLE_OPERATION)]
        assert order == sorted(order)
        assert all(abs(t - rpdo[0][1]) <= 1 for _, t in rpdo[:order[-1] + 1])
        tpdo = [struct.unpack_from('<Hi', m.data) for _, m in frames
                if m.arbitration_id == 0x180 + nid]
        assert c.state_of(tpdo[-1][0]) == c.OPERATION_ENABLED
        hb = [t for t, m in frames if m.arbitration_id == 0x700 + nid and m.data[0] == 0x05]
        assert len(hb) >= 2 and 0.03 < np.median(np.diff(hb)) < 0.07
    hb = [t for t, _ in bridge.frames(cob=MASTER_HB)]
    assert 0.04 < np.median(np.diff(hb)) < 0.06


def test_command_reaches_the_drives_after_the_next_sync(bridge):
    bridge.up()
    q0 = bridge.angles()
    target = q0 + np.array([0.05, -0.05, 0.02])
    n0 = len(bridge.sniffer.frames)
    bridge.stream(lambda k: target, 30)   # as the kinematics node does at its rate
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    frames = bridge.frames(n0)
    for drive in bridge.node.core.configs:
        counts = drive.to_counts(target[drive.node_id - 1])
        k_rpdo = _first(frames, lambda m: m.arbitration_id == 0x200 + drive.node_id
                        and struct.unpack_from('<Hi', m.data)[1] == counts)
        k_sync = next(k for k in range(k_rpdo, len(frames)) if frames[k][1].arbitration_id == 0x80)
        k_tpdo = next(k for k in range(k_sync, len(frames))
                      if frames[k][1].arbitration_id == 0x180 + drive.node_id)
        assert k_rpdo < k_sync < k_tpdo
    assert bridge.wait(lambda: bridge.states and np.allclose(
        joint_positions(bridge.states[-1], WINCH_NAMES), target, atol=2e-4), 2.0)
    msg = bridge.states[-1]
    assert len(msg.effort) == 3 and len(msg.velocity) == 3
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    assert abs(stamp - time.time()) < 0.5
    assert bridge.bridge_states[-1].state == BridgeState.FOLLOWING


def test_a_command_goes_out_on_arrival_and_applies_at_the_next_sync():
    """At a slow SYNC (5 Hz) the RPDO of a command is on the bus long before the next SYNC."""
    b = Bridge(control_rate=5.0, command_timeout=1.0, **{'master.heartbeat_period': 0.2})
    try:
        b.up()
        sim = b.node.core.sim[1]
        drive = b.node.core.configs[0]
        n_sync = len(b.frames(cob=0x80))
        assert b.wait(lambda: len(b.frames(cob=0x80)) > n_sync, 1.0)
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
    q0 = bridge.capture()
    stamp = bridge.client.get_clock().now().to_msg()
    bad = [joint_state(stamp, ['a', 'b', 'c'], q0),                    # unknown joints
           joint_state(stamp, WINCH_NAMES, [float('nan'), 0.0, 0.0]),   # not finite
           JointState(name=list(WINCH_NAMES), position=[1.0]),          # too few positions
           joint_state(stamp, ['winch_1', 'winch_1', 'winch_3'], q0),   # a name twice
           joint_state(stamp, WINCH_NAMES, q0, [float('nan')] * 3)]     # NaN velocities
    for msg in bad * 5:
        bridge.pub_cmd.publish(msg)
    target = q0 + np.array([0.02, -0.02, 0.01])
    bridge.stream(lambda k: target, 40)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    assert bridge.node.core.mode == 'run' and bridge.node._command_thread.is_alive()


def test_deactivate_quick_stops_then_disables_and_the_heartbeat_goes_on(bridge):
    bridge.up()
    n0 = len(bridge.sniffer.frames)
    assert bridge.node.trigger_deactivate() == SUCCESS
    frames = bridge.frames(n0)
    cws = [struct.unpack_from('<H', m.data)[0] for _, m in frames if m.arbitration_id == 0x201]
    assert c.CW_QUICK_STOP in cws and cws[-1] == c.CW_DISABLE_VOLTAGE
    assert cws.index(c.CW_QUICK_STOP) < len(cws) - 1
    assert all(st.cia402_state == c.SWITCH_ON_DISABLED
               for st in bridge.node.core.drives.snapshot().values())
    n1, t1 = len(bridge.sniffer.frames), time.monotonic()
    time.sleep(0.3)
    hb = bridge.frames(n1, cob=MASTER_HB)
    assert len(hb) >= 4 and not bridge.frames(n1, cob=0x80)      # heartbeat, no SYNC
    assert all(s.master_lost is False for s in bridge.node.core.sim.drives.values())
    # a second activation maps once and follows commands
    sim = bridge.node.core.sim[1]
    assert bridge.node.trigger_activate() == SUCCESS, bridge.node.core.reason
    assert len(sim.node.rpdo[1].callbacks) == 1
    q0 = bridge.capture()
    target = q0 + np.array([0.01, 0.01, -0.01])
    bridge.stream(lambda k: target, 30)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    assert time.monotonic() - t1 > 0.3


def test_the_goodbye_frame_by_frame(bridge):
    """shutdown: quick stop, disable, 0x1016 cleared, NMT pre-operational, then no heartbeat."""
    bridge.up()
    bridge.capture()
    n0 = len(bridge.sniffer.frames)
    t0 = time.monotonic()
    assert bridge.node.trigger_shutdown() == SUCCESS
    took = time.monotonic() - t0
    time.sleep(0.2)
    frames = bridge.frames(n0)
    ids = [cfg.node_id for cfg in bridge.node.core.configs]

    def first(pred):
        return _first(frames, pred)

    qs = first(lambda m: m.arbitration_id == 0x201 and m.data[0] == c.CW_QUICK_STOP)
    dis = first(lambda m: m.arbitration_id == 0x201 and m.data[0] == c.CW_DISABLE_VOLTAGE)
    sdo = [first(lambda m, n=n: m.arbitration_id == 0x600 + n and struct.unpack_from(
        '<HB', m.data, 1) == (c.CONSUMER_HEARTBEAT_TIME, 1)) for n in ids]
    nmt = [first(lambda m, n=n: m.arbitration_id == 0 and list(m.data) == [0x80, n])
           for n in ids]
    assert None not in (qs, dis, *sdo, *nmt)
    assert qs < dis < min(sdo) and max(sdo) < min(nmt)
    for n in ids:                      # 0x1016:01 written 0 and acknowledged
        assert (c.CONSUMER_HEARTBEAT_TIME, 1, 0) in _sdo_downloads(frames, n)
        assert first(lambda m, n=n: m.arbitration_id == 0x580 + n and m.data[0] == 0x60)
    assert not [1 for k, (_, m) in enumerate(frames) if k > max(nmt)
                and m.arbitration_id in {MASTER_HB, 0x80} | {0x200 + n for n in ids}]
    assert took < 2.0
    assert bridge.node.core.drives is None and bridge.node.core.sim is None


def test_the_drives_stop_by_themselves_when_the_master_heartbeat_ends(bridge):
    """A hung bridge, seen by the drives: they quick-stop (0x6007), go pre-operational and send
    EMCY 0x8130; a heartbeat that resumes re-enables nothing until recover."""
    bridge.up()
    bridge.capture()
    sim = bridge.node.core.sim
    t0 = time.monotonic()
    bridge.node.core.drives.producing = False          # the bridge's heartbeat stops
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    last_heartbeat = bridge.frames(cob=MASTER_HB)[-1][0]
    stop = max(sim[n].quick_stop_time(t0) for n in (1, 2, 3)) - last_heartbeat
    consumer = sim[1].consumer_time
    assert consumer <= stop <= consumer + 0.1
    assert all(sim[n].node.nmt.state == 'PRE-OPERATIONAL' for n in (1, 2, 3))
    assert all(sim[n].error_code == 0x8130 for n in (1, 2, 3))
    bridge.node.core.drives.producing = True           # the bridge comes back
    assert bridge.wait(lambda: bridge.node.core.mode == 'quick_stop', 1.0)
    reason = bridge.node.core.reason
    assert 'EMCY 0x8130' in reason or 'left OPERATION ENABLED' in reason
    time.sleep(0.2)
    assert all(sim[n].state == c.QUICK_STOP_ACTIVE for n in (1, 2, 3))   # nothing re-enabled
    res = bridge.call('recover')
    assert res.success, res.message
    assert all(sim[n].state == c.OPERATION_ENABLED for n in (1, 2, 3))


FAULTS = [
    ('emcy', lambda sim: sim.inject_emcy(0x4310), 'EMCY 0x4310'),
    ('fault', lambda sim: sim.inject_fault(0x2310), 'EMCY 0x2310'),
    ('bus error', lambda sim: sim.inject_bus_error(), 'bus error'),
    ('heartbeat', lambda sim: sim.inject_heartbeat_loss(), 'heartbeat lost'),
]


@pytest.mark.parametrize('name, inject, words', FAULTS, ids=[f[0] for f in FAULTS])
def test_fault_quick_stops_every_drive_and_latches(bridge, name, inject, words):
    bridge.up()
    period = bridge.node.get_parameter('heartbeat_period').value
    timeout = bridge.node.get_parameter('heartbeat_timeout').value
    sim = bridge.node.core.sim
    t0 = time.monotonic()
    inject(sim[2])
    assert bridge.wait(lambda: bridge.node.core.mode == 'quick_stop', 2.0)
    assert words in bridge.node.core.reason and 'drive 2' in bridge.node.core.reason
    others = [1, 3] if name == 'heartbeat' else [1, 2, 3]
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in others), 1.0)
    stop = max(sim[n].quick_stop_time(t0) for n in others) - t0
    bound = period + (timeout if name == 'heartbeat' else 0.0)
    print(f'{name}: quick stop on all drives {stop * 1e3:.1f} ms after injection '
          f'(bound {bound * 1e3:.0f} ms)')
    assert stop <= bound

    def reported():
        return any(s.level == DiagnosticStatus.ERROR and 'drive 2' in s.name
                   and words in s.message for d in bridge.diags[-3:] for s in d.status)

    assert bridge.wait(reported, 2.0)
    assert bridge.wait(lambda: bridge.bridge_states[-1].state == BridgeState.STOPPED, 1.0)
    held = bridge.angles()
    bridge.command(held + 0.01)
    time.sleep(0.1)
    assert bridge.node.core.mode == 'quick_stop'
    assert np.allclose(bridge.angles(), held, atol=1e-3)
    assert not bridge.call('enable').success
    if name == 'heartbeat':
        res = bridge.call('recover')
        assert not res.success and 'heartbeat' in res.message
        sim[2].reconnect()
        assert bridge.wait(lambda: bridge.node.core.drives.heartbeat_age(2) < 0.5 * timeout, 2.0)
    res = bridge.call('recover')
    assert res.success, res.message
    assert bridge.node.core.mode == 'run'
    assert all(st.cia402_state == c.OPERATION_ENABLED
               for st in bridge.node.core.drives.snapshot().values())
    q = bridge.capture()
    bridge.stream(lambda k: q + 0.01, 20)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), q + 0.01, atol=2e-4), 1.0)


@pytest.mark.parametrize('cls, data, state, stops', [
    (ce.BUS_OFF, bytes(8), ce.OFF, True),
    (ce.CONTROLLER, bytes([0, ce.TX_PASSIVE, 0, 0, 0, 0, 0, 0]), ce.PASSIVE, True),
    (ce.CONTROLLER, bytes([0, ce.RX_WARNING, 0, 0, 0, 0, 0, 0]), ce.WARNING, False),
], ids=['bus-off', 'error-passive', 'error-warning'])
def test_controller_states_from_error_frames(bridge, cls, data, state, stops):
    bridge.up()
    bridge.capture()
    t0 = time.monotonic()
    bridge.node.core.sim[1].inject_bus_error(cls, data)

    def diag():
        return any(kv.key == 'controller_state' and kv.value == state
                   for d in bridge.diags[-2:] for s in d.status if s.name.endswith('bridge')
                   for kv in s.values)

    assert bridge.wait(diag, 2.0)
    if stops:
        assert bridge.node.core.mode == 'quick_stop' and state in bridge.node.core.reason
        sim = bridge.node.core.sim
        assert all(sim[n].quick_stop_time(t0) for n in (1, 2, 3))
    else:
        time.sleep(0.1)
        assert bridge.node.core.mode == 'run'


def test_estop_quick_stops_all_drives(bridge):
    bridge.up()
    t0 = time.monotonic()
    bridge.pub_estop.publish(Bool(data=True))
    sim = bridge.node.core.sim
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    assert 'emergency stop' in bridge.node.core.reason
    assert not bridge.call('recover').success        # estop still active
    bridge.pub_estop.publish(Bool(data=False))
    assert bridge.wait(lambda: not bridge.node.core.estop, 2.0)
    assert bridge.call('recover').success


def test_watchdog_stops_and_holds(bridge):
    bridge.up()
    q = bridge.capture()
    bridge.stream(lambda k: q + 0.002 * k, 39)            # a moving command stream ...
    bridge.command(q + 0.002 * 39)
    t_last = time.monotonic()                              # ... sent last now
    assert bridge.wait(lambda: bridge.node.core.follower.watchdog, 2.0)   # ... that stops
    # no earlier than command_timeout after it (it cannot have arrived before it was sent)
    assert time.monotonic() - t_last > bridge.node.get_parameter('command_timeout').value - 1e-3
    time.sleep(0.05)
    held = bridge.angles()
    time.sleep(0.1)
    assert np.allclose(bridge.angles(), held, atol=1e-9)
    assert bridge.wait(lambda: bridge.bridge_states[-1].watchdog, 1.0)
    assert bridge.wait(lambda: any(s.level == DiagnosticStatus.WARN and 'run' in s.message
                                   for d in bridge.diags[-2:] for s in d.status), 2.0)


def test_a_stream_that_does_not_start_at_the_drives_is_ignored(bridge):
    bridge.up()
    q = bridge.angles()
    bridge.stream(lambda k: q + 0.5, 20)
    assert bridge.node.core.mode == 'run' and bridge.node.core.follower.waiting
    assert np.allclose(bridge.angles(), q, atol=1e-9)
    assert bridge.wait(lambda: bridge.bridge_states[-1].state == BridgeState.READY
                       and 'starts at the drives' in bridge.bridge_states[-1].reason, 1.0)
    bridge.capture(q)
    assert not bridge.node.core.follower.waiting


def test_a_jump_by_the_bridge_clock_halts_whatever_its_stamp(bridge):
    """Finding 1: +8 rad with the stamp of now + 1e6 s; the drives never move toward it."""
    bridge.up()
    q = bridge.capture()
    bridge.command(q + np.array([8.0, 0.0, 0.0]), stamp=time.time() + 1e6)
    assert bridge.wait(lambda: bridge.node.core.mode == 'halted', 1.0)
    assert 'jumps' in bridge.node.core.reason and "bridge's time" in bridge.node.core.reason
    time.sleep(0.2)
    assert np.allclose(bridge.angles(), q, atol=1e-3)
    assert bridge.bridge_states[-1].state == BridgeState.HALTED
    assert bridge.call('enable').success
    bridge.capture(q)
    bridge.command(q, qd=(0.0, 99.0, 0.0))
    assert bridge.wait(lambda: bridge.node.core.mode == 'halted', 1.0)
    assert 'exceeds winches.max_velocity' in bridge.node.core.reason
    assert bridge.call('halt').success and bridge.call('enable').success


def test_chatter_halts(bridge):
    """Finding 3: two targets 0.28 rad apart alternating at 200 Hz."""
    bridge.up()
    q = bridge.capture()
    bridge.stream(lambda k: q + np.array([0.28 * (k % 2), 0.0, 0.0]), 30)
    assert bridge.wait(lambda: bridge.node.core.mode == 'halted', 1.0)
    assert 'reversed' in bridge.node.core.reason
    time.sleep(0.1)
    # the targets only ever moved at the acceleration limit: 1/2 a t^2 over the ~30 ms that
    # five reversals take is 0.18 rad (peaks of 9.2 rad/s and 268 reversals without the check)
    assert np.max(np.abs(bridge.angles() - q)) < 0.2


def test_a_command_outside_the_winch_range_halts():
    b = Bridge(**{'simulation.initial_angles': [399.9, 0.0, 0.0]})
    try:
        b.up()
        q = b.capture()
        b.stream(lambda k: q + np.array([0.02 * (k + 1), 0.0, 0.0]), 10)
        assert b.wait(lambda: b.node.core.mode == 'halted', 1.0)
        assert 'outside the winch range' in b.node.core.reason
        assert np.max(b.angles()) <= 400.0 + 1e-3
    finally:
        b.close()


def test_a_second_publisher_on_the_command_topic_halts(bridge):
    bridge.up()
    bridge.capture()
    other = rclpy.create_node('second_commander')
    try:
        other.create_publisher(JointState, 'cdpc/motor_commands', CONTROL_QOS)
        assert bridge.wait(lambda: bridge.node.core.mode == 'halted', 3.0)
        reason = bridge.node.core.reason
        assert '2 publishers' in reason and 'second_commander' in reason
    finally:
        other.destroy_node()


def test_safety_parameters_are_read_only_while_the_drives_are_enabled(bridge):
    """Finding 4: jump_tolerance 100, max_lag 10 were accepted while active."""
    bridge.up()
    for name, value in (('jump_tolerance', 5.0), ('max_lag', 1.0), ('command_timeout', 0.5),
                        ('drives.sign', [1, -1, 1]), ('master.consumer_time', 0.5)):
        res = bridge.node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and 'while the drives are enabled' in res.reason, name
    assert bridge.node.get_parameter('jump_tolerance').value == 1.5
    assert bridge.node.trigger_deactivate() == SUCCESS
    assert bridge.node.set_parameters([Parameter('jump_tolerance', value=2.0)])[0].successful
    res = bridge.node.set_parameters([Parameter('drives.sign', value=[5, 5, 5])])[0]
    assert not res.successful and 'sign must be 1 or -1' in res.reason


@pytest.mark.parametrize('overrides, words', [
    ({'drives.counts_per_revolution': [4096, 0, 4096]}, 'counts_per_revolution must be > 0'),
    ({'drives.node_ids': [1, 2]}, 'must name 3 drives'),
    ({'drives.node_ids': [1, 2, 200]}, 'node id 200 is not in 1..127'),
    ({'drives.sign': [5, 5, 5]}, 'sign must be 1 or -1'),
    ({'control_rate': 300.0}, 'nearest rates that have one: 294.118 Hz or 303.03 Hz'),
    ({'master.node_id': 3}, "also a drive's"),
])
def test_bad_configuration_is_refused_at_start_or_configure(overrides, words):
    with pytest.raises((DriveConfigError, ValueError), match=words):
        b = Bridge(**overrides)
        try:
            assert b.node.trigger_configure() == FAILURE
            raise DriveConfigError(b.node.core.reason)
        finally:
            b.close()


def test_a_missing_drive_is_named_and_configure_can_be_retried():
    """Drives 1 and 2 on the bus as external devices (as hardware would be); 3 is missing."""
    b = Bridge(simulate_drives=False, boot_timeout=0.3)
    devices = SimulatedDrives(b.channel, [1, 2])
    try:
        devices.boot()
        assert b.node.trigger_configure() == FAILURE
        assert 'no boot-up or heartbeat from drive node id(s) [3]' in b.node.core.reason
        late = SimulatedDrives(b.channel, [3])   # the third drive is powered on
        try:
            late.boot()
            assert b.node.trigger_configure() == SUCCESS, b.node.core.reason
            assert b.node.trigger_activate() == SUCCESS, b.node.core.reason
            assert devices[1].od_value(c.MODES_DISPLAY) == c.MODE_CSP
        finally:
            b.node.trigger_shutdown()
            late.close()
    finally:
        devices.close()
        b.close()


def test_drives_with_only_what_cia402_requires(tmp_path):
    """External drives from an EDS without 0x1006, 0x60C2 and the other optional objects: the
    bridge, not told of it, configures them with a warning naming each missing object."""
    eds = without(tmp_path, OPTIONAL_OBJECTS)
    b = Bridge(simulate_drives=False)
    devices = SimulatedDrives(b.channel, [1, 2, 3], eds=eds)
    try:
        devices.boot()
        assert b.node.trigger_configure() == SUCCESS, b.node.core.reason
        warnings = b.node.core.drives.warnings
        assert any('0x1006' in w and 'drive 1' in w for w in warnings), warnings
        assert any('0x60C2' in w and 'drive 3' in w for w in warnings), warnings
        assert b.node.trigger_activate() == SUCCESS, b.node.core.reason
        q = b.capture()
        b.stream(lambda k: q + 0.01, 20)
        assert b.wait(lambda: np.allclose(b.angles(), q + 0.01, atol=2e-4), 1.0)
        assert not devices[2].has(c.INTERPOLATION_PERIOD)
    finally:
        b.close()
        devices.close()


@pytest.mark.parametrize('missing, words', [
    ((0x1016,), '0x1016:01'), ((0x6007,), '0x6007'), ((0x607A,), '0x607A'),
])
def test_an_eds_that_lacks_a_required_object_is_refused_before_the_bus(tmp_path, missing, words):
    eds = without(tmp_path, missing)
    b = Bridge(**{'drives.eds': [eds], 'simulate_drives': False, 'boot_timeout': 0.2})
    try:
        n0 = len(b.sniffer.frames)
        assert b.node.trigger_configure() == FAILURE
        assert words in b.node.core.reason and 'drive 1' in b.node.core.reason
        assert len(b.sniffer.frames) == n0          # nothing was sent
        if missing[0] in (0x1016, 0x6007):
            b.node.set_parameters([Parameter('drives.allow_unsupervised', value=True)])
            devices = SimulatedDrives(b.channel, [1, 2, 3], eds=eds)
            try:
                devices.boot()
                assert b.node.trigger_configure() == SUCCESS, b.node.core.reason
                assert any('allow_unsupervised' in w for w in b.node.core.drives.warnings)
                b.node.trigger_cleanup()
            finally:
                devices.close()
    finally:
        b.close()


def test_socketcan_absent_fails_clearly_then_virtual_configures():
    b = Bridge(**{'can.interface': 'socketcan', 'simulate_drives': False})
    try:
        assert b.node.trigger_configure() == FAILURE
        assert 'SocketCAN' in b.node.core.reason or 'can0' in b.node.core.reason
        b.node.set_parameters([Parameter('can.interface', value='virtual'),
                               Parameter('simulate_drives', value=True)])
        assert b.node.trigger_configure() == SUCCESS
        assert b.node.trigger_activate() == SUCCESS
    finally:
        b.close()


def test_a_short_stall_is_counted_and_the_bridge_goes_on(bridge):
    """Held up for 85 ms (more than half the 150 ms consumer time, less than it with the 50 ms
    heartbeat period before): the drives still heard the master; the bridge goes on."""
    bridge.up()
    bridge.capture()
    stalls = bridge.node.core.stalls
    with bridge.node.core._lock:
        time.sleep(0.085)
    assert bridge.wait(lambda: bridge.node.core.stalls == stalls + 1, 1.0)
    time.sleep(0.1)
    assert bridge.node.core.mode == 'run', bridge.node.core.reason


def test_a_stalled_bridge_quick_stops_when_it_resumes(bridge):
    """The cycle held up for so long that, with a heartbeat period before the stall, the
    consumer time may have run out: the drives may have stopped by themselves; the bridge must
    not re-enable them."""
    bridge.up()
    bridge.capture()
    with bridge.node.core._lock:           # the cycle thread cannot run
        time.sleep(0.12)
    assert bridge.wait(lambda: bridge.node.core.mode == 'quick_stop', 1.0)
    assert 'stalled' in bridge.node.core.reason


def test_an_estop_during_a_catch_up_ends_it(bridge):
    """The drives trail a command by a few rad when the emergency stop comes."""
    bridge.up()
    q0 = bridge.capture()
    time.sleep(0.3)                                   # 0.3 s of silence (watchdog)
    bridge.stream(lambda k: q0 + np.array([8.0, -4.0, 2.0]), 3)
    assert bridge.wait(lambda: bridge.node.core.follower.lag > 1.0, 1.0), bridge.node.core.reason
    bridge.pub_estop.publish(Bool(data=True))
    assert bridge.wait(lambda: bridge.node.core.mode == 'quick_stop', 1.0)
    assert bridge.node.core.follower.lag == 0.0
    n = bridge.node.core.follower.catch_up_cycles
    time.sleep(0.1)
    assert bridge.node.core.follower.catch_up_cycles == n
    bridge.pub_estop.publish(Bool(data=False))


def test_every_invalid_lifecycle_transition_is_refused_in_every_state(bridge):
    """rclpy#1209: a transition the state does not allow must not end the process."""
    node = bridge.client
    change = node.create_client(ChangeState, 'motor_bridge/change_state')
    get = node.create_client(GetState, 'motor_bridge/get_state')
    assert change.wait_for_service(timeout_sec=5.0)

    def call(client, req):
        future = client.call_async(req)
        assert bridge.wait(future.done, 5.0)
        return future.result()

    def state():
        return call(get, GetState.Request()).current_state.label

    def refuse_all_but(allowed):
        for tid in range(256):
            if tid in allowed:
                continue
            before = state()
            res = call(change, ChangeState.Request(transition=Transition(id=tid)))
            assert not res.success, (before, tid)
            assert state() == before
        res = call(change, ChangeState.Request(transition=Transition(label='no_such')))
        assert not res.success

    T = Transition
    refuse_all_but({T.TRANSITION_CONFIGURE, T.TRANSITION_UNCONFIGURED_SHUTDOWN})
    assert call(change, ChangeState.Request(transition=Transition(id=T.TRANSITION_CONFIGURE)))\
        .success
    refuse_all_but({T.TRANSITION_CLEANUP, T.TRANSITION_ACTIVATE, T.TRANSITION_INACTIVE_SHUTDOWN})
    assert call(change, ChangeState.Request(transition=Transition(label='activate'))).success
    assert bridge.node.core.mode == 'run'
    refuse_all_but({T.TRANSITION_DEACTIVATE, T.TRANSITION_ACTIVE_SHUTDOWN})
    assert all(st.cia402_state == c.OPERATION_ENABLED
               for st in bridge.node.core.drives.snapshot().values())
    assert call(change, ChangeState.Request(
        transition=Transition(id=T.TRANSITION_ACTIVE_SHUTDOWN))).success
    assert state() == 'finalized'
    refuse_all_but(set())
