# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""kinematics_node: compensated, jerk-limited, sway-shaped payload motion; winch commands.

Goals arrive as actions (``cdpc/move_to``, ``cdpc/pick_and_place``: feedback, result, cancel) or as
the services of the same names (cdpc_ros.kinematics.goals). A goal is planned and checked whole
(cdpc_ros.planning.motion) before it is accepted; one runs at a time. The motion itself is
its checked winch trajectory, sent whole to the motor bridge (cdpc_ros.kinematics.bridge_client),
which plays it on its own clock; cdpc_ros.planning.controller.MotionController follows it. This
node wires that to ROS: parameters (cdpc_ros.kinematics.parameters), the measured winch angles
and the bridge's state in, the sample the bridge plays, the monitors, the planner's heartbeat
and the status out (cdpc_ros.kinematics.outputs).
"""

import threading
import time

from cdpc_interfaces.msg import BridgeState
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cdpc_ros.kinematics import parameters as kp
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.controller import MotionController
from cdpc_ros.planning.tracking import Staleness, WinchWatch
from cdpc_ros.ros.conversions import joint_positions, WINCH_NAMES
from cdpc_ros.kinematics.bridge_client import BridgeClient
from cdpc_ros.kinematics.goals import GoalInterface
from cdpc_ros.kinematics.outputs import KinematicsOutputs
from cdpc_ros.kinematics.trust import PublisherTrust, UNKNOWN_NODE
from cdpc_ros.timing.loop import IdleJob, LatestWorker, PeriodicLoop
from cdpc_ros.kinematics.markers import marker_steps
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.planning.motion import MotionState, Planner
from cdpc_ros.ros.parameters import declare_crane_parameters
from cdpc_ros.ros.rclpy_private import SideSubscription
from cdpc_ros.ros.spin import report_loop_error, run
from cdpc_ros.ros.estop import subscribe_estop
from cdpc_ros.ros.spin import warn_if_not_realtime
from cdpc_ros.ros.qos import CONTROL_QOS, LATCHED_QOS

#: The forward model of the newest measured sample runs at most this often (s): the payload
#: estimate, the goal check and the feedback need 50 Hz, not the control rate.
ESTIMATE_PERIOD = 0.02
#: RViz markers (s).
MARKERS_PERIOD = 0.1
#: Farthest the measured winch angles may be from the pose held at rest (rad) before it is
#: measured again: another commander on the bridge's streamed interface moved the winches (its
#: FOLLOWING state can pass unseen between two samples of the latched cdpc/bridge_state), and a
#: plan from the pose held would start away from the drives.
HOLD_DRIFT = 0.05
#: The planner's heartbeat on cdpc/planner_alive (s): 20 Hz, which the bridge's planner_timeout
#: watches while it plays this node's trajectory.
ALIVE_PERIOD = 0.05


class KinematicsNode(Node):
    """Plan and stream compensated crane motions (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('kinematics', **kwargs)
        self.crane = declare_crane_parameters(self)
        kp.declare(self, self.crane)
        g = self.p
        self.add_on_set_parameters_callback(lambda params: kp.check(
            params, self.ctl.state in (MotionState.MOVING, MotionState.STOPPING), self.crane))
        self.rate = g('control_rate')
        self._limits()                      # refuse a start with bad limits
        self.ctl = MotionController(self.crane, self.rate, g('goal_tolerance'),
                                    g('tracking_tolerance'), g('tracking_timeout'),
                                    g('settle_timeout'), g('tracking_window'))
        self.ctl.payload_mass = g('initial_payload_mass')
        self.add_post_set_parameters_callback(self._apply_parameters)
        # slack: the stamps of states that come bunched after a stalled bridge (its SYNCs bunch,
        # each still one CSP cycle of the drives) are up to a few cycles off their motion
        self.watch = WinchWatch(self.crane.winch_max_velocity, slack=5.0 / self.rate)
        self._staleness = Staleness()
        self.no_bridge = g('start_from_home')
        self._lock = threading.RLock()      # the controller, the pending goal
        self._trust = PublisherTrust()      # who publishes the bridge's topics
        self._jobs = {}                     # kind -> the IdleJob of that kind in the loop
        self._start_tried = 0.0
        # the forward model of the measured angles (the start, the payload estimate): 1 to 10 ms
        # in one solve, too long for one slice of the loop's idle time; a thread of its own
        self._solver = LatestWorker(lambda job: job[0](job[1]), 'cdpc-estimate',
                                    lambda e: self.get_logger().error(
                                        f'forward model failed: {type(e).__name__}: {e}',
                                        throttle_duration_sec=5.0))
        self.out = KinematicsOutputs(self, self.crane, g('frame_id'))
        self.decimation = g('monitor_decimation')
        self._cycles = 0
        # at the bridge's state rate: a hidden helper node and a thread of their own
        self._states = SideSubscription(self, JointState, 'cdpc/winch_states',
                                        self._on_winch_states, CONTROL_QOS,
                                        '_kinematics_winch_states', 'cdpc-winch-states')
        subscribe_estop(self, self._on_estop)
        self.create_subscription(BridgeState, 'cdpc/bridge_state', self._on_bridge, LATCHED_QOS)
        self.bridge = None if self.no_bridge else BridgeClient(
            self, f"{g('bridge_node')}/play_trajectory", self._locked(self.ctl.on_started),
            self._locked(self.ctl.on_progress), self._locked(self.ctl.on_ended))
        self.goals = GoalInterface(self)    # services, actions, feedback: one goal at a time
        self.create_timer(0.2, lambda: self._unjudged is not None
                          and self._on_bridge(self._unjudged))
        self.create_timer(1.0, lambda: self._submit('diagnostics', self._diagnostics_steps()))
        if self.no_bridge:
            with self._lock:
                self.ctl.verify_goals = False
                self._start_home()
        self.loop = PeriodicLoop(self.rate, self._cycle, 'cdpc-kinematics',
                                 on_error=lambda e: report_loop_error(self, self.loop,
                                                                      'control cycle', e),
                                 priority=g('realtime_priority')).start()
        warn_if_not_realtime(self, self.loop)
        self.get_logger().info(f'kinematics node at {self.rate:.0f} Hz, compensation '
                               f"{g('compensation')}, sway shaping {g('sway_shaping')}")

    def p(self, name):
        """Return a parameter's value."""
        return self.get_parameter(name).value

    def _locked(self, method):
        """Wrap a method of the controller to run under the node's lock (another thread's)."""
        def call(*args):
            with self._lock:
                method(*args)
        return call

    def _apply_parameters(self, params):
        """Hand the controller the tolerances that were changed."""
        with self._lock:
            for p in params:
                if p.name in ('goal_tolerance', 'settle_timeout'):
                    setattr(self.ctl, p.name, float(p.value))
                elif p.name.startswith('tracking_'):     # tolerance, timeout, window
                    setattr(self.ctl.tracking, p.name[len('tracking_'):], float(p.value))

    def _limits(self):
        return tj.Limits(*(tuple(self.p(f'trajectory.max_{k}'))
                           for k in ('velocity', 'acceleration', 'jerk')))

    def planner(self):
        """Return the planner with the parameters in force."""
        return Planner(self.crane, self.p('compensation'), self._limits(), self.p('sway_shaping'),
                       self.p('travel_height'), self.p('clearance'), self.p('dwell'))

    def _start_home(self):
        planner = self.planner()
        task, ik = planner.task_point(self.p('home'), self.ctl.payload_mass,
                                      self.p('travel_height'))
        self.ctl.start_home(task, ik, self.ctl.payload_mass)
        self.ctl.set_following(True)

    # -- inputs ---------------------------------------------------------------------------------
    def _on_winch_states(self, msg):
        now = time.monotonic()
        try:
            q = joint_positions(msg, WINCH_NAMES)
        except ValueError as err:
            self.get_logger().warning(f'ignoring winch state: {err}', throttle_duration_sec=5.0)
            return
        if now - self._winch_publishers[0] > 0.5:     # who publishes them, twice a second
            self._winch_publishers = (now, self._publisher_names('cdpc/winch_states'))
        untrusted = self._untrusted('cdpc/winch_states', self._winch_publishers[1])
        if untrusted:
            self.get_logger().warning(f'ignoring winch states: {untrusted}',
                                      throttle_duration_sec=5.0)
            return
        # judged by the bridge's SYNC stamps: states that arrive in a burst are not jumps
        with self._lock:
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            why = self.watch.add(stamp, q, now, now)   # its clock: learned from the stream
            if not why:     # compared with the trajectory by when it was measured (its stamp)
                self.ctl.on_measured(now, q, stamp)
        if why:
            self.get_logger().warning(f'implausible winch state flagged, not solved: {why}',
                                      throttle_duration_sec=2.0)

    def _on_estop(self, msg):
        with self._lock:
            self.ctl.set_estop(msg.data)
        self.get_logger().info(f"emergency stop {'active' if msg.data else 'released'}")

    def _on_bridge(self, msg):
        if self.no_bridge:
            return
        pubs = self._publisher_names('cdpc/bridge_state')
        self._unjudged = None
        if UNKNOWN_NODE in pubs:
            # discovery has not named a publisher yet: judged again in 0.2 s
            self._unjudged = msg
            return
        why = self._untrusted('cdpc/bridge_state', pubs)
        if why:
            # an impersonated bridge: nobody can tell which state is the bridge's
            self.get_logger().warning(f'not following: {why}', throttle_duration_sec=5.0)
            with self._lock:
                self.ctl.stop(f'stopped: {why}')    # the bridge stops it, jerk-limited
                self.ctl.set_following(False, why, abort=False)
            return
        usable = msg.state in (BridgeState.READY, BridgeState.PLAYING)
        why = msg.reason or f'bridge state {msg.state}'
        self._bridge_said = why if not usable else ''
        with self._lock:
            self._bridge_ready = msg.state == BridgeState.READY
            self.ctl.set_following(usable, why)
            if not usable and self.ctl.holding:
                # the drives were stopped, disabled or are followed by another commander: where
                # they are when the bridge is ready again is measured then
                self.ctl.lose_pose(f'the motor bridge is not ready ({why}): the pose is measured '
                                   'again when it is')
                self.watch.reset()

    _bridge_ready, _bridge_said = False, ''     # said: its reason while it takes no motion

    # -- the cycle (control loop thread) --------------------------------------------------------
    def _cycle(self):
        now, wall = time.monotonic(), time.time()
        mode = self.p('compensation')
        stale = '' if self.no_bridge else self._staleness.judge(
            now, self.watch.latest, self.p('winch_state_timeout'), self._bridge_said)
        latest = self.watch.latest
        with self._lock:
            self.ctl.set_stale(stale)
            if latest is not None and not stale and not self.no_bridge \
                    and not self.bridge.playing and self.ctl.leave_if_moved(latest[1], HOLD_DRIFT):
                self.watch.reset()
            try:
                cmd = self.ctl.step(now, mode)
            except ValueError as err:
                self.ctl.abort(f'inverse kinematics failed: {err}')
                cmd = None
            cancel, self.ctl.cancel = self.ctl.cancel, False
            mass = self.ctl.payload_mass
            estimate = None if self.ctl.estimate is None else self.ctl.estimate[1]
        if cancel and self.bridge is not None:
            self.bridge.cancel()
        pose = None
        if cmd is not None:
            q, qd, pose = cmd
            self.out.planned(q, qd, mass, stamp=wall)
            self._cycles += 1
            if self._cycles % self.decimation == 0:
                self.out.monitors(pose, estimate)
        if now - self._alive_time >= ALIVE_PERIOD:      # the bridge plays while it hears this
            self._alive_time = now
            self.out.alive(self.get_fully_qualified_name())
        self.out.motion_status(self.ctl)
        latest = self.watch.latest
        if latest is not None and now - latest[0] < self.p('winch_state_timeout') \
                and not self._solver.busy():
            # measured once the bridge ended the last trajectory and the winches are at rest
            if not self.ctl.holding and not self.no_bridge and self.watch.steady >= 3 \
                    and self._bridge_ready and not self.bridge.playing \
                    and now - self._start_tried > 1.0:
                self._start_tried = now
                self._solver.offer((self._start_from, latest[1]))
            elif self.ctl.holding and self._estimated is not latest \
                    and now - self._estimate_time >= ESTIMATE_PERIOD:
                self._estimated, self._estimate_time = latest, now
                self._solver.offer((self._estimate, latest[1]))
        if pose is not None and now - self._markers_time >= MARKERS_PERIOD:
            self._markers_time = now
            self._submit('markers', self._marker_steps(pose))

    _estimated = None
    _estimate_time = _markers_time = _alive_time = 0.0
    _winch_publishers = (-1.0, [])
    _unjudged = None            # a bridge state whose publisher discovery has not named yet

    def _untrusted(self, topic, pubs):
        """Say why topic's publishers are not trusted ('' if bridge_node alone, or none known)."""
        return PublisherTrust.why_not(topic, pubs, self.p('bridge_node'))

    def _publisher_names(self, topic):
        """Names of the nodes that publish on topic, sorted (cdpc_ros.kinematics.trust)."""
        return self._trust.names((p.node_name, bytes(p.endpoint_gid))
                                 for p in self.get_publishers_info_by_topic(
                                     self.resolve_topic_name(topic)))

    def _submit(self, kind, steps):
        """Run a generator in the loop's idle time, one job of a kind at a time."""
        job = self._jobs.get(kind)
        if job is not None and not job.done:
            return
        try:
            self._jobs[kind] = self.loop.submit(IdleJob(steps))
        except RuntimeError:   # the loop is not running (start-up, shutdown)
            pass

    def _start_from(self, q):
        """Start from the forward model of a measured sample (cold: several starts)."""
        with self._lock:
            mass = self.ctl.payload_mass
        try:
            fk = forward_kinematics(self.crane, q, mass)
        except ValueError as err:
            self.get_logger().error(f'the measured winch angles give no equilibrium: {err}',
                                    throttle_duration_sec=5.0)
            return
        with self._lock:
            if not self.ctl.holding:
                self.ctl.start_from(fk, q, mass)
                self.ctl.on_estimate(time.monotonic(), fk.end_effector)
                self._guess = [*fk.p, fk.theta, fk.drum_angle]
        self.out.measured(fk)
        self.get_logger().info(f'started from the measured winch angles: payload at '
                               f'({fk.end_effector[0]:.4f}, {fk.end_effector[1]:.4f}) m')

    _guess = None

    def _estimate(self, q):
        """Solve the forward model of one measured sample, warm-started (one solve)."""
        with self._lock:
            mass = self.ctl.payload_mass
        try:
            fk = forward_kinematics(self.crane, q, mass, guess=self._guess)
        except ValueError:
            return
        self._guess = [*fk.p, fk.theta, fk.drum_angle]
        with self._lock:
            self.ctl.on_estimate(time.monotonic(), fk.end_effector)
        self.out.measured(fk)

    def _marker_steps(self, ik):
        arr = yield from marker_steps(self.crane, ik, self.out.frame, self.out.stamp())
        self.out.markers.publish(arr)

    def _diagnostics_steps(self):
        yield
        ctl, loop = self.ctl, self.loop
        level = 'ERROR' if ctl.estop or ctl.state == MotionState.ABORTED else 'OK'
        latest = self.watch.latest
        self.out.report({
            'compensation': self.p('compensation'), 'sway_shaping': self.p('sway_shaping'),
            'payload_mass': ctl.payload_mass, 'missed_cycles': loop.missed,
            'cycles': loop.cycles, 'bridge_following': ctl.following,
            'winch_states_flagged': self.watch.rejected, 'last_flagged': self.watch.reason,
            'winch_states': 'none' if latest is None else
            f'{time.monotonic() - latest[0]:.3f} s old'},
            level, f'{ctl.state.value}: {ctl.detail}')

    def close_on_exit(self):
        """Stop the control loop before the node goes (called by cdpc_ros.ros.spin.run)."""
        self.loop.stop()
        self._solver.stop()
        self.goals.destroy()
        if self.bridge is not None:
            self.bridge.destroy()
        with self._lock:
            self.ctl.plan = None          # no ruckig trajectory outlives the node

    def destroy_node(self):
        """Stop the winch-state thread and its helper node, then destroy this node."""
        self._states.destroy()
        return super().destroy_node()


def main(args=None):
    """Run the kinematics node (``ros2 run cdpc_ros kinematics_node``)."""
    raise SystemExit(run(KinematicsNode, args))


if __name__ == '__main__':
    main()
