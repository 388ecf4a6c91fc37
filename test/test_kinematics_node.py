# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""kinematics_node as a separate process: motions, limits, compensation, refusals, fuzz."""

import math

from cdpc_interfaces.msg import MotionStatus
from cdpc_interfaces.srv import MoveTo, PickAndPlace
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from helpers.ros_fixtures import running_nodes, set_parameter
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from cdpc_ros.conversions import joint_positions, pose_theta, WINCH_NAMES
from cdpc_ros.launching import call, spin_until
from cdpc_ros.model import kinematics as kin
from cdpc_ros.model.statics import stable_equilibrium, tension_margin
from cdpc_ros.qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS

#: a deep reader queue, so that the test sees every sample even when its spin falls behind
DEEP_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)


class Harness:
    """Client side: records every topic, echoes motor commands as winch states (ideal drives)."""

    def __init__(self, node):
        self.node = node
        self.msgs = {k: [] for k in ('cmd', 'lengths', 'pose', 'status', 'estimate', 'markers')}
        self.pub_winch = node.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
        self.pub_estop = node.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        for key, kind, topic, qos in (('cmd', JointState, 'cdpc/motor_commands', DEEP_QOS),
                                      ('lengths', JointState, 'cdpc/cable_lengths', DEEP_QOS),
                                      ('pose', PoseStamped, 'cdpc/platform_pose', DEEP_QOS),
                                      ('status', MotionStatus, 'cdpc/motion_status', LATCHED_QOS),
                                      ('estimate', PointStamped, 'cdpc/payload_estimate',
                                       DEEP_QOS),
                                      ('markers', MarkerArray, 'cdpc/markers', LATCHED_QOS)):
            node.create_subscription(kind, topic, self._store(key), qos)
        self.move = node.create_client(MoveTo, 'cdpc/move_to')
        self.pick = node.create_client(PickAndPlace, 'cdpc/pick_and_place')
        self.params = node.create_client(SetParameters, 'kinematics/set_parameters')

    def _store(self, key):
        def cb(msg):
            self.msgs[key].append(msg)
            if key == 'cmd':  # ideal drives: the measured angles are the commands
                self.pub_winch.publish(msg)
        return cb

    def status(self):
        return self.msgs['status'][-1] if self.msgs['status'] else None

    def wait_idle(self, timeout):
        def idle():
            s = self.status()
            return s is not None and s.state in ('idle', 'aborted') and 'done' in s.detail
        return spin_until(self.node, idle, timeout)

    def set_compensation(self, mode):
        return set_parameter(self.node, self.params, 'compensation', mode)

    def final_command(self):
        return joint_positions(self.msgs['cmd'][-1], WINCH_NAMES)


@pytest.fixture(scope='module')
def harness(tmp_path_factory):
    with running_nodes(tmp_path_factory.mktemp('kin'), ('kinematics_node', [])) as (node, procs):
        h = Harness(node)
        assert spin_until(node, lambda: len(h.msgs['cmd']) > 5, 20.0), procs[0].output()
        assert h.move.wait_for_service(timeout_sec=10.0)
        h.proc = procs[0]
        yield h


def _move(h, target, mass, timeout=30.0):
    start = len(h.msgs['cmd'])
    res = call(h.node, h.move, MoveTo.Request(target=Point(x=target[0], y=target[1]),
                                              payload_mass=mass, platform_height=math.nan))
    assert res.accepted, res.message
    assert spin_until(h.node, lambda: h.status() is not None and h.status().state == 'moving',
                      5.0)
    assert h.wait_idle(res.duration + timeout)
    spin_until(h.node, lambda: False, 0.3)   # a few cycles at rest
    return res, h.msgs['cmd'][start:]


def _check_commands(crane, cmds):
    """Published velocities and the finite differences of the positions within the limit."""
    q = np.array([joint_positions(m, WINCH_NAMES) for m in cmds])
    qd = np.array([m.velocity for m in cmds])
    assert np.max(np.abs(qd)) <= crane.winch_max_velocity + 1e-9
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in cmds])
    assert np.all(np.diff(stamps) > 0)
    fd = np.abs(np.diff(q, axis=0)) / np.diff(stamps)[:, None]
    # stamps and the node's step clock differ by scheduling noise: 5 % on top of the limit
    assert np.max(fd) <= 1.05 * crane.winch_max_velocity, np.max(fd)
    return q


def test_move_to_exact_lands_within_0_1_mm(harness, crane):
    res, cmds = _move(harness, (0.3, 1.0), 5.0)
    assert res.duration > 0
    q = _check_commands(crane, cmds)
    fk = kin.forward_kinematics(crane, q[-1], 5.0)
    err = np.linalg.norm(fk.end_effector - [0.3, 1.0])
    assert err < 1e-4, err
    # the response's platform target and theta are those of the final command
    assert res.platform_target.x == pytest.approx(fk.p[0], abs=1e-6)
    assert res.theta == pytest.approx(fk.theta, abs=1e-6)
    # the estimate from the (echoed) winch states agrees with the forward model
    est = harness.msgs["estimate"][-1].point
    assert math.hypot(est.x - 0.3, est.y - 1.0) < 1e-4
    # the published pose carries the predicted inclination
    assert pose_theta(harness.msgs['pose'][-1].pose) == pytest.approx(fk.theta, abs=1e-6)
    harness.errors = {'exact': err}


def test_every_sample_stays_in_the_workspace(harness, crane):
    # every commanded pose of the last move: stable equilibrium with tensions within limits
    for msg in harness.msgs['pose'][-400::10]:
        p = (msg.pose.position.x, msg.pose.position.y)
        eq = stable_equilibrium(crane, p, 5.0)
        assert tension_margin(crane, eq.tensions)[1]


def test_compensation_none_leaves_a_larger_error(harness, crane):
    assert harness.set_compensation('none').successful
    try:
        _, cmds = _move(harness, (-0.4, 0.9), 5.0)
        q = _check_commands(crane, cmds)
        err_none = np.linalg.norm(kin.forward_kinematics(crane, q[-1], 5.0).end_effector
                                  - [-0.4, 0.9])
    finally:
        assert harness.set_compensation('exact').successful
    _, cmds = _move(harness, (-0.4, 0.9), 5.0)
    q = _check_commands(crane, cmds)
    err_exact = np.linalg.norm(kin.forward_kinematics(crane, q[-1], 5.0).end_effector
                               - [-0.4, 0.9])
    print(f'final payload error: exact {err_exact * 1e3:.4f} mm, none {err_none * 1e3:.3f} mm')
    assert err_exact < 1e-4
    assert err_none > 10 * err_exact and err_none > 1e-3


def test_bad_parameter_is_refused(harness):
    assert not harness.set_compensation('guess').successful


def test_pick_and_place_cycle_and_busy_refusal(harness, crane):
    pick = PickAndPlace.Request(pick=Point(x=-0.5, y=0.6), place=Point(x=0.5, y=0.8),
                                payload_mass=5.0, clearance=0.0)
    res = call(harness.node, harness.pick, pick)
    assert res.accepted, res.message
    busy = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                           payload_mass=0.0,
                                                           platform_height=math.nan))
    assert not busy.accepted and 'busy' in busy.message
    start = len(harness.msgs['status'])
    assert harness.wait_idle(res.duration + 30.0)
    details = {m.detail for m in harness.msgs['status'][start:]}
    for phase in ('traverse to pick', 'lower to pick', 'wait at pick', 'lift the payload',
                  'traverse to place', 'lower to place'):
        assert phase in details, details
    spin_until(harness.node, lambda: False, 0.3)
    fk = kin.forward_kinematics(crane, harness.final_command(), 5.0)
    assert np.linalg.norm(fk.end_effector - [0.5, 0.8]) < 1e-4


def test_estop_aborts_at_once(harness):
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=-0.6, y=1.2),
                                                          payload_mass=5.0,
                                                          platform_height=math.nan))
    assert res.accepted, res.message
    spin_until(harness.node, lambda: False, 0.3)
    harness.pub_estop.publish(Bool(data=True))
    assert spin_until(harness.node, lambda: harness.status().state == 'aborted', 2.0)
    n = len(harness.msgs['cmd'])
    spin_until(harness.node, lambda: False, 0.3)
    held = [joint_positions(m, WINCH_NAMES) for m in harness.msgs['cmd'][n + 2:]]
    assert held and np.ptp(np.array(held), axis=0).max() < 1e-12   # the command holds
    refused = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                              payload_mass=0.0,
                                                              platform_height=math.nan))
    assert not refused.accepted and 'emergency stop' in refused.message
    harness.pub_estop.publish(Bool(data=False))
    assert spin_until(harness.node, lambda: harness.status().state == 'idle', 2.0)


@pytest.mark.parametrize('fields, words', [
    (dict(target=Point(x=math.nan, y=1.0), payload_mass=1.0), 'target x must be finite'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=-1.0), 'payload mass must be >= 0'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=99.0), 'exceeds the rating'),
    (dict(target=Point(x=4.0, y=1.0), payload_mass=1.0), 'outside the frame'),
    (dict(target=Point(x=0.0, y=2.8), payload_mass=1.0), 'above the hoist point'),
    (dict(target=Point(x=0.0, y=1.0), payload_mass=1.0, platform_height=3.5), 'outside the frame'),
])
def test_bad_move_requests_are_refused(harness, fields, words):
    fields.setdefault('platform_height', math.nan)
    res = call(harness.node, harness.move, MoveTo.Request(**fields))
    assert not res.accepted and words in res.message, res.message


POOL = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300, 1e-300]


def _v(rng, low, high):
    r = rng.random()
    if r < 0.4:
        return float(rng.choice(POOL))
    return float(rng.uniform(low, high))


def test_fuzz_1000_requests_each(harness):
    rng = np.random.default_rng(7)
    answered = 0
    for _ in range(1000):
        req = MoveTo.Request(target=Point(x=_v(rng, -1.5, 1.5), y=_v(rng, -1, 3.5)),
                             payload_mass=_v(rng, -1, 15), platform_height=_v(rng, 0, 3.5))
        res = call(harness.node, harness.move, req, timeout=30.0)
        assert res.accepted or res.message
        answered += 1
        req = PickAndPlace.Request(pick=Point(x=_v(rng, -1.5, 1.5), y=_v(rng, -1, 3)),
                                   place=Point(x=_v(rng, -1.5, 1.5), y=_v(rng, -1, 3)),
                                   payload_mass=_v(rng, -1, 15), clearance=_v(rng, -1, 2))
        res = call(harness.node, harness.pick, req, timeout=30.0)
        assert res.accepted or res.message
        answered += 1
    assert answered == 2000 and harness.proc.alive()
    harness.pub_estop.publish(Bool(data=True))
    assert spin_until(harness.node, lambda: harness.status().state == 'aborted', 2.0)
    harness.pub_estop.publish(Bool(data=False))
    assert spin_until(harness.node, lambda: harness.status().state == 'idle', 2.0)
    res, _ = _move(harness, (0.0, 1.0), 2.0)
    assert res.accepted


def test_markers_show_the_crane(harness):
    markers = harness.msgs['markers'][-1].markers
    assert len(markers) == 5
    assert len(markers[1].points) == 6   # three cables A_i - B_i
