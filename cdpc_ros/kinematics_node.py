# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""kinematics_node: compensated, jerk-limited payload motion; cable lengths and winch commands.

Publishes at ``control_rate``: ``cdpc/cable_lengths``, ``cdpc/motor_commands`` (JointState),
``cdpc/platform_pose``, ``cdpc/payload_target`` (where the commanded pose puts the payload),
``cdpc/payload_estimate`` (from ``cdpc/winch_states`` through the forward model); on change
``cdpc/payload_mass`` (latched), ``cdpc/motion_status`` and ``cdpc/markers`` (10 Hz). Serves
``cdpc/move_to`` and ``cdpc/pick_and_place``; ``cdpc/estop`` (std_msgs/Bool) aborts a motion at
once.

A request is planned completely before it is accepted: ruckig segments in the task space (E_x, P_y,
h_l), sampled at the control period through the compensated inverse kinematics, every sample inside
the static workspace, tensions within [t_min, t_max], winch angles and velocities within their
limits. A request while a motion runs is refused (``accepted: false``, "busy").
"""

import math
import threading
import time

from cdpc_interfaces.msg import MotionStatus
from cdpc_interfaces.srv import MoveTo, PickAndPlace
from geometry_msgs.msg import Point, PointStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from visualization_msgs.msg import Marker, MarkerArray

from . import trajectory as tj
from .conversions import (CABLE_NAMES, joint_positions, joint_state, planar_pose, point_to_xy,
                          WINCH_NAMES, xy_to_point)
from .loop import IdleJob, PeriodicLoop
from .model import geometry as geo
from .model.kinematics import forward_kinematics, inverse_kinematics, MODES
from .model.params import check_finite, check_mass
from .node_common import declare_crane_parameters, descriptor, Diagnostics, report_loop_error
from .node_common import REALTIME_PRIORITY_DOC, run, warn_if_not_realtime
from .qos import CONTROL_QOS, ESTOP_QOS, LATCHED_QOS


class KinematicsNode(Node):
    """Plan and stream compensated crane motions (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('kinematics', **kwargs)
        self.crane = declare_crane_parameters(self)
        dp = self.declare_parameter
        self.rate = dp('control_rate', 200.0, descriptor(
            'control loop rate (Hz)', read_only=True, low=1.0, high=1000.0)).value
        dp('compensation', 'exact', descriptor(
            'inclination model of the inverse kinematics', values=MODES))
        dp('travel_height', 2.4, descriptor('platform height P_y for motions (m)'))
        dp('clearance', 0.3, descriptor('default lift above pick and place points (m)', low=0.0))
        dp('dwell', 0.5, descriptor('wait at the pick and place points (s)', low=0.0, high=60.0))
        dp('home', [0.0, 1.4], descriptor(
            'payload point [x, y] (m) assumed at start when no winch state arrives'))
        dp('initial_payload_mass', 0.0, descriptor('payload on the hook at start (kg)', low=0.0))
        dp('trajectory.max_velocity', [0.5, 0.2, 0.15], descriptor(
            'task-space velocity limits of (E_x, P_y, h_l) (m/s)'))
        dp('trajectory.max_acceleration', [1.0, 0.5, 0.4], descriptor(
            'task-space acceleration limits (m/s^2)'))
        dp('trajectory.max_jerk', [5.0, 2.5, 2.0], descriptor('task-space jerk limits (m/s^3)'))
        dp('frame_id', 'cdpc_base', descriptor('frame of the published poses', read_only=True))
        dp('monitor_decimation', 1, descriptor(
            'publish cable lengths, pose, payload target and estimate every N-th cycle (motor '
            'commands go out every cycle)', read_only=True, low=1, high=1000, integer=True))
        dp('realtime_priority', 50, descriptor(
            REALTIME_PRIORITY_DOC, read_only=True, low=0, high=99, integer=True))
        dp('command_slew', 0.9, descriptor(
            'largest command rate as a fraction of winches.max_velocity', low=0.01, high=1.0))
        dp('plan_check_timeout', 30.0, descriptor(
            'longest time a request may wait for its plan check (s)', low=0.1, high=600.0))
        dp('winch_state_timeout', 0.5, descriptor(
            'age after which winch states count as stale (s)', low=0.0))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._limits()  # validate the configured limits at start
        self.frame_id = self.get_parameter('frame_id').value
        self.decimation = int(self.get_parameter('monitor_decimation').value)

        self.pub_lengths = self.create_publisher(JointState, 'cdpc/cable_lengths', CONTROL_QOS)
        self.pub_cmd = self.create_publisher(JointState, 'cdpc/motor_commands', CONTROL_QOS)
        self.pub_pose = self.create_publisher(type(planar_pose(self.get_clock().now().to_msg(),
                                                               '', (0, 0), 0.0)),
                                              'cdpc/platform_pose', CONTROL_QOS)
        self.pub_estimate = self.create_publisher(PointStamped, 'cdpc/payload_estimate',
                                                  CONTROL_QOS)
        self.pub_target = self.create_publisher(PointStamped, 'cdpc/payload_target', CONTROL_QOS)
        self.pub_mass = self.create_publisher(Float64, 'cdpc/payload_mass', LATCHED_QOS)
        self.pub_status = self.create_publisher(MotionStatus, 'cdpc/motion_status', LATCHED_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, 'cdpc/markers', LATCHED_QOS)
        # the control loop runs in its own thread (cdpc_ros.loop): a plan being checked in a
        # service callback never stalls the command stream; this lock guards the shared state
        self._plan_lock = threading.RLock()
        self.create_subscription(JointState, 'cdpc/winch_states', self._on_winch_states,
                                 CONTROL_QOS)
        self.create_subscription(Bool, 'cdpc/estop', self._on_estop, ESTOP_QOS)
        self.create_service(MoveTo, 'cdpc/move_to', self._move_to)
        self.create_service(PickAndPlace, 'cdpc/pick_and_place', self._pick_and_place)
        self.diagnostics = Diagnostics(self)

        self.payload_mass = float(self.get_parameter('initial_payload_mass').value)
        self.task = None          # current task position (E_x, P_y, h_l)
        self.ik = None            # last IK solution
        self.plan = None
        self.plan_t0 = 0.0
        self.goal = ''
        self.state = 'idle'
        self.detail = 'waiting for winch states'
        self.progress = 0.0
        self.estop = False
        self.winch = None         # (stamp, positions)
        self.synced = False       # the command started from measured winch angles
        self.fk_guess = None
        self.estimate = None
        self.cycle_stats = {'cycles': 0, 'ik_failures': 0, 'max_cycle_ms': 0.0}
        self._published_mass = None
        self._cycle_count = 0
        self._last_lengths = (0.0, None)
        self._estimate_inputs = None
        self._last_q = None
        self._last_cmd_time = time.monotonic()
        self._last_status = 0.0
        self._markers_job = None
        self._start_time = time.monotonic()
        self.create_timer(1.0, self._request_diagnostics)
        self.loop = PeriodicLoop(self.rate, self._locked_cycle, 'cdpc-kinematics',
                                 on_error=self._loop_error,
                                 priority=self.get_parameter('realtime_priority').value)
        self.loop.start()
        warn_if_not_realtime(self, self.loop)
        self.get_logger().info(f'kinematics node at {self.rate:.0f} Hz, compensation '
                               f"{self.get_parameter('compensation').value}")

    # -- parameters ---------------------------------------------------------------------------
    def _on_set_parameters(self, params):
        for p in params:
            if p.name == 'compensation' and p.value not in MODES:
                return SetParametersResult(successful=False,
                                           reason=f'compensation must be one of {MODES}')
            if p.name.startswith('trajectory.'):
                v = list(p.value)
                if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                    return SetParametersResult(successful=False,
                                               reason=f'{p.name} must be three positive numbers')
            if p.name in ('travel_height', 'clearance', 'dwell') and not math.isfinite(p.value):
                return SetParametersResult(successful=False, reason=f'{p.name} must be finite')
            if p.name in ('compensation',) and self.state == 'moving':
                return SetParametersResult(successful=False,
                                           reason='cannot change compensation while moving')
        return SetParametersResult(successful=True)

    def _limits(self):
        g = self.get_parameter
        return tj.Limits(tuple(g('trajectory.max_velocity').value),
                         tuple(g('trajectory.max_acceleration').value),
                         tuple(g('trajectory.max_jerk').value))

    @property
    def mode(self):
        """The compensation mode in force."""
        return self.get_parameter('compensation').value

    # -- inputs -------------------------------------------------------------------------------
    def _on_winch_states(self, msg):
        try:
            q = joint_positions(msg, WINCH_NAMES)
        except ValueError as err:
            self.get_logger().warn(f'ignoring winch state: {err}', throttle_duration_sec=5.0)
            return
        self.winch = (time.monotonic(), q)
        if not self.synced and self.state != 'moving':
            with self._plan_lock:
                self._start_from_winches(q)

    def _start_from_winches(self, q):
        """Start the commanded state at the measured winch angles (no jump at the first move)."""
        try:
            fk = forward_kinematics(self.crane, q, self.payload_mass)
        except ValueError as err:
            self.get_logger().error(f'measured winch angles give no equilibrium: {err}',
                                    throttle_duration_sec=5.0)
            return
        self.fk_guess = [*fk.p, fk.theta, fk.drum_angle]
        self.synced = True
        self._last_q = np.array(q, dtype=float)   # the command starts where the winches are
        self._set_task(np.array([fk.end_effector[0], fk.p[1], fk.hoist_length]))
        self.detail = 'holding the measured pose'
        self.get_logger().info(f'started from measured winch angles: payload at '
                               f'({fk.end_effector[0]:.4f}, {fk.end_effector[1]:.4f}) m')

    def _start_from_home(self):
        home = self.get_parameter('home').value
        py = self.get_parameter('travel_height').value
        ik = inverse_kinematics(self.crane, home, self.payload_mass, py, self.mode)
        self._set_task(np.array([home[0], py, ik.hoist_length]))
        self.detail = 'no winch state: holding the home pose'
        self.get_logger().warn('no winch state received: starting from the home pose (the first '
                               'winch state while idle resets the command to it)')

    def _set_task(self, task):
        ik = inverse_kinematics(self.crane, (task[0], 0.0), self.payload_mass, task[1], self.mode,
                                theta_guess=None if self.ik is None else self.ik.theta,
                                hoist_length=task[2])
        self.task, self.ik = task, ik

    def _on_estop(self, msg):
        with self._plan_lock:
            if msg.data and not self.estop:
                self.get_logger().error('emergency stop: motion aborted, holding the last command')
                self.estop = True
                self._finish('aborted', 'emergency stop')
            elif not msg.data and self.estop:
                self.get_logger().info('emergency stop released')
                self.estop = False
                self._finish('idle', 'emergency stop released')
        self._publish_status(force=True)

    # -- services -----------------------------------------------------------------------------
    def _refusal(self):
        if self.estop:
            return 'refused: emergency stop is active (publish false on cdpc/estop)'
        if self.state == 'moving':
            return (f'refused: busy with {self.goal} ({100 * self.progress:.0f} % done); '
                    'wait for idle or send cdpc/estop')
        if self.task is None:
            return 'refused: no pose yet (waiting for winch states)'
        return ''

    def _task_point(self, xy, payload_mass, py):
        """Task state (E_x, P_y, h_l) that puts the payload on xy, with its IK solution."""
        ik = inverse_kinematics(self.crane, xy, payload_mass, py, self.mode)
        return np.array([xy[0], py, ik.hoist_length]), ik

    def _move_to(self, req, res):
        try:
            refusal = self._refusal()
            if refusal:
                raise ValueError(refusal)
            target = point_to_xy(req.target)
            check_finite('target x', target[0])
            check_finite('target y', target[1])
            ml = check_mass('payload mass', req.payload_mass, self.crane.max_payload)
            py = req.platform_height
            if math.isnan(py):
                py = self.get_parameter('travel_height').value
            py = check_finite('platform height', py)

            def build():
                end, ik = self._task_point(target, ml, py)
                yield
                return tj.Plan([tj.plan_segment('move', self.task, end, ml, self._limits())]), ik

            plan, ik = self._accept(build(), 'move_to', ml)
            res.accepted, res.message = True, ''
            res.duration = plan.duration
            res.platform_target = xy_to_point(ik.p)
            res.theta, res.hoist_length = ik.theta, ik.hoist_length
        except ValueError as err:
            res = MoveTo.Response(accepted=False, message=str(err))
        return res

    def _pick_and_place(self, req, res):
        try:
            refusal = self._refusal()
            if refusal:
                raise ValueError(refusal)
            pick, place = point_to_xy(req.pick), point_to_xy(req.place)
            for name, v in (('pick x', pick[0]), ('pick y', pick[1]), ('place x', place[0]),
                            ('place y', place[1]), ('clearance', req.clearance)):
                check_finite(name, v)
            ml = check_mass('payload mass', req.payload_mass, self.crane.max_payload)
            clearance = req.clearance if req.clearance > 0 else \
                self.get_parameter('clearance').value
            py = self.get_parameter('travel_height').value
            dwell = self.get_parameter('dwell').value
            lift_y = max(pick[1], place[1]) + clearance
            limits = self._limits()

            def build():
                empty = self.payload_mass
                points = {}
                for name, xy, mass in (
                        ('above_pick_now', (self.task[0], lift_y), empty),
                        ('above_pick', (pick[0], lift_y), empty), ('at_pick', pick, empty),
                        ('at_pick_loaded', pick, ml), ('above_pick_loaded', (pick[0], lift_y), ml),
                        ('above_place', (place[0], lift_y), ml), ('at_place', place, ml)):
                    points[name], _ = self._task_point(xy, mass, py)
                    yield
                pt = points
                seg = tj.plan_segment
                return tj.Plan([
                    seg('lift to clearance', self.task, pt['above_pick_now'], empty, limits),
                    seg('traverse to pick', pt['above_pick_now'], pt['above_pick'], empty, limits),
                    seg('lower to pick', pt['above_pick'], pt['at_pick'], empty, limits),
                    tj.dwell('wait at pick', pt['at_pick'], empty, dwell),
                    # the payload is attached: same hook position, the loaded IK's hoist length
                    seg('take up the payload', pt['at_pick'], pt['at_pick_loaded'], ml, limits),
                    seg('lift the payload', pt['at_pick_loaded'], pt['above_pick_loaded'], ml,
                        limits),
                    seg('traverse to place', pt['above_pick_loaded'], pt['above_place'], ml,
                        limits),
                    seg('lower to place', pt['above_place'], pt['at_place'], ml, limits),
                    tj.dwell('wait at place', pt['at_place'], ml, dwell),
                ]), None

            plan, _ = self._accept(build(), 'pick_and_place', ml)
            res.accepted, res.message, res.duration = True, '', plan.duration
        except ValueError as err:
            res = PickAndPlace.Response(accepted=False, message=str(err))
        return res

    def _accept(self, build, goal, payload_mass):
        """Build a plan, check it through the IK, then start it; return (plan, build's extra).

        ``build`` is a generator that returns ``(plan, extra)``. The control thread builds and
        checks the plan in the time left after each cycle (an IdleJob), so that no second busy
        thread contends with it for the GIL and the command stream keeps its rate; this callback
        waits. Raises ValueError if the plan cannot be built or fails the check.
        """
        def steps():
            plan, extra = yield from build
            check = yield from tj.iter_check_plan(self.crane, plan, 1.0 / self.rate, self.mode,
                                                  theta_guess=self.ik.theta)
            return plan, extra, check

        job = IdleJob(steps())
        try:
            plan, extra, check = self.loop.submit(job).wait(
                self.get_parameter('plan_check_timeout').value)
        except (RuntimeError, TimeoutError) as err:
            job.cancel(err)
            raise ValueError(f'the plan could not be checked: {err}') from None
        with self._plan_lock:
            refusal = self._refusal()   # an estop may have come in while the plan was checked
            if refusal:
                raise ValueError(refusal)
            self.plan, self.goal = plan, goal
            self.plan_t0 = time.monotonic()
            self.progress = 0.0
            self.detail = plan.segments[0].label
            self.state = 'moving'
        self.get_logger().info(
            f'{goal} accepted: {plan.duration:.2f} s, payload {payload_mass} kg, peak winch '
            f'{check.max_winch_velocity:.1f} rad/s, smallest tension margin '
            f'{check.min_margin:.1f} N')
        self._publish_status(force=True)
        return plan, extra

    def _finish(self, state, detail):
        with self._plan_lock:
            self.plan = None
            self.state, self.detail = state, detail
        self._publish_status(force=True)

    # -- control loop -------------------------------------------------------------------------
    def _locked_cycle(self):
        with self._plan_lock:
            self._cycle()

    def _loop_error(self, err):
        report_loop_error(self, self.loop, 'control cycle', err)

    def close_on_exit(self):
        """Stop the control loop before the node goes (called by node_common.run)."""
        self.loop.stop()

    def _cycle(self):
        t0 = time.perf_counter()
        if self.task is None:
            if time.monotonic() - self._start_time > 2.0:
                self._start_from_home()
            else:
                return
        with self._plan_lock:
            plan = self.plan if self.state == 'moving' else None
            t = time.monotonic() - self.plan_t0
        if plan is not None:
            seg, task, _ = plan.sample(t)
            self.detail = seg.label
            self.payload_mass = seg.payload_mass
            self.progress = min(1.0, t / plan.duration) if plan.duration else 1.0
            try:
                self._set_task(task)
            except ValueError as err:   # should not happen: the plan was checked
                self.cycle_stats['ik_failures'] += 1
                self.get_logger().error(f'inverse kinematics failed in motion: {err}')
                self._finish('aborted', f'inverse kinematics failed: {err}')
            if t >= plan.duration and self.plan is plan:
                self._finish('idle', f'{self.goal} done')
                self.progress = 1.0
        t1 = time.perf_counter()
        self._publish_commands()
        t2 = time.perf_counter()
        self._cycle_count += 1
        if self._cycle_count % self.decimation == 0:
            self._publish_monitors()
        t3 = time.perf_counter()
        self._publish_status()
        t4 = time.perf_counter()
        s = self.cycle_stats
        s['cycles'] += 1
        for key, dt in (('max_cycle_ms', t4 - t0), ('max_plan_ik_ms', t1 - t0),
                        ('max_command_ms', t2 - t1), ('max_monitor_ms', t3 - t2),
                        ('max_status_ms', t4 - t3)):
            s[key] = max(s.get(key, 0.0), dt * 1e3)

    def _publish_commands(self):
        """Publish the IK's winch angles through a slew limiter (every cycle).

        The limiter (``command_slew`` x winches.max_velocity) passes planned motions unchanged
        (they are checked below the winch limit) and turns a step in the command, as when the
        compensation mode changes or the first command differs from the measured angles, into a
        ramp the drives can follow.
        """
        now = time.monotonic()
        stamp = self.get_clock().now().to_msg()
        ik = self.ik
        target = ik.motor_angles
        # the time since the last command (a late timer tick may move further, up to 2 periods)
        dt = min(now - self._last_cmd_time, 2.0 / self.rate) if self._last_q is not None else 0.0
        self._last_cmd_time = now
        if self._last_q is None or dt <= 0:
            q = target if self._last_q is None else self._last_q
        else:
            reach = self.get_parameter('command_slew').value * self.crane.winch_max_velocity * dt
            q = self._last_q + np.clip(target - self._last_q, -reach, reach)
        qd = np.zeros(3) if dt <= 0 else (q - self._last_q) / dt
        self._last_q = q
        self.pub_cmd.publish(joint_state(stamp, WINCH_NAMES, q, qd))
        if self.payload_mass != self._published_mass:
            self._published_mass = self.payload_mass
            self.pub_mass.publish(Float64(data=float(self.payload_mass)))

    def _publish_monitors(self):
        """Cable lengths, platform pose, payload target and estimate (every monitor_decimation)."""
        ik = self.ik
        stamp = self.get_clock().now().to_msg()
        now = time.monotonic()
        last_t, last_lengths = self._last_lengths
        ld = (ik.lengths - last_lengths) / (now - last_t) if last_lengths is not None \
            and now > last_t else np.zeros(3)
        self._last_lengths = (now, ik.lengths)
        self.pub_lengths.publish(joint_state(stamp, CABLE_NAMES, ik.lengths, ld))
        frame = self.frame_id
        self.pub_pose.publish(planar_pose(stamp, frame, ik.p, ik.theta))
        target = PointStamped()
        target.header.stamp, target.header.frame_id = stamp, frame
        target.point = xy_to_point(geo.end_effector(self.crane, ik.p, ik.theta, ik.hoist_length))
        self.pub_target.publish(target)
        self._update_estimate(stamp)

    def _update_estimate(self, stamp):
        """Payload point from the measured winch angles (forward model, warm-started)."""
        if self.winch is None:
            return
        age = time.monotonic() - self.winch[0]
        if age > self.get_parameter('winch_state_timeout').value:
            return
        inputs = (tuple(self.winch[1]), self.payload_mass)
        if self.estimate is not None and inputs == self._estimate_inputs:
            fk = self.estimate      # the winches have not moved: same equilibrium
        else:
            fk = self._forward(self.winch[1])
            if fk is None:
                return
            self._estimate_inputs = inputs
        self.estimate = fk
        msg = PointStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        msg.point = xy_to_point(fk.end_effector)
        self.pub_estimate.publish(msg)

    def _forward(self, q):
        try:
            fk = forward_kinematics(self.crane, q, self.payload_mass, guess=self.fk_guess)
        except ValueError:
            return None
        self.fk_guess = [*fk.p, fk.theta, fk.drum_angle]
        return fk

    def _publish_status(self, force=False):
        now = time.monotonic()
        if not force and now - self._last_status < 0.1:
            return
        self._last_status = now
        msg = MotionStatus(state=self.state, detail=self.detail, progress=float(self.progress),
                           goal=self.goal if self.state == 'moving' else '')
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_status.publish(msg)
        # the markers (RViz) take the better part of a millisecond to build and publish: the
        # control thread does it in its idle time, one job at a time
        if self._markers_job is None or self._markers_job.done:
            try:
                self._markers_job = self.loop.submit(IdleJob(self._marker_steps()))
            except RuntimeError:   # the loop is not running (start-up, shutdown)
                self._markers_job = None

    def _marker_steps(self):
        if self.ik is None:
            return
        crane, ik = self.crane, self.ik
        frame = self.frame_id
        stamp = self.get_clock().now().to_msg()
        rot = geo.rotation(ik.theta)
        anchors = [ik.p + rot @ b for b in crane.b]
        hoist = geo.hoist_point(crane, ik.p, ik.theta)
        payload = hoist - np.array([0.0, ik.hoist_length])

        def marker(mid, kind, points, rgb, scale=0.01):
            m = Marker(id=mid, type=kind, action=Marker.ADD, ns='cdpc')
            m.header.frame_id, m.header.stamp = frame, stamp
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = scale
            m.color.r, m.color.g, m.color.b, m.color.a = (*rgb, 1.0)
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in points]
            return m

        lo, hi = crane.frame_x
        top = float(np.max(crane.a[:, 1]))
        specs = [
            (0, Marker.LINE_STRIP, [(lo, 0.0), (lo, top), (hi, top), (hi, 0.0)],
             (0.5, 0.5, 0.5), 0.02),
            (1, Marker.LINE_LIST, [pt for i in range(3) for pt in (crane.a[i], anchors[i])],
             (0.9, 0.6, 0.1), 0.01),
            (2, Marker.LINE_STRIP, [*anchors, ik.p + rot @ crane.c, anchors[0]],
             (0.2, 0.4, 0.9), 0.015),
            (3, Marker.LINE_LIST, [hoist, payload], (0.1, 0.1, 0.1), 0.01),
            (4, Marker.SPHERE, [], (0.8, 0.1, 0.1), 0.08),
        ]
        arr = MarkerArray()
        for spec in specs:      # one marker per slice of idle time
            arr.markers.append(marker(*spec))
            yield
        arr.markers[-1].pose.position = Point(x=float(payload[0]), y=float(payload[1]), z=0.0)
        yield
        self.pub_markers.publish(arr)

    def _request_diagnostics(self):
        """Have the control thread publish /diagnostics in its idle time (nothing to wait for).

        Built here, in the executor thread, the status would hold the GIL for a millisecond
        once a second: enough to make a 500 Hz cycle late.
        """
        try:
            self.loop.submit(IdleJob(self._diagnostics_steps()))
        except RuntimeError:   # the loop has stopped: the node is going down
            pass

    def _diagnostics_steps(self):
        s = self.cycle_stats
        level = 'ERROR' if self.estop or s['ik_failures'] else 'OK'
        periods = self.loop.periods(last=self.rate) * 1e3
        jitter = f'{np.percentile(np.abs(periods - 1e3 / self.rate), 99):.3f}' \
            if len(periods) else 'n/a'
        yield
        self.diagnostics.publish([('motion', level, f'{self.state}: {self.detail}', {
            'compensation': self.mode, 'cycles': s['cycles'], 'ik_failures': s['ik_failures'],
            **{k: f'{v:.3f}' for k, v in s.items() if k.startswith('max_')},
            'payload_mass': self.payload_mass,
            'missed_cycles': self.loop.missed, 'period_jitter_p99_ms_last_s': jitter,
            'winch_states': 'none' if self.winch is None else
            f'{time.monotonic() - self.winch[0]:.3f} s old'})])


def main(args=None):
    """Run the kinematics node (``ros2 run cdpc_ros kinematics_node``)."""
    run(KinematicsNode, args)


if __name__ == '__main__':
    main()
