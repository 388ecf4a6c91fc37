# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""kinematics_node as a separate process, with the motor bridge's: motions, actions, refusals.

The real motor bridge runs beside it (``motor_bridge_node``, its CAN process with simulated
drives on the mock backend), configured and activated by the test: every motion goes to it as
a whole trajectory and comes back as the drives' measured winch angles. The test client records
the node's topics; a fake publisher of its own plays an impostor where a test needs one.
"""

import math
import os
import threading
import time

from action_msgs.msg import GoalStatus
from cdpc_interfaces.action import MoveTo as MoveToAction, PickAndPlace as PickAndPlaceAction
from cdpc_interfaces.msg import BridgeState, MotionStatus
from cdpc_interfaces.srv import MoveTo, PickAndPlace
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from helpers.ros_fixtures import running_nodes, set_parameter
from helpers.sync_grid import grid_accelerations, sync_numbers
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from cdpc_ros.ros.conversions import joint_positions, pose_theta, stamp_seconds, WINCH_NAMES
from cdpc_ros.client.calls import call as _call, spin_until
from cdpc_ros.model import forward as fwd
from cdpc_ros.model.statics import stable_equilibrium, tension_margin
from cdpc_ros.ros.qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS, REQUESTS_QOS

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
    """Client side: records the node's topics (a recorder node spun by a thread of its own, so
    that it keeps up with them), talks to the node and the bridge."""

    def __init__(self, node, crane):
        self.node, self.crane = node, crane
        recorder = self.recorder = rclpy.create_node('cdpc_test_recorder')
        self.msgs = {k: [] for k in ('cmd', 'lengths', 'pose', 'status', 'estimate', 'markers',
                                     'diag', 'winch', 'bridge', 'mass')}
        self.pub_estop = node.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        for key, kind, topic, qos in (('cmd', JointState, 'cdpc/motor_commands_planned',
                                       DEEP_QOS),
                                      ('lengths', JointState, 'cdpc/cable_lengths', DEEP_QOS),
                                      ('pose', PoseStamped, 'cdpc/platform_pose', DEEP_QOS),
                                      ('status', MotionStatus, 'cdpc/motion_status', LATCHED_QOS),
                                      ('estimate', PointStamped, 'cdpc/payload_estimate',
                                       DEEP_QOS),
                                      ('markers', MarkerArray, 'cdpc/markers', LATCHED_QOS),
                                      ('diag', DiagnosticArray, '/diagnostics', 10),
                                      ('bridge', BridgeState, 'cdpc/bridge_state', LATCHED_QOS),
                                      ('mass', Float64, 'cdpc/payload_mass', LATCHED_QOS)):
            recorder.create_subscription(kind, topic, self._store(key), qos)
        recorder.create_subscription(JointState, 'cdpc/winch_states', self._winch, DEEP_QOS)
        self._executor = SingleThreadedExecutor()
        self._executor.add_node(recorder)
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self.move = node.create_client(MoveTo, 'cdpc/move_to')
        self.pick = node.create_client(PickAndPlace, 'cdpc/pick_and_place')
        self.params = node.create_client(SetParameters, 'kinematics/set_parameters')
        self.move_action = ActionClient(node, MoveToAction, 'cdpc/move_to')
        self.pick_action = ActionClient(node, PickAndPlaceAction, 'cdpc/pick_and_place')
        self.triggers = {n: node.create_client(Trigger, f'motor_bridge/{n}')
                         for n in ('recover', 'halt', 'enable')}
        self.lifecycle = node.create_client(ChangeState, 'motor_bridge/change_state')

    def _spin(self):
        # spun until close() asks, then shut down here: an executor shut down from another
        # thread while it waits destroys the guard condition its wait is using
        while self._spinning:
            self._executor.spin_once(timeout_sec=0.05)

    def close(self):
        self._spinning = False
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self.recorder.destroy_node()

    def _store(self, key):
        def cb(msg):
            self.msgs[key].append(msg)
        return cb

    def _winch(self, msg):
        """The bridge's winch states only: they carry the drives' efforts, the impostors of
        these tests publish angles alone."""
        if len(msg.effort) == 3:
            self.msgs['winch'].append(msg)

    def transition(self, tid):
        res = call(self.node, self.lifecycle, ChangeState.Request(
            transition=Transition(id=tid)), 30.0)
        assert res.success, self.bridge_proc.output()[-3000:]

    def trigger(self, name):
        return call(self.node, self.triggers[name], Trigger.Request(), 20.0)

    def enable(self, timeout=5.0):
        """motor_bridge/enable as soon as the bridge takes it: a trajectory halted while it
        played is refused until its jerk-limited stop has ended."""
        answers = []

        def taken():
            answers.append(self.trigger('enable'))
            return answers[-1].success
        assert spin_until(self.node, taken, timeout), answers[-1].message

    def recover(self):
        """Release a quick stop of the bridge once it is in it (after an estop's release), and
        wait for the node to hold the pose measured once the bridge is ready again (idle alone
        is the estop's release, before any pose)."""
        assert spin_until(self.node, lambda: self.trigger('recover').success, 10.0)
        assert self.wait_state(('idle',), 10.0, 'holding the measured pose'), self.status()

    def status(self):
        return self.msgs['status'][-1] if self.msgs['status'] else None

    def spin(self, seconds):
        spin_until(self.node, lambda: False, seconds)

    def wait_state(self, states, timeout, detail=''):
        return spin_until(self.node, lambda: self.status() is not None and self.status().state
                          in states and detail in self.status().detail, timeout)

    def set(self, name, value):
        return set_parameter(self.node, self.params, name, value)

    def caught_up(self, timeout=10.0):
        """Wait until the winch states recorded are the drives' of now (the recorder reads
        several topics at the control rate and may trail them)."""
        now = time.time()
        assert spin_until(self.node, lambda: self.msgs['winch'] and stamp_seconds(
            self.msgs['winch'][-1].header.stamp) > now, timeout)

    def measured(self):
        """The measured winch angles of now (rad)."""
        self.caught_up()
        return joint_positions(self.msgs['winch'][-1], WINCH_NAMES)

    @property
    def mass(self):
        """The payload on the hook, as the node says (cdpc/payload_mass)."""
        return self.msgs['mass'][-1].data if self.msgs['mass'] else 0.0

    @mass.setter
    def mass(self, value):
        pass            # the node's word counts (the tests name the mass of their goals)

    def payload(self):
        """Payload point of the measured winch angles, by the forward model (an independent
        solve of what the drives did)."""
        return fwd.forward_kinematics(self.crane, self.measured(), self.mass).end_effector

    def ready(self):
        """Whatever a test before left: the estop released, the bridge following again, the
        node holding a pose, idle."""
        self.pub_estop.publish(Bool(data=False))
        self.spin(0.2)
        state = self.msgs['bridge'][-1].state if self.msgs['bridge'] else None
        if state == BridgeState.STOPPED:
            self.recover()
        elif state == BridgeState.HALTED:
            self.enable()
        assert spin_until(self.node, lambda: self.msgs['bridge'][-1].state == BridgeState.READY
                          and self.status() is not None
                          and self.status().state in ('idle', 'aborted')
                          and ('holding' in self.status().detail or 'done' in
                               self.status().detail or self.status().state == 'idle'), 20.0), \
            (self.msgs['bridge'][-1], self.status())


@pytest.fixture(scope='module')
def harness(tmp_path_factory, crane):
    from lifecycle_msgs.msg import Transition as T

    with running_nodes(tmp_path_factory.mktemp('kin'), ('kinematics_node', []), (
            'motor_bridge_node', ['-p', 'can.interface:=virtual', '-p', 'simulate_drives:=true',
                                  '-p', f'can.channel:=kinematics_{os.getpid()}',
                                  # simulated drives share the machine: drives_sim.yaml's times
                                  '-p', 'heartbeat_timeout:=0.5',
                                  '-p', 'master.consumer_time:=0.5'])) as (node, procs):
        h = Harness(node, crane)
        h.proc, h.bridge_proc = procs
        # no winch state, no commands: it waits and says so
        assert h.wait_state(('waiting',), 20.0), h.proc.output()
        h.spin(1.0)
        assert not h.msgs['cmd'] and 'waiting' in h.status().detail
        assert h.lifecycle.wait_for_service(timeout_sec=20.0)
        h.transition(T.TRANSITION_CONFIGURE)
        h.transition(T.TRANSITION_ACTIVATE)
        assert h.wait_state(('idle',), 20.0), h.proc.output()
        h.spin(0.5)
        assert h.msgs['cmd'], h.proc.output()
        # it starts from the measured angles: what it holds is where the drives are
        assert np.abs(np.array(joint_positions(h.msgs['cmd'][-1], WINCH_NAMES))
                      - h.measured()).max() < 1e-9
        assert h.move.wait_for_service(timeout_sec=10.0)
        assert h.move_action.wait_for_server(timeout_sec=10.0)
        try:
            yield h
        finally:
            h.close()


@pytest.fixture(autouse=True)
def _ready(request):
    """No test depends on what the one before it left."""
    if 'harness' in request.fixturenames:
        request.getfixturevalue('harness').ready()


def _move(h, target, mass, timeout=30.0):
    start = len(h.msgs['winch'])
    res = call(h.node, h.move, MoveTo.Request(target=Point(x=target[0], y=target[1]),
                                              payload_mass=mass, platform_height=NAN))
    assert res.accepted, res.message
    h.mass = mass
    assert h.wait_state(('moving',), 5.0)
    assert h.wait_state(('idle',), res.duration + timeout, 'done'), h.status()
    h.spin(0.3)                               # a few cycles at rest
    h.caught_up()
    return res, h.msgs['winch'][start:]


def accelerations(t, q):
    """Second differences of the measured angles on the SYNC grid (rad/s^2)."""
    return grid_accelerations(t, q, np.median(np.diff(t)))


def _check_measured(crane, states):
    """The measured winch angles, their steps from SYNC to SYNC within the winch limit.

    On the SYNC grid: a state's SYNC number from its stamp (the time the SYNC went out, late by
    its wake-up; the drives move one cycle per SYNC whenever it comes).
    """
    q = np.array([joint_positions(m, WINCH_NAMES) for m in states])
    t = np.array([stamp_seconds(m.header.stamp) for m in states])
    period = np.median(np.diff(t))
    k = sync_numbers(t, period)
    v = np.abs(np.diff(q, axis=0)) / (np.maximum(np.diff(k), 1.0) * period)[:, None]
    assert np.max(v) <= 1.06 * crane.winch_max_velocity        # the drives' own limit
    return q


def test_move_to_exact_lands_within_0_1_mm(harness, crane):
    res, states = _move(harness, (0.3, 1.0), 5.0)
    q = _check_measured(crane, states)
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
    ('travel_height', 100.0, 'below the exit points (3 m)'),
    ('travel_height', -3.0, 'above the floor (0 m)'),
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
    harness.mass = 5.0
    harness.spin(0.5)
    harness.pub_estop.publish(Bool(data=True))
    try:
        assert harness.wait_state(('aborted',), 2.0, 'emergency stop')
        harness.spin(0.5)
        # the drives quick-stopped: the measured angles of the last 0.3 s hold
        now = stamp_seconds(harness.msgs['winch'][-1].header.stamp)
        held = np.array([joint_positions(m, WINCH_NAMES) for m in harness.msgs['winch']
                         if stamp_seconds(m.header.stamp) > now - 0.3])
        assert len(held) > 10 and np.ptp(held, axis=0).max() < 1e-9
        refused = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                                  payload_mass=0.0,
                                                                  platform_height=NAN))
        assert not refused.accepted and 'emergency stop' in refused.message
    finally:        # the tests after this one need the stop released
        harness.pub_estop.publish(Bool(data=False))
    harness.recover()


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


def _fuzz_request(rng, crane, k):
    """A random request, and the refusal it must get ('' if the simple rules find none)."""
    if k % 2 == 0:
        x, y, m, py = _v(rng, -1.5, 1.5), _v(rng, -1, 3.5), _v(rng, -1, 15), _v(rng, 0, 3.5)
        must = (_bad_number('target x', x) or _bad_number('target y', y)
                or _bad_number('payload mass', m, 0.0, crane.max_payload)
                or ('' if math.isnan(py) else _bad_number('platform height', py)))
        return 'move_to', (x, y, m, py), must
    v = [_v(rng, -1.5, 1.5), _v(rng, -1, 3), _v(rng, -1.5, 1.5), _v(rng, -1, 3)]
    m, c = _v(rng, -1, 15), _v(rng, -1, 2)
    names = ('pick x', 'pick y', 'place x', 'place y')
    must = next((b for b in (_bad_number(n, x) for n, x in zip(names, v)) if b), '') \
        or _bad_number('clearance', c) or _bad_number('payload mass', m, 0.0, crane.max_payload)
    return 'pick_and_place', (*v, m, c), must


def test_fuzz_the_planner_refuses_every_malformed_request_naming_its_field(crane):
    """2000 random requests to the planner itself (what the node runs for each request):
    malformed numbers are refused, each naming its field; the others plan or say why not."""
    from cdpc_ros.planning.motion import Planner
    from cdpc_ros.planning.trajectory import Limits
    from cdpc_ros.timing.loop import run_to_end

    planner = Planner(crane, 'exact', Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4),
                                             (5.0, 2.5, 2.0)))
    start, _ = planner.task_point((-0.2, 1.2), 0.0, 2.4)
    rng = np.random.default_rng(7)
    planned = refused = 0
    for k in range(2000):
        kind, a, must = _fuzz_request(rng, crane, k)
        try:
            run_to_end(planner.move(start, a[:2], a[2], a[3]) if kind == 'move_to' else
                       planner.pick_and_place(start, 0.0, a[:2], a[2:4], a[4], a[5]))
            planned += 1
            assert not must, (kind, a, must)
        except ValueError as err:
            refused += 1
            assert str(err), (kind, a)
            if must:
                assert must in str(err), (kind, a, str(err), must)
    print(f'planner fuzz: {planned} planned, {refused} refused with a reason')
    assert planned > 0 and refused > 1000


def test_fuzz_40_requests_over_ros(harness, crane):
    """Random requests through the services: each answered, a refusal naming the field; an
    accepted one is stopped at once (estop, recover) so that the next is judged on its own."""
    rng = np.random.default_rng(11)
    answered = 0
    for k in range(40):
        kind, a, must = _fuzz_request(rng, crane, k)
        if kind == 'move_to':
            req, client = MoveTo.Request(target=Point(x=a[0], y=a[1]), payload_mass=a[2],
                                         platform_height=a[3]), harness.move
        else:
            req, client = PickAndPlace.Request(
                pick=Point(x=a[0], y=a[1]), place=Point(x=a[2], y=a[3]), payload_mass=a[4],
                clearance=a[5]), harness.pick
        res = call(harness.node, client, req, timeout=30.0)
        answered += 1
        if must:
            assert not res.accepted and must in res.message, (req, res.message, must)
        if res.accepted:
            harness.pub_estop.publish(Bool(data=True))
            assert harness.wait_state(('aborted',), 2.0)
            harness.pub_estop.publish(Bool(data=False))
            harness.recover()
        else:
            assert res.message and 'busy' not in res.message, res.message
    assert answered == 40 and harness.proc.alive() and harness.bridge_proc.alive()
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


def test_a_burst_of_goals_and_cancels_from_four_clients_is_answered_whole(harness):
    """40 goals and 20 cancel requests within 0.3 s from four nodes: every one answered."""
    from action_msgs.srv import CancelGoal
    import uuid

    from unique_identifier_msgs.msg import UUID

    clients = [rclpy.create_node(f'cdpc_test_burst_{i}') for i in range(4)]
    executor = SingleThreadedExecutor()
    for n in clients:
        executor.add_node(n)
    # every client of one action in a process reads every answer: queues as deep as the server's
    queues = dict(goal_service_qos_profile=REQUESTS_QOS, cancel_service_qos_profile=REQUESTS_QOS,
                  result_service_qos_profile=REQUESTS_QOS)
    moves = [ActionClient(n, MoveToAction, 'cdpc/move_to', **queues) for n in clients]
    picks = [ActionClient(n, PickAndPlaceAction, 'cdpc/pick_and_place', **queues)
             for n in clients]
    cancels = [n.create_client(CancelGoal, 'cdpc/move_to/_action/cancel_goal',
                               qos_profile=REQUESTS_QOS) for n in clients]
    spinning = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.02)
                                               for _ in iter(spinning.is_set, True)])
    rejected_before = harness.proc.output().count('goal rejected')
    try:
        for a in moves + picks:
            assert a.wait_for_server(timeout_sec=10.0)
        for c in cancels:
            assert c.wait_for_service(timeout_sec=10.0)
        time.sleep(1.0)           # long-lived clients: the server has discovered their readers
        sends = []
        for k in range(40):
            i = k % 4
            sends.append((picks[i], PickAndPlaceAction.Goal(
                pick=Point(x=0.1, y=0.8), place=Point(x=-0.1, y=0.8), payload_mass=1.0))
                if k % 2 else (moves[i], MoveToAction.Goal(
                    target=Point(x=0.02 * (k % 7), y=1.0), payload_mass=0.0,
                    platform_height=NAN)))
            if k % 2 == 0:
                req = CancelGoal.Request()
                req.goal_info.goal_id = UUID(uuid=list(uuid.uuid4().bytes))
                sends.append((cancels[i], req))
        spinner.start()
        goals, asks = [], []
        t0 = time.monotonic()
        for client, msg in sends:
            if isinstance(msg, CancelGoal.Request):
                asks.append(client.call_async(msg))
            else:
                goals.append(client.send_goal_async(msg))
        burst = time.monotonic() - t0
        deadline = time.monotonic() + PLAN_CALL_TIMEOUT
        while time.monotonic() < deadline and not all(f.done() for f in goals + asks):
            time.sleep(0.05)
        unanswered = [k for k, f in enumerate(goals) if not f.done()], \
            [k for k, f in enumerate(asks) if not f.done()]
        rejected = harness.proc.output().count('goal rejected') - rejected_before
        # the burst took `burst` s to send (about 0.05 s on a quiet machine): a measurement,
        # not a check; what must hold is that every request was answered
        assert unanswered == ([], []), (burst, unanswered, rejected)
        handles = [f.result() for f in goals]
        accepted = [h for h in handles if h.accepted]
        assert len(accepted) == 1        # one at a time: the others are refused as busy
        assert all(a.result().return_code == CancelGoal.Response.ERROR_UNKNOWN_GOAL_ID
                   for a in asks)
        harness.spin(0.3)
        assert harness.proc.output().count('goal rejected') - rejected_before == 39
        cancel = accepted[0].cancel_goal_async()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not cancel.done():
            time.sleep(0.05)
        assert cancel.done()
    finally:
        spinning.set()
        if spinner.ident is not None:
            spinner.join(timeout=5.0)
        for n in clients:
            n.destroy_node()
    assert harness.wait_state(('idle',), 20.0)


def test_an_action_goal_the_planner_refuses_is_rejected(harness):
    handle = _send(harness, harness.move_action, MoveToAction.Goal(
        target=Point(x=4.0, y=1.0), payload_mass=1.0, platform_height=NAN))
    assert not handle.accepted
    harness.spin(0.2)
    assert 'move_to goal rejected' in harness.proc.output() and 'outside the frame' in \
        harness.proc.output()


def test_cancel_stops_where_it_is_jerk_limited(harness, crane):
    n = len(harness.msgs['winch'])
    handle = _send(harness, harness.pick_action, PickAndPlaceAction.Goal(
        pick=Point(x=0.4, y=0.7), place=Point(x=-0.4, y=0.9), payload_mass=2.0))
    assert handle.accepted
    harness.spin(2.5)
    cancel = handle.cancel_goal_async()
    assert spin_until(harness.node, cancel.done, 5.0)
    res = _result(harness, handle)
    answered = time.time()
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success and res.result.message == 'canceled'
    assert harness.wait_state(('idle',), 5.0, 'canceled')
    # the goal is canceled once the winches are at rest: every state the drives measured after
    # the answer (by their stamps: the recorder may trail the bridge) holds one pose
    assert spin_until(harness.node, lambda: stamp_seconds(
        harness.msgs['winch'][-1].header.stamp) > answered + 0.3, 10.0)
    states = harness.msgs['winch'][n:]
    q = _check_measured(crane, states)
    t = np.array([stamp_seconds(m.header.stamp) for m in states])
    after = q[t > answered]
    assert len(after) >= 20
    assert np.max(np.ptp(after, axis=0)) < 1e-4, np.ptp(after, axis=0)     # rad: at rest
    # the measured angles of consecutive SYNCs (one period apart on the drives' grid): their
    # second differences are the winches' accelerations, the stop's within the limit
    a = accelerations(t, q)
    assert len(a) > 100
    assert np.max(np.abs(a)) <= 1.05 * crane.winch_max_acceleration, np.max(np.abs(a))


def test_estop_aborts_an_action_goal(harness):
    handle = _send(harness, harness.move_action, MoveToAction.Goal(
        target=Point(x=-0.3, y=1.0), payload_mass=0.0, platform_height=NAN))
    assert handle.accepted
    harness.spin(0.5)
    harness.pub_estop.publish(Bool(data=True))
    res = _result(harness, handle)
    harness.pub_estop.publish(Bool(data=False))
    assert res.status == GoalStatus.STATUS_ABORTED and 'emergency stop' in res.result.message
    harness.recover()


def test_goals_only_while_the_bridge_is_ready(harness):
    """A goal while the bridge is halted; the bridge halting during a goal: aborted with its
    reason, and the pose measured again once it is ready."""
    assert harness.trigger('halt').success
    assert harness.wait_state(('waiting',), 3.0, 'not ready')
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                          platform_height=NAN))
    assert not res.accepted and 'not ready' in res.message
    assert harness.trigger('enable').success
    assert harness.wait_state(('idle',), 5.0)
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.3, y=1.1),
                                                          platform_height=NAN))
    assert res.accepted, res.message
    harness.mass = 0.0
    harness.spin(0.5)
    assert harness.trigger('halt').success
    assert harness.wait_state(('aborted',), 3.0, 'motor bridge stopped')
    assert 'halt requested' in harness.status().detail
    harness.enable()
    assert harness.wait_state(('aborted',), 5.0, 'holding the measured pose')
    _move(harness, (0.0, 1.0), 0.0)


def test_winch_states_from_another_node_are_not_trusted(harness):
    """A fake winch state from another process."""
    other = harness.node.__class__('fake_bridge', context=harness.node.context)
    try:
        fake = other.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
        harness.spin(1.0)
        from cdpc_ros.ros.conversions import joint_state
        fake.publish(joint_state(harness.node.get_clock().now().to_msg(), WINCH_NAMES,
                                 harness.measured() + 3.0))
        harness.spin(1.0)
        assert 'trusted only from' in harness.proc.output()
        est = harness.msgs['estimate'][-1].point
        assert np.linalg.norm(np.array([est.x, est.y]) - harness.payload()) < 1e-6
    finally:
        other.destroy_node()
    harness.spin(1.0)


def test_a_bridge_state_from_another_node_stops_the_motion(harness):
    """An impostor on cdpc/bridge_state: no state is trusted while two nodes publish it, and
    the bridge stops the running trajectory, jerk-limited."""
    res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.2, y=1.1),
                                                          platform_height=NAN))
    assert res.accepted, res.message
    harness.spin(0.3)
    other = harness.node.__class__('fake_bridge', context=harness.node.context)
    try:
        fake = other.create_publisher(BridgeState, 'cdpc/bridge_state', LATCHED_QOS)
        fake.publish(BridgeState(state=BridgeState.READY))
        assert harness.wait_state(('aborted',), 8.0, 'fake_bridge'), harness.status()
        res = call(harness.node, harness.move, MoveTo.Request(target=Point(x=0.0, y=1.0),
                                                              platform_height=NAN))
        assert not res.accepted and 'trusted only from' in res.message, res.message
    finally:
        other.destroy_node()
    harness.spin(1.5)           # the bridge repeats its state every 0.5 s
    assert harness.wait_state(('aborted',), 5.0, 'holding the measured pose')
    _move(harness, (0.0, 1.0), 0.0)


def test_a_goal_aborts_on_stale_winch_states_and_the_pose_is_measured_at_rest(harness):
    """An impostor on cdpc/winch_states during a pick-and-place: no state is trusted, so they go
    stale: the goal aborts saying so, goals are refused, the bridge stops the trajectory; the
    pose is measured again only once the bridge's result says the winches stopped."""
    from cdpc_ros.ros.conversions import joint_state

    handle = _send(harness, harness.pick_action, PickAndPlaceAction.Goal(
        pick=Point(x=0.4, y=0.7), place=Point(x=-0.4, y=0.9), payload_mass=1.0))
    assert handle.accepted
    harness.spin(1.0)
    other = harness.node.__class__('stale_maker', context=harness.node.context)
    fake = other.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
    other.create_timer(0.02, lambda: fake.publish(joint_state(
        harness.node.get_clock().now().to_msg(), WINCH_NAMES, np.zeros(3))))
    executor = SingleThreadedExecutor(context=harness.node.context)
    executor.add_node(other)
    done = threading.Event()
    worker = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                              for _ in iter(done.is_set, True)], daemon=True)
    worker.start()
    try:
        res = _result(harness, handle, 20.0)
        assert res.status == GoalStatus.STATUS_ABORTED
        assert 'no fresh winch state' in res.result.message, res.result.message
        refused = call(harness.node, harness.move, MoveTo.Request(
            target=Point(x=0.0, y=1.0), platform_height=NAN))
        assert not refused.accepted and 'no fresh winch state' in refused.message, \
            refused.message
    finally:
        done.set()
        worker.join()
        executor.shutdown()
        other.destroy_node()
    assert harness.wait_state(('aborted',), 10.0, 'holding the measured pose'), harness.status()
    harness.spin(0.5)
    # the pose it holds is where the drives stopped: its command is their measured angles
    q = harness.measured()
    assert np.abs(np.array(joint_positions(harness.msgs['cmd'][-1], WINCH_NAMES)) - q).max() \
        < 1e-9
    _move(harness, (0.0, 1.0), 0.0)


def test_winch_state_garbage_changes_nothing_and_the_loop_keeps_its_rate(harness):
    """+-30 rad noise at 1 kHz on cdpc/winch_states from another node for 2 s."""
    from cdpc_ros.ros.conversions import joint_state

    rng = np.random.default_rng(3)
    other = harness.node.__class__('noisy_node', context=harness.node.context)
    fake = other.create_publisher(JointState, 'cdpc/winch_states', CONTROL_QOS)
    try:
        n = len(harness.msgs['cmd'])
        held = harness.measured()
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            fake.publish(joint_state(harness.node.get_clock().now().to_msg(), WINCH_NAMES,
                                     held + rng.uniform(-30.0, 30.0, 3)))
            harness.spin(0.001)
        harness.spin(1.5)
    finally:
        other.destroy_node()
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                       for m in harness.msgs['cmd'][n:]])
    # tens of ms are the scheduler of a loaded 2-core machine; the stall this guards against
    # lasted as long as the garbage did
    assert np.max(np.diff(stamps)) < 0.2, np.max(np.diff(stamps))
    assert len(stamps) > 0.5 * 3.5 / 0.005                           # the 200 Hz loop ran
    assert np.allclose(harness.measured(), held, atol=1e-9)          # nothing moved
    # while the impostor was in the graph no winch state was trusted: goals are refused as
    # stale until the graph has let it go and a fresh state came
    refused, accepted = [], []

    def fresh():
        if accepted:            # asked once more by spin_until: the move is under way
            return True
        res = call(harness.node, harness.move, MoveTo.Request(
            target=Point(x=0.1, y=1.0), platform_height=NAN))
        if not res.accepted:
            refused.append(res.message)
            assert 'no fresh winch state' in res.message, res.message
        accepted.extend([True] if res.accepted else [])
        return res.accepted
    assert spin_until(harness.node, fresh, 10.0), refused[-3:]
    harness.spin(0.5)                       # the status of the move, not the one before it
    assert harness.wait_state(('idle',), 30.0, 'done'), harness.status()


@pytest.mark.parametrize('override, words', [
    ('home:=[1.0]', 'home must be a payload point [x, y] (m), got [1.0]'),
    ('trajectory.max_velocity:=[0.5, 0.0, 0.1]', 'trajectory.max_velocity must be three positive'),
    ('travel_height:=5.0', 'travel_height must lie above the floor (0 m) and below the exit'),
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
