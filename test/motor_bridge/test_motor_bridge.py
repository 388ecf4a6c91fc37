# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge node over its real CAN process: topics, services, lifecycle, parameters.

The node runs in this process and starts its CAN process at configure as it does under ``ros2
run``; with ``simulate_drives`` the drives are simulated inside that process, behind the real
CANopen protocol on a python-can virtual channel (the mock backend). What the drives do is
seen as a ROS user sees it: cdpc/winch_states, cdpc/bridge_state, /diagnostics. The protocol
frame by frame, the faults and the stalls are tested on the CAN process's own code in
test_can_process.py; the processes killed and hung in test_bridge_processes.py.
"""

import gc
import itertools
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

from cdpc_ros.canopen_master.errors import DriveConfigError
from cdpc_ros.motor_bridge.node import MotorBridgeNode
from cdpc_ros.ros.conversions import joint_positions, joint_state, WINCH_NAMES
from cdpc_ros.ros.qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
_channels = itertools.count()


class Bridge:
    """A MotorBridgeNode in this process (its CAN process beside it), spun by a thread."""

    def __init__(self, **overrides):
        gc.collect()
        gc.freeze()
        self.channel = f'bridge_test_{next(_channels)}'
        params = {'can.interface': 'virtual', 'can.channel': self.channel,
                  'simulate_drives': True}
        params.update(overrides)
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
        self.spinning, self._spinning = True, threading.Lock()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def up(self):
        assert self.node.trigger_configure() == SUCCESS, self.node.state['reason']
        assert self.node.trigger_activate() == SUCCESS, self.node.state['reason']
        assert self.wait(lambda: len(self.states) > 0, 3.0)

    def no_streaming(self):
        """Take this client's cdpc/motor_commands publisher out of the graph (one commander).

        Between two waits of the executor: an entity destroyed while the executor's thread
        waits on it ends that thread (rclpy InvalidHandle), and the bridge with it.
        """
        with self._spinning:
            self.client.destroy_publisher(self.pub_cmd)
        topic = self.node.resolve_topic_name('cdpc/motor_commands')
        assert self.wait(lambda: self.node.count_publishers(topic) == 0, 3.0)

    def angles(self):
        """Winch angles of the last winch states (rad)."""
        return np.array(joint_positions(self.states[-1], WINCH_NAMES))

    def command(self, q, qd=(0.0, 0.0, 0.0)):
        """Publish a motor command stamped now."""
        self.pub_cmd.publish(joint_state(self.client.get_clock().now().to_msg(), WINCH_NAMES,
                                         q, qd))

    def stream(self, q_of_k, n, pause=0.005):
        """Publish q_of_k(k) for k in range(n), one every pause (as a commander would)."""
        for k in range(n):
            self.command(q_of_k(k))
            time.sleep(pause)

    def capture(self, q=None):
        """Stream commands at the held position until the bridge follows them."""
        q = self.angles() if q is None else q
        self.stream(lambda k: q, 10)
        assert self.wait(lambda: self.node.state['captured'], 2.0)
        return q

    def reaches(self, target, timeout=3.0):
        return self.wait(lambda: np.allclose(self.angles(), target, atol=2e-4), timeout)

    def call(self, name):
        client = self.srv[name]
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(Trigger.Request())
        assert self.wait(future.done, 10.0)
        return future.result()

    def told(self, state):
        """Whether the last cdpc/bridge_state is ``state``."""
        return bool(self.bridge_states) and self.bridge_states[-1].state == state

    def diagnosed(self, levels, name, words):
        """Whether a recent /diagnostics status of ``name`` has one of ``levels`` and ``words``."""
        levels = levels if isinstance(levels, tuple) else (levels,)
        return any(s.level in levels and s.name.endswith(name) and words in s.message
                   for d in self.diags[-3:] for s in d.status)

    def wait(self, predicate, timeout=3.0):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            time.sleep(0.002)
        return predicate()

    def _spin(self):
        # until close() asks: an executor shut down from another thread while it waits
        # destroys the guard condition its wait is using
        while self.spinning:
            with self._spinning:
                self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        if self.node.can is not None:
            self.node.trigger_shutdown()
        self.spinning = False
        self.thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.client.destroy_node()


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


def test_the_drives_follow_commands_through_the_can_process(bridge):
    bridge.up()
    pid = bridge.node.can.proc.pid
    assert bridge.node.can.proc.poll() is None
    q0 = bridge.capture()
    target = q0 + np.array([0.05, -0.05, 0.02])
    bridge.stream(lambda k: target, 30)   # as the kinematics node does at its rate
    assert bridge.reaches(target)
    msg = bridge.states[-1]
    assert len(msg.effort) == 3 and len(msg.velocity) == 3
    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    assert abs(stamp - time.time()) < 0.5
    assert bridge.told(BridgeState.FOLLOWING)
    # OK, or WARN once the watchdog has seen the stream end
    assert bridge.wait(lambda: bridge.diagnosed((DiagnosticStatus.OK, DiagnosticStatus.WARN),
                                                'drive 2', 'OPERATION ENABLED'), 2.0)
    bridge_status = next(s for s in bridge.diags[-1].status if s.name.endswith('bridge'))
    values = {kv.key: kv.value for kv in bridge_status.values}
    assert values['can_process'] == f'pid {pid}' and values['simulated'] == 'True'
    assert int(values['cycles']) > 0
    # the goodbye ends the CAN process cleanly
    can = bridge.node.can
    assert bridge.node.trigger_shutdown() == SUCCESS
    assert can.proc.returncode == 0
    assert bridge.wait(lambda: bridge.told(BridgeState.UNCONFIGURED), 2.0)


def rest_to_rest(q0, duration=1.5, amplitude=(2.0, -1.5, 0.5), step=0.01):
    """A (1 - cos) winch motion from q0: times, angles, velocities."""
    t = np.arange(0.0, duration + 1e-9, step)
    w = np.pi / duration
    q = q0 + 0.5 * np.asarray(amplitude) * (1 - np.cos(w * t))[:, None]
    qd = 0.5 * np.asarray(amplitude) * w * np.sin(w * t)[:, None]
    qd[0] = qd[-1] = 0.0
    return t, q, qd


def test_a_trajectory_sent_through_the_action_is_played_to_its_end(bridge):
    from cdpc_ros.client.winch_trajectory import play

    bridge.up()
    bridge.no_streaming()
    q0 = bridge.angles()
    t, q, qd = rest_to_rest(q0)
    client = rclpy.create_node('trajectory_client')
    try:
        before = time.time()
        done = play(client, t, q, qd)
        after = time.time()
    finally:
        client.destroy_node()
    assert done.accepted and done.success, done
    assert done.played == pytest.approx(1.5)
    # started after it was sent, and its whole 1.5 s played before the result came
    assert before < done.start and done.start + done.played <= after + 0.02
    assert any(m.state == BridgeState.PLAYING for m in bridge.bridge_states)
    assert bridge.wait(lambda: bridge.told(BridgeState.READY), 2.0)
    # measured at the drives: the winches went where the trajectory ends, and passed its middle
    assert bridge.wait(lambda: np.allclose(bridge.angles(), q[-1], atol=2e-4), 2.0)
    seen = np.array([joint_positions(m, WINCH_NAMES) for m in bridge.states])
    middle = q[len(q) // 2]
    assert np.min(np.max(np.abs(seen - middle), axis=1)) < 0.05


def test_a_refused_trajectory_answers_why_and_moves_nothing(bridge):
    from cdpc_ros.client.winch_trajectory import play

    bridge.up()
    bridge.no_streaming()
    q0 = bridge.angles()
    t, q, qd = rest_to_rest(q0)
    client = rclpy.create_node('trajectory_client')
    try:
        done = play(client, t, q + np.array([0.5, 0.0, 0.0]), qd)
        later = play(client, t[:2], np.array([q0, q0]), np.zeros((2, 3)) + [1e3, 0.0, 0.0])
    finally:
        client.destroy_node()
    assert not done.accepted and not done.success
    assert 'starts 0.5 rad from the drives' in done.message
    assert not later.accepted and later.message.startswith('refused')
    time.sleep(0.2)
    assert np.allclose(bridge.angles(), q0, atol=2e-4)
    assert not any(m.state == BridgeState.PLAYING for m in bridge.bridge_states)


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
    assert bridge.reaches(target)
    assert bridge.node.mode == 'run' and bridge.node._command_thread.is_alive()


def test_deactivate_then_activate_follows_again(bridge):
    bridge.up()
    assert bridge.node.trigger_deactivate() == SUCCESS
    assert bridge.wait(lambda: bridge.told(BridgeState.INACTIVE), 2.0)
    assert bridge.node.trigger_activate() == SUCCESS, bridge.node.state['reason']
    q0 = bridge.capture()
    target = q0 + np.array([0.01, 0.01, -0.01])
    bridge.stream(lambda k: target, 30)
    assert bridge.reaches(target)


def test_estop_on_the_topic_quick_stops_and_recover_needs_its_release(bridge):
    bridge.up()
    bridge.pub_estop.publish(Bool(data=True))
    assert bridge.wait(lambda: bridge.told(BridgeState.STOPPED), 2.0)
    assert 'emergency stop' in bridge.bridge_states[-1].reason
    res = bridge.call('recover')
    assert not res.success and 'emergency stop' in res.message
    assert not bridge.call('enable').success
    bridge.pub_estop.publish(Bool(data=False))
    assert bridge.wait(lambda: bridge.call('recover').success, 3.0)
    assert bridge.wait(lambda: bridge.told(BridgeState.READY), 2.0)


def test_an_estop_sent_before_configure_holds_after_it(bridge):
    bridge.pub_estop.publish(Bool(data=True))
    assert bridge.wait(lambda: bridge.node.estop, 2.0)
    bridge.up()
    assert bridge.wait(lambda: bridge.told(BridgeState.STOPPED), 2.0)
    assert 'emergency stop' in bridge.bridge_states[-1].reason


def test_the_watchdog_shows_in_the_state_and_the_diagnostics(bridge):
    bridge.up()
    q = bridge.capture()
    bridge.stream(lambda k: q + 0.002 * k, 40)            # a moving command stream that stops
    assert bridge.wait(lambda: bridge.bridge_states[-1].watchdog, 2.0)
    assert bridge.wait(lambda: bridge.diagnosed(DiagnosticStatus.WARN, 'bridge', 'run'), 2.0)


def test_a_stream_that_does_not_start_at_the_drives_is_told(bridge):
    bridge.up()
    q = bridge.angles()
    bridge.stream(lambda k: q + 0.5, 20)
    assert bridge.wait(lambda: bridge.told(BridgeState.READY)
                       and 'starts at the drives' in bridge.bridge_states[-1].reason, 2.0)
    assert np.allclose(bridge.angles(), q, atol=1e-9)
    bridge.capture(q)
    assert bridge.wait(lambda: bridge.told(BridgeState.FOLLOWING), 2.0)


def test_a_jump_halts_and_the_services_enable_and_halt(bridge):
    bridge.up()
    q = bridge.capture()
    bridge.command(q + np.array([8.0, 0.0, 0.0]))
    assert bridge.wait(lambda: bridge.told(BridgeState.HALTED), 2.0)
    assert 'jumps' in bridge.bridge_states[-1].reason
    time.sleep(0.2)
    assert np.allclose(bridge.angles(), q, atol=1e-3)
    assert bridge.call('enable').success
    bridge.capture(q)
    res = bridge.call('halt')
    assert res.success and 'stopping' in res.message
    assert bridge.wait(lambda: bridge.told(BridgeState.HALTED), 2.0)
    assert bridge.call('enable').success


def test_a_second_publisher_on_the_command_topic_halts(bridge):
    bridge.up()
    bridge.capture()
    other = rclpy.create_node('second_commander')
    try:
        other.create_publisher(JointState, 'cdpc/motor_commands', CONTROL_QOS)
        assert bridge.wait(lambda: bridge.told(BridgeState.HALTED), 3.0)
        reason = bridge.bridge_states[-1].reason
        assert '2 publishers' in reason and 'second_commander' in reason
    finally:
        other.destroy_node()


def test_what_the_can_process_takes_at_configure_is_refused_while_configured(bridge):
    """A change that could only take effect at the next configure is refused until cleanup."""
    bridge.up()
    for name, value in (('jump_tolerance', 5.0), ('max_lag', 1.0), ('command_timeout', 0.5),
                        ('drives.sign', [1, -1, 1]), ('master.consumer_time', 0.5),
                        ('can.channel', 'other')):
        res = bridge.node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and 'taken when the bridge configures' in res.reason, name
    assert bridge.node.get_parameter('jump_tolerance').value == 1.5
    assert bridge.node.trigger_deactivate() == SUCCESS
    res = bridge.node.set_parameters([Parameter('jump_tolerance', value=2.0)])[0]
    assert not res.successful and 'clean it up first' in res.reason
    # read for each trajectory: taken at once, configured or not
    assert bridge.node.set_parameters([Parameter('planner_timeout', value=2.0)])[0].successful
    assert bridge.node.trigger_cleanup() == SUCCESS
    assert bridge.node.set_parameters([Parameter('jump_tolerance', value=2.0)])[0].successful
    res = bridge.node.set_parameters([Parameter('drives.sign', value=[5, 5, 5])])[0]
    assert not res.successful and 'sign must be 1 or -1' in res.reason
    # the next configure hands the CAN process the value set
    assert bridge.node.trigger_configure() == SUCCESS
    assert bridge.node._values()[2].jump_tolerance == 2.0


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
            raise DriveConfigError(b.node.state['reason'])
        finally:
            b.close()


def test_socketcan_absent_fails_clearly_then_virtual_configures():
    b = Bridge(**{'can.interface': 'socketcan', 'simulate_drives': False})
    try:
        assert b.node.trigger_configure() == FAILURE
        reason = b.node.state['reason']
        assert 'SocketCAN' in reason or 'can0' in reason
        assert b.node.can is None               # no CAN process left behind
        b.node.set_parameters([Parameter('can.interface', value='virtual'),
                               Parameter('simulate_drives', value=True)])
        assert b.node.trigger_configure() == SUCCESS
        assert b.node.trigger_activate() == SUCCESS
    finally:
        b.close()


def test_every_invalid_lifecycle_transition_is_refused_in_every_state(bridge):
    """rclpy#1209: a transition the state does not allow must not end the process."""
    node = bridge.client
    change = node.create_client(ChangeState, 'motor_bridge/change_state')
    get = node.create_client(GetState, 'motor_bridge/get_state')
    assert change.wait_for_service(timeout_sec=5.0)

    def call(client, req):
        future = client.call_async(req)
        assert bridge.wait(future.done, 20.0)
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
    assert bridge.node.mode == 'run'
    refuse_all_but({T.TRANSITION_DEACTIVATE, T.TRANSITION_ACTIVE_SHUTDOWN})
    assert bridge.wait(lambda: bridge.diagnosed((DiagnosticStatus.OK, DiagnosticStatus.WARN),
                                                'drive 1', 'OPERATION ENABLED'), 2.0)
    assert call(change, ChangeState.Request(
        transition=Transition(id=T.TRANSITION_ACTIVE_SHUTDOWN))).success
    assert state() == 'finalized'
    refuse_all_but(set())
