# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""kinematics_node as a separate process: motions, actions, refusals, fuzz, and the drives.

The test client plays an ideal motor bridge: it publishes cdpc/bridge_state and echoes every
motor command as the measured winch state (stamped now); the node is told to trust it
(``bridge_node``). The findings of the "no motion that nobody planned" issue are reproduced.
"""

import math
import time

from action_msgs.msg import GoalStatus
from cdpc_interfaces.action import MoveTo as MoveToAction, PickAndPlace as PickAndPlaceAction
from cdpc_interfaces.msg import BridgeState, MotionStatus
from cdpc_interfaces.srv import MoveTo, PickAndPlace
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from helpers.ros_fixtures import running_nodes, set_parameter
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from cdpc_ros.ros.conversions import (joint_positions, joint_state, pose_theta, stamp_seconds,
                                      WINCH_NAMES)
from cdpc_ros.client.calls import call as _call, spin_until
from cdpc_ros.model import forward as fwd
from cdpc_ros.model import kinematics as kin
from cdpc_ros.model.statics import stable_equilibrium, tension_margin
from cdpc_ros.ros.qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS

#: a deep reader queue, so that the test sees every sample even when its spin falls behind
DEEP_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
NAN = math.nan


#: How long a test waits for a move_to or pick_and_place answer (s): the node may take its
#: plan_check_timeout (30 s) to plan and check a request; a test that gave up sooner would leave
#: the motion it asked for running into the next test.
PLAN_CALL_TIMEOUT = 40.0


def call(node, client, request, timeout=PLAN_CALL_TIMEOUT):
    """cdpc_ros.client.launching.call with the planning services' timeout."""
    return _call(node, client, request, timeout)


class Harness:
    """Client side: records the node's topics and plays an ideal motor bridge."""

    def __init__(self, node, crane):
        self.node, self.crane = node, crane
        self.msgs = {k: [] for k in ('cmd', 'lengths', 'pose', 'status', 'estimate', 'markers',
                                     'diag')}
        self.echo = True            # the measured angles are the commands
        self.offset = np.zeros(3)
        self.pub_winch = node.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
        self.pub_estop = node.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        self.pub_bridge = node.create_publisher(BridgeState, 'cdpc/bridge_state', LATCHED_QOS)
        for key, kind, topic, qos in (('cmd', JointState, 'cdpc/motor_commands', DEEP_QOS),
                                      ('lengths', JointState, 'cdpc/cable_lengths', DEEP_QOS),
                                      ('pose', PoseStamped, 'cdpc/platform_pose', DEEP_QOS),
                                      ('status', MotionStatus, 'cdpc/motion_status', LATCHED_QOS),
                                      ('estimate', PointStamped, 'cdpc/payload_estimate',
                                       DEEP_QOS),
                                      ('markers', MarkerArray, 'cdpc/markers', LATCHED_QOS),
                                      ('diag', DiagnosticArray, '/diagnostics', 10)):
            node.create_subscription(kind, topic, self._store(key), qos)
        self.move = node.create_client(MoveTo, 'cdpc/move_to')
        self.pick = node.create_client(PickAndPlace, 'cdpc/pick_and_place')
        self.params = node.create_client(SetParameters, 'kinematics/set_parameters')
        self.move_action = ActionClient(node, MoveToAction, 'cdpc/move_to')
        self.pick_action = ActionClient(node, PickAndPlaceAction, 'cdpc/pick_and_place')

    def _store(self, key):
        def cb(msg):
            self.msgs[key].append(msg)
            if key == 'cmd' and self.echo:
                self.winch(joint_positions(msg, WINCH_NAMES) + self.offset)
        return cb

    def winch(self, q, publisher=None):
        (publisher or self.pub_winch).publish(joint_state(
            self.node.get_clock().now().to_msg(), WINCH_NAMES, q))

    def bridge(self, state, reason=''):
        self.pub_bridge.publish(BridgeState(state=state, reason=reason))

    def status(self):
        return self.msgs['status'][-1] if self.msgs['status'] else None

    def spin(self, seconds):
        spin_until(self.node, lambda: False, seconds)

    def wait_state(self, states, timeout, detail=''):
        return spin_until(self.node, lambda: self.status() is not None and self.status().state
                          in states and detail in self.status().detail, timeout)

    def set(self, name, value):
        return set_parameter(self.node, self.params, name, value)

    def final_command(self):
        return joint_positions(self.msgs['cmd'][-1], WINCH_NAMES)

    def payload(self):
        """Payload point of the last command, by the forward model (an independent solve)."""
        return fwd.forward_kinematics(self.crane, self.final_command(),
                                      self.mass).end_effector

    mass = 0.0


@pytest.fixture(scope='module')
def harness(tmp_path_factory, crane):
    with running_nodes(tmp_path_factory.mktemp('kin'), ('kinematics_node', [
            '-p', 'bridge_node:=cdpc_test_client'])) as (node, procs):
        h = Harness(node, crane)
        h.proc = procs[0]
        h.bridge(BridgeState.FOLLOWING)
        h.q0 = kin.inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
        # no winch state, no commands: it waits and says so
        assert h.wait_state(('waiting',), 20.0), h.proc.output()
        h.spin(1.0)
        assert not h.msgs['cmd'] and 'waiting for winch states' in h.status().detail
        h.echo = False
        deadline = time.monotonic() + 10.0
        while not h.msgs['cmd'] and time.monotonic() < deadline:
            h.winch(h.q0)
            h.spin(0.01)
        h.echo = True
        assert h.msgs['cmd'], h.proc.output()
        assert np.allclose(h.final_command(), h.q0, atol=1e-9)   # starts from the measured
        assert h.move.wait_for_service(timeout_sec=10.0)
        assert h.move_action.wait_for_server(timeout_sec=10.0)
        assert h.wait_state(('idle',), 5.0)
        yield h


def _move(h, target, mass, timeout=30.0):
    start = len(h.msgs['cmd'])
    res = call(h.node, h.move, MoveTo.Request(target=Point(x=target[0], y=target[1]),
                                              payload_mass=mass, platform_height=NAN))
    assert res.accepted, res.message
    h.mass = mass
    assert h.wait_state(('moving',), 5.0)
    assert h.wait_state(('idle',), res.duration + timeout, 'done'), h.status()
    h.spin(0.3)                               # a few cycles at rest
    return res, h.msgs['cmd'][start:]


def _check_commands(crane, cmds):
    """The commands' velocities, and their steps, within the winch limit.

    A step is at most the slew rate (0.9 winches.max_velocity) over LATE_CYCLE_REACH control
    periods (200 Hz here): a late cycle of the loaded harness moves that far, no farther.
    """
    from cdpc_ros.planning.controller import LATE_CYCLE_REACH

    q = np.array([joint_positions(m, WINCH_NAMES) for m in cmds])
    qd = np.array([m.velocity for m in cmds])
    assert np.max(np.abs(qd)) <= crane.winch_max_velocity + 1e-9
    assert np.max(np.abs(np.diff(q, axis=0))) <= \
        LATE_CYCLE_REACH * 0.9 * crane.winch_max_velocity / 200 + 1e-9
    return q


def test_move_to_exact_lands_within_0_1_mm(harness, crane):
    res, cmds = _move(harness, (0.3, 1.0), 5.0)
    q = _check_commands(crane, cmds)
    fk = fwd.forward_kinematics(crane, q[-1], 5.0)
    err = np.linalg.norm(fk.end_effector - [0.3, 1.0])
    assert err < 1e-4, err
    assert res.platform_target.x == pytest.approx(fk.p[0], abs=1e-6)
    assert res.theta == pytest.approx(fk.theta, abs=1e-6)
    est = harness.msgs['estimate'][-1].point
    assert math.hypot(est.x - 0.3, est.y - 1.0) < 1e-4
    assert pose_theta(harness.msgs['pose'][-1].pose) == pytest.approx(fk.theta, abs=1e-6)


def test_every_sample_of_a_move_stays_in_the_workspace(harness, crane):
    n = len(harness.msgs['pose'])
    _move(harness, (-0.3, 1.1), 5.0)
    poses = harness.msgs['pose'][n:]
    assert len(poses) > 100
    for msg in poses[::10]:
        eq = stable_equilibrium(crane, (msg.pose.position.x, msg.pose.position.y), 5.0)
        assert tension_margin(crane, eq.tensions)[1]


def test_compensation_none_leaves_a_larger_error(harness, crane):
    assert harness.set('compensation', 'none').successful
    assert harness.set('goal_tolerance', 0.05).successful
    try:
        _move(harness, (-0.4, 0.9), 5.0)
        err_none = np.linalg.norm(harness.payload() - [-0.4, 0.9])
    finally:
        assert harness.set('compensation', 'exact').successful
        assert harness.set('goal_tolerance', 0.002).successful
    _move(harness, (-0.4, 0.9), 5.0)
    err_exact = np.linalg.norm(harness.payload() - [-0.4, 0.9])
    print(f'final payload error: exact {err_exact * 1e3:.4f} mm, none {err_none * 1e3:.3f} mm')
    assert err_exact < 1e-4
    assert err_none > 10 * err_exact and err_none > 1e-3


@pytest.mark.parametrize('name, value, words', [
    ('compensation', 'guess', 'compensation must be one of'),
    ('sway_shaping', 'zzv', 'sway_shaping must be one of'),
    ('travel_height', math.inf, 'travel_height must be finite'),
])
def test_bad_parameters_are_refused(harness, name, value, words):
    res = harness.set(name, value)
    assert not res.successful and words in res.reason


def test_pick_and_place_cycle_and_busy_refusal(harness, crane):
    pick = PickAndPlace.Request(pick=Point(x=-0.5, y=0.6), place=Point(x=0.5, y=0.8),
                                payload_mass=5.0, clearance=0.0)
    start = len(harness.msgs['status'])
    res = call(harness.node, harness.pick, pick)
    assert res.accepted, res.message
    harness.mass = 5.0
    busy = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                           payload_mass=0.0,
                                                           platform_height=NAN))
    assert not busy.accepted and 'busy' in busy.message
    # the latched status may still be the last motion's 'idle: done' until the first of this
    # one arrives: wait for it to move first
    assert harness.wait_state(('moving',), 5.0)
    assert harness.wait_state(('idle',), res.duration + 30.0, 'done')
    details = {m.detail for m in harness.msgs['status'][start:]}
    for phase in ('traverse to pick', 'lower to pick', 'wait at pick', 'take up the payload',
                  'lift the payload', 'traverse to place', 'lower to place'):
        assert phase in details, details
    assert np.linalg.norm(harness.payload() - [0.5, 0.8]) < 1e-4


def test_estop_aborts_at_once_and_refuses_until_released(harness):
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=-0.6, y=1.2),
                                                          payload_mass=5.0, platform_height=NAN))
    assert res.accepted, res.message
    harness.spin(0.3)
    harness.pub_estop.publish(Bool(data=True))
    try:
        assert harness.wait_state(('aborted',), 2.0, 'emergency stop')
        aborted = stamp_seconds(harness.status().header.stamp)
        harness.spin(0.5)
        # the commands stamped after the abort (a loaded harness reads the ones sent before it
        # late: their count at the abort's arrival says nothing)
        held = [joint_positions(m, WINCH_NAMES) for m in harness.msgs['cmd']
                if stamp_seconds(m.header.stamp) > aborted]
        assert len(held) > 10 and np.ptp(np.array(held), axis=0).max() < 1e-12   # it holds
        refused = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                                  payload_mass=0.0,
                                                                  platform_height=NAN))
        assert not refused.accepted and 'emergency stop' in refused.message
    finally:        # the tests after this one need the stop released
        harness.pub_estop.publish(Bool(data=False))
    assert harness.wait_state(('idle',), 2.0)


@pytest.mark.parametrize('fields, words', [
    (dict(target=Point(x=NAN, y=1.0), payload_mass=1.0), 'target x must be finite'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=-1.0), 'payload mass must be >= 0'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=99.0), 'exceeds the rating'),
    (dict(target=Point(x=4.0, y=1.0), payload_mass=1.0), 'outside the frame'),
    (dict(target=Point(x=0.0, y=2.8), payload_mass=1.0), 'above the hoist point'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=1.0, platform_height=3.5), 'outside the frame'),
])
def test_bad_move_requests_are_refused(harness, fields, words):
    fields.setdefault('platform_height', NAN)
    res = call(harness.node, harness.move, MoveTo.Request(**fields))
    assert not res.accepted and words in res.message, res.message


POOL = [NAN, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300, 1e-300]


def _v(rng, low, high):
    return float(rng.choice(POOL)) if rng.random() < 0.4 else float(rng.uniform(low, high))


def _bad_number(name, v, low=None, high=None):
    """The refusal a value must get ('' if the simple rules find nothing wrong)."""
    if not math.isfinite(v):
        return f'{name} must be finite'
    if low is not None and v < low:
        return f'{name} must be >= 0'
    if high is not None and v > high:
        return 'exceeds the rating'
    return ''


def test_fuzz_1000_requests_each(harness, crane):
    """Malformed numbers are refused, each naming its field; what is accepted was valid.

    An accepted request is stopped at once (estop) so that the next one is judged on its own
    merits, not refused as busy.
    """
    rng = np.random.default_rng(7)
    refused = accepted = 0
    for k in range(2000):
        if k % 2 == 0:
            x, y, m, py = _v(rng, -1.5, 1.5), _v(rng, -1, 3.5), _v(rng, -1, 15), _v(rng, 0, 3.5)
            req, client = MoveTo.Request(target=Point(x=x, y=y), payload_mass=m,
                                         platform_height=py), harness.move
            must = (_bad_number('target x', x) or _bad_number('target y', y)
                    or _bad_number('payload mass', m, 0.0, crane.max_payload)
                    or ('' if math.isnan(py) else _bad_number('platform height', py)))
        else:
            v = [_v(rng, -1.5, 1.5), _v(rng, -1, 3), _v(rng, -1.5, 1.5), _v(rng, -1, 3)]
            m, c = _v(rng, -1, 15), _v(rng, -1, 2)
            req, client = PickAndPlace.Request(pick=Point(x=v[0], y=v[1]),
                                               place=Point(x=v[2], y=v[3]), payload_mass=m,
                                               clearance=c), harness.pick
            names = ('pick x', 'pick y', 'place x', 'place y')
            must = next((b for b in (_bad_number(n, x) for n, x in zip(names, v)) if b), '') \
                or _bad_number('clearance', c) \
                or _bad_number('payload mass', m, 0.0, crane.max_payload)
        res = call(harness.node, client, req, timeout=30.0)
        if must:
            assert not res.accepted and must in res.message, (req, res.message, must)
        if res.accepted:
            accepted += 1
            harness.pub_estop.publish(Bool(data=True))
            assert harness.wait_state(('aborted',), 2.0)
            harness.pub_estop.publish(Bool(data=False))
            assert harness.wait_state(('idle',), 2.0)
        else:
            assert res.message and 'busy' not in res.message, res.message
            refused += 1
    assert refused + accepted == 2000 and harness.proc.alive()
    print(f'fuzz: {accepted} accepted, {refused} refused with a reason')
    _move(harness, (0.0, 1.0), 2.0)


def test_markers_show_the_crane(harness):
    harness.spin(0.3)
    markers = harness.msgs['markers'][-1].markers
    assert len(markers) == 5
    assert len(markers[1].points) == 6   # three cables A_i - B_i


def _send(h, client, goal, feedback=None):
    future = client.send_goal_async(goal, feedback_callback=feedback)
    assert spin_until(h.node, future.done, 30.0)
    return future.result()


def _result(h, handle, timeout=60.0):
    future = handle.get_result_async()
    assert spin_until(h.node, future.done, timeout)
    return future.result()


def test_move_to_action_feedback_and_result(harness, crane):
    feedback = []
    goal = MoveToAction.Goal(target=Point(x=0.35, y=1.05), payload_mass=5.0, platform_height=NAN)
    handle = _send(harness, harness.move_action, goal, lambda m: feedback.append(
        (time.monotonic(), m.feedback)))
    assert handle.accepted
    harness.mass = 5.0
    # while it runs: a second goal and a service call are refused as busy
    second = _send(harness, harness.pick_action, PickAndPlaceAction.Goal(
        pick=Point(x=0.0, y=0.8), place=Point(x=0.2, y=0.8), payload_mass=1.0))
    assert not second.accepted
    busy = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                           platform_height=NAN))
    assert not busy.accepted and 'busy' in busy.message
    res = _result(harness, handle)
    assert res.status == GoalStatus.STATUS_SUCCEEDED and res.result.success
    assert res.result.error < 2e-3
    assert math.hypot(res.result.final_payload.x - 0.35, res.result.final_payload.y - 1.05) < 2e-3
    t = np.array([f[0] for f in feedback])
    assert len(t) > 10 and np.median(np.diff(t)) <= 0.11          # at least 10 Hz
    progress = [f[1].progress for f in feedback]
    assert progress == sorted(progress)
    # a shaped move that travels and changes the hoist: up first or down last (motion.corner)
    phases = [f[1].phase for f in feedback]
    order = ('hoist', 'traverse', 'settling on the target') if 'hoist' in phases else \
        ('traverse', 'lower', 'settling on the target')
    assert set(phases) <= set(order) and 'traverse' in phases, phases
    assert [order.index(p) for p in phases] == sorted(order.index(p) for p in phases)
    assert all(f[1].payload.y > 0.5 for f in feedback)


def test_an_action_goal_the_planner_refuses_is_rejected(harness):
    handle = _send(harness, harness.move_action, MoveToAction.Goal(
        target=Point(x=4.0, y=1.0), payload_mass=1.0, platform_height=NAN))
    assert not handle.accepted
    harness.spin(0.2)
    assert 'move_to goal rejected' in harness.proc.output() and 'outside the frame' in \
        harness.proc.output()


def test_cancel_stops_where_it_is_jerk_limited(harness, crane):
    n = len(harness.msgs['cmd'])
    handle = _send(harness, harness.pick_action, PickAndPlaceAction.Goal(
        pick=Point(x=0.4, y=0.7), place=Point(x=-0.4, y=0.9), payload_mass=2.0))
    assert handle.accepted
    harness.spin(2.5)
    cancel = handle.cancel_goal_async()
    assert spin_until(harness.node, cancel.done, 5.0)
    res = _result(harness, handle)
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success and res.result.message == 'canceled'
    assert harness.wait_state(('idle',), 5.0, 'canceled')
    harness.spin(0.3)
    cmds = harness.msgs['cmd'][n:]
    q = _check_commands(crane, cmds)
    assert np.allclose(q[-1], q[-20])                                # at rest
    # each command is the plan sampled at its own stamp, so the second divided difference of
    # three of them equals q'' somewhere between them (mean value theorem), whatever the loop's
    # timing: a stall of the loop cannot make it exceed the acceleration limit, a stop that
    # jumps would. Samples >= 10 ms apart, so the stamps' microseconds do not matter.
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in cmds])
    keep = [0]
    for i in range(1, len(stamps)):
        if stamps[i] - stamps[keep[-1]] >= 0.01:
            keep.append(i)
    t, qk = stamps[keep], q[keep]
    h = np.diff(t)[:, None]
    a = 2.0 * (np.diff(qk[1:], axis=0) / h[1:] - np.diff(qk[:-1], axis=0) / h[:-1]) \
        / (h[1:] + h[:-1])
    assert len(a) > 100
    assert np.max(np.abs(a)) <= 1.02 * crane.winch_max_acceleration, np.max(np.abs(a))


def test_estop_aborts_an_action_goal(harness):
    handle = _send(harness, harness.move_action, MoveToAction.Goal(
        target=Point(x=-0.3, y=1.0), payload_mass=0.0, platform_height=NAN))
    assert handle.accepted
    harness.spin(0.5)
    harness.pub_estop.publish(Bool(data=True))
    res = _result(harness, handle)
    harness.pub_estop.publish(Bool(data=False))
    assert res.status == GoalStatus.STATUS_ABORTED and res.result.message == 'emergency stop'
    assert harness.wait_state(('idle',), 3.0)


def test_goals_only_while_the_bridge_follows(harness):
    """A goal while the bridge holds; the bridge halting during a goal."""
    harness.bridge(BridgeState.HALTED, 'halted: jump')
    harness.spin(0.3)
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                          platform_height=NAN))
    assert not res.accepted and 'does not follow' in res.message
    harness.bridge(BridgeState.FOLLOWING)
    harness.spin(0.3)
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.3, y=1.1),
                                                          platform_height=NAN))
    assert res.accepted, res.message
    harness.spin(0.5)
    harness.bridge(BridgeState.STOPPED, 'quick stop: drive 2: EMCY 0x2310')
    assert harness.wait_state(('aborted',), 2.0, 'stopped following')
    assert 'EMCY 0x2310' in harness.status().detail
    harness.bridge(BridgeState.FOLLOWING)
    harness.spin(0.3)


def test_a_bridge_waiting_for_a_stream_at_the_drives_is_met_there(harness, crane):
    """The drives were recovered somewhere else; the stream restarts there."""
    harness.echo = False
    moved = harness.final_command() + np.array([0.4, -0.3, 0.2])
    harness.bridge(BridgeState.READY, 'waiting for a command stream that starts at the drives')
    for _ in range(50):
        harness.winch(moved)
        harness.spin(0.01)
    harness.echo = True
    assert harness.wait_state(('idle',), 5.0, 'measured')
    harness.spin(0.2)
    assert np.allclose(harness.final_command(), moved, atol=1e-9)
    harness.bridge(BridgeState.FOLLOWING)
    _move(harness, (0.0, 1.0), 0.0)


def test_winch_states_from_another_node_are_not_trusted(harness):
    """A fake winch state from another process."""
    other = harness.node.__class__('fake_bridge', context=harness.node.context)
    try:
        fake = other.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
        harness.spin(1.0)
        harness.winch(harness.final_command() + 3.0, fake)
        harness.spin(1.0)
        assert 'trusted only from' in harness.proc.output()
        assert np.linalg.norm(np.array([harness.msgs['estimate'][-1].point.x,
                                        harness.msgs['estimate'][-1].point.y])
                              - harness.payload()) < 1e-6
    finally:
        other.destroy_node()
    harness.spin(1.0)


def test_a_bridge_state_from_another_node_stops_the_following(harness):
    """An impostor on cdpc/bridge_state: no state is trusted while two nodes publish it."""
    other = harness.node.__class__('fake_bridge', context=harness.node.context)
    try:
        fake = other.create_publisher(BridgeState, 'cdpc/bridge_state', LATCHED_QOS)
        harness.spin(1.0)
        res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.2, y=1.1),
                                                              platform_height=NAN))
        assert res.accepted, res.message
        harness.spin(0.3)
        fake.publish(BridgeState(state=BridgeState.FOLLOWING))
        assert harness.wait_state(('aborted',), 8.0, 'fake_bridge'), harness.status()
        res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                              platform_height=NAN))
        assert not res.accepted and 'trusted only from' in res.message, res.message
    finally:
        other.destroy_node()
    harness.spin(1.0)
    harness.bridge(BridgeState.FOLLOWING)    # the bridge's next state (it repeats it)
    harness.spin(0.3)
    _move(harness, (0.0, 1.0), 0.0)


def test_winch_state_garbage_is_flagged_and_the_loop_keeps_its_rate(harness):
    """+-30 rad noise at 1 kHz from the trusted publisher for 2 s."""
    rng = np.random.default_rng(3)
    n = len(harness.msgs['cmd'])
    t_end = time.monotonic() + 2.0
    base = harness.final_command()
    while time.monotonic() < t_end:
        harness.winch(base + rng.uniform(-30.0, 30.0, 3))
        harness.spin(0.001)
    harness.spin(1.5)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                       for m in harness.msgs['cmd'][n:]])
    gaps = np.diff(stamps)
    # the stall this guards against was 341 ms and lasted as long as the garbage did; tens of
    # ms are the scheduler of a loaded 2-core machine
    assert np.max(gaps) < 0.2, np.max(gaps)
    assert len(stamps) > 0.5 * 3.5 / 0.005                           # the 200 Hz loop ran
    diag = {kv.key: kv.value for d in harness.msgs['diag'][-3:] for s in d.status
            if s.name == 'kinematics: motion' for kv in s.values}
    assert int(diag['winch_states_flagged']) > 100
    assert 'jumps' in diag['last_flagged']
    _move(harness, (0.1, 1.0), 0.0)


@pytest.mark.parametrize('override, words', [
    ('home:=[1.0]', 'home must be a payload point [x, y] (m), got [1.0]'),
    ('trajectory.max_velocity:=[0.5, 0.0, 0.1]', 'trajectory.max_velocity must be three positive'),
])
def test_a_bad_start_value_stops_the_node_with_the_reason(override, words):
    """A start value the node cannot use (home:=[1.0]) stops it with the reason, not a failing
    cycle every second."""
    import subprocess

    from helpers.ros_fixtures import CONFIG

    from cdpc_ros.client.launching import executable

    bad = subprocess.run([executable('kinematics_node'), '--ros-args', '--params-file', CONFIG,
                          '-p', override], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1, bad.stderr[-2000:]
    assert 'cannot start' in bad.stderr and words in bad.stderr, bad.stderr[-2000:]
    assert 'Traceback' not in bad.stderr
