# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's motion controller, without ROS: time and measurements passed in.

A goal's checked plan is sent whole, as its winch trajectory (cdpc_ros.planning.samples), to the
motor bridge, which plays it on its own clock; this controller follows what the bridge reports
(its start, the seconds played, its end) and what the drives measure. Around that:

- it starts only from a measured pose (:meth:`~MotionController.start_from`), or from home when
  told there is no bridge (:meth:`~MotionController.start_home`, which then plays plans on its
  own clock); before that it waits;
- it accepts a goal only when it holds a pose, the bridge is ready for a trajectory and no
  emergency stop is active (:meth:`~MotionController.refusal`);
- it aborts when the bridge stops being ready, when the measured winch angles leave the
  trajectory by more than ``tracking_tolerance`` for ``tracking_timeout`` (judged at the winch
  states' stamps on the trajectory's timeline), or on an emergency stop: then ``cancel`` asks
  the node to stop the bridge's trajectory, and the pose must be measured again;
- a goal is done only when the payload estimated from the measured angles is within
  ``goal_tolerance`` of its target, within ``settle_timeout`` of the trajectory's end; otherwise
  it is aborted with the distance (without a bridge, ``verify_goals`` False, at the plan's end);
- a cancel (:meth:`~MotionController.stop`) is the bridge's jerk-limited stop; the goal ends
  canceled when the bridge says the winches are at rest.
"""

import numpy as np

from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.planning.motion import MotionState
from cdpc_ros.planning.tracking import moved_from, TrackingCheck


class MotionController:
    """State and plan of the kinematics node (see the module docstring).

    Parameters
    ----------
    crane : CraneParams
    rate : float
        Control rate (Hz): the plan's samples are one period apart.
    goal_tolerance, tracking_tolerance, tracking_timeout, settle_timeout : float
        (m of payload, rad of winch, s, s)
    tracking_window : float
        How far back (s) from the time a sample was measured it is compared with the
        trajectory: the drives reach a target through their own following.
    """

    def __init__(self, crane, rate, goal_tolerance=0.002, tracking_tolerance=2.0,
                 tracking_timeout=0.5, settle_timeout=2.0, tracking_window=0.3):
        self.crane = crane
        self.period = 1.0 / float(rate)
        self.goal_tolerance = float(goal_tolerance)
        self.tracking = TrackingCheck(self.period, tracking_tolerance, tracking_timeout,
                                      tracking_window)
        self.settle_timeout = float(settle_timeout)
        self.state, self.detail = MotionState.WAITING, 'waiting for winch states from the bridge'
        self.goal, self.progress, self.target = '', 0.0, None
        self.plan = self.samples = None
        self.task = self.ik = None
        self.held_q = None             # where the winches hold at rest (rad)
        self.payload_mass = 0.0
        self.estop = False
        self.following = False         # the bridge is ready for a trajectory
        self.stale = ''                # why the measured winch angles are stale ('' if fresh)
        self.verify_goals = True       # a goal is done only on the measured payload
        self.estimate = None           # (time, payload xy) from the measured angles
        self.result = None             # (success, message) of the last goal
        self.cancel = False            # the node must stop the bridge's trajectory
        self.start = None              # when the bridge started the trajectory (its clock, s)
        self._played = None            # (seconds played, when the bridge said so)
        self._plan_t0 = None           # without a bridge: when this controller started a plan
        self._ended = None             # when the trajectory reached its end (the settling)
        self._stop_reason = None
        self._held = (None, None, None, 0.0)    # the pose held before a goal began

    # -- poses ----------------------------------------------------------------------------------
    @property
    def holding(self):
        """Whether it has a pose (it started from a measured one, or from home)."""
        return self.task is not None

    def start_from(self, fk, q, payload_mass):
        """Hold the pose of measured winch angles q (rad) with its forward solution fk.

        The state says what ended last (canceled, aborted) until the next goal; a node that was
        waiting now holds.
        """
        self.payload_mass = float(payload_mass)
        self.task = np.array([fk.end_effector[0], fk.p[1], fk.hoist_length])
        self.ik, self.held_q = None, np.asarray(q, float).copy()
        if self.state == MotionState.WAITING:
            self.state, self.detail = MotionState.IDLE, 'holding the measured pose'
        elif 'holding the measured pose' not in self.detail:
            self.detail = f'{self.detail}; holding the measured pose'

    def start_home(self, task, ik, payload_mass):
        """Hold a pose given in task space (no bridge: start_from_home)."""
        self.payload_mass = float(payload_mass)
        self.task, self.ik = np.asarray(task, float), ik
        self.held_q = None if ik is None else ik.motor_angles.copy()
        self.state, self.detail = MotionState.IDLE, 'holding the home pose (start_from_home)'

    def lose_pose(self, why):
        """Forget the pose (the bridge restarted or stopped): wait for a measured one."""
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            self.abort(why)
        self.task = self.ik = self.held_q = None
        if self.state != MotionState.ABORTED:
            self.state, self.detail = MotionState.WAITING, why

    def leave_if_moved(self, q, tolerance):
        """Forget a pose held at rest that the measured angles q (rad) left; return how far."""
        drift = 0.0 if self.plan is not None else moved_from(self.held_q, q, tolerance)
        if drift:     # another commander moved the winches: a plan from here would start off
            self.lose_pose(f'the winches are {drift:.3f} rad from the pose held (another '
                           'commander moved them): the pose is measured again')
        return drift

    # -- goals ----------------------------------------------------------------------------------
    def refusal(self):
        """Say why a goal cannot start now ('' when it can)."""
        if self.estop:
            return 'refused: emergency stop is active (publish false on cdpc/estop)'
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            return (f'refused: busy with {self.goal} ({100 * self.progress:.0f} % done); wait '
                    'for it to end, cancel it, or send cdpc/estop')
        if not self.following:
            return f'refused: the motor bridge is not ready for a trajectory ({self.detail})'
        if self.stale:
            return f'refused: {self.stale}'
        if not self.holding:
            return f'refused: no pose yet ({self.detail})'
        return ''

    def begin(self, plan, samples, goal, target, now, local=False):
        """Start a checked plan, its samples sent to (and accepted by) the bridge.

        ``local``: nothing was sent (no bridge, or a plan shorter than two samples): the plan
        plays on this controller's clock from ``now``.
        """
        self._held = (self.task, self.ik, self.held_q, self.payload_mass)
        self.plan, self.samples, self.goal = plan, samples, goal
        self.target = np.asarray(target, float)
        self.progress, self.result, self.cancel = 0.0, None, False
        self.state, self.detail = MotionState.MOVING, plan.segments[0].label
        self.start, self._played, self._ended = None, (0.0, now), None
        self._plan_t0 = now if local or not self.verify_goals else None
        self._stop_reason = None
        self.tracking.rest()

    def refused(self, reason):
        """Take the bridge's refusal of the trajectory: nothing moved, the pose holds."""
        self.task, self.ik, self.held_q, self.payload_mass = self._held
        self.plan = self.samples = None
        self.progress, self.cancel = 0.0, False
        self.state, self.detail = MotionState.IDLE, reason

    def on_started(self, start, now):
        """Take the bridge's start of the trajectory, ``start`` s by its clock."""
        self.start = float(start)

    def on_progress(self, played, now):
        """Take the seconds of the trajectory the bridge has played (told at ``now``)."""
        if self.plan is not None:
            self._played = (float(played), now)

    def played(self, now):
        """Seconds of the trajectory the bridge plays now (its last word and the time since)."""
        if self._plan_t0 is not None:
            return now - self._plan_t0
        if self._played is None or self.samples is None:
            return 0.0
        t, at = self._played
        return min(t + max(now - at, 0.0), self.samples.duration)

    def on_ended(self, success, message, now):
        """End the bridge's trajectory: played to its end, or stopped (``message``: why)."""
        if self.plan is None:
            return
        if success:
            self._played = (self.samples.duration, now)
            self._ended = now
            self.detail = 'settling on the target'
            return
        if self.state == MotionState.STOPPING and self._stop_reason is None:
            self.result = (False, 'canceled')
            self.state, self.detail = MotionState.IDLE, f'{self.goal} canceled'
        else:
            self._end_early(self._stop_reason or f'the motor bridge stopped it: {message}')
        self.plan = self.samples = None
        self.task = self.ik = self.held_q = None    # the winches stopped early: measured again

    def stop(self, reason=None):
        """Stop the goal jerk-limited on the bridge; True if one ran (canceled, or ``reason``)."""
        if self.state != MotionState.MOVING:
            return False
        self.state, self.detail, self._stop_reason = MotionState.STOPPING, 'stopping', reason
        self.cancel = True
        return True

    def abort(self, reason):
        """Abort the goal now: the bridge's trajectory is stopped, the pose measured again."""
        moving = self.state in (MotionState.MOVING, MotionState.STOPPING)
        self._end_early(reason)
        if moving:
            self.cancel = True
            self.plan = self.samples = None
            self.task = self.ik = self.held_q = None

    def _end_early(self, reason):
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            self.result = (False, reason)
        self.state, self.detail = MotionState.ABORTED, reason

    def set_estop(self, active):
        """Set the emergency stop: it aborts at once and refuses goals until released."""
        if active and not self.estop:
            self.estop = True
            self.abort('emergency stop')
        elif not active and self.estop:
            self.estop = False
            if self.state == MotionState.ABORTED:
                self.state, self.detail = MotionState.IDLE, 'emergency stop released'

    def set_following(self, following, why='', abort=True):
        """Take the bridge's state: a motion aborts when it stops being ready (if ``abort``)."""
        was, self.following = self.following, bool(following)
        if was and not self.following and abort and self.state in (MotionState.MOVING,
                                                                   MotionState.STOPPING):
            self.abort(f'the motor bridge stopped: {why}')

    def set_stale(self, why):
        """Take why the winch angles are stale ('' if fresh): refuse goals, abort a running one."""
        was, self.stale = self.stale, why
        if why and not was and self.state in (MotionState.MOVING, MotionState.STOPPING):
            self.abort(why)

    # -- the cycle ------------------------------------------------------------------------------
    def step(self, now, mode):
        """Return (winch angles, velocities, pose) the crane is commanded now, or None.

        While a goal runs: the trajectory's sample the bridge plays now (``pose`` carries the
        platform, cable lengths and hoist of that sample); at rest: the held pose, solved once.
        Raises ValueError when the held pose has no inverse kinematics solution.
        """
        if not self.holding:
            return None
        if self.plan is not None and self.samples is not None:
            t = self.played(now)
            seg, task, _ = self.plan.sample(t)
            if self.state == MotionState.MOVING and self._ended is None:
                self.detail = seg.label
            self.task, self.payload_mass = task, self.plan.mass_at(t)
            duration = self.samples.duration
            # never back: the bridge's word can put the played time a little before the
            # time extrapolated from its last one
            self.progress = max(self.progress, min(1.0, t / duration) if duration else 1.0)
            pose = self.samples.pose(t)
            k = self.samples.index(t)
            qd = (self.samples.q[min(k + 1, len(self.samples.t) - 1)] - pose.motor_angles) \
                / self.period
            if self._plan_t0 is not None and t >= duration:
                self._ended = self._ended or now
            if self._ended is not None:
                self._finish_plan(now)
            return pose.motor_angles, qd, pose
        if self.ik is None:
            self.ik = inverse_kinematics(self.crane, (self.task[0], 0.0), self.payload_mass,
                                         self.task[1], mode, hoist_length=self.task[2])
        if self.held_q is None:
            self.held_q = self.ik.motor_angles.copy()
        return self.held_q, np.zeros(3), self.ik

    def _finish_plan(self, now):
        plan, samples = self.plan, self.samples
        if not self.verify_goals:       # no measurement (start_from_home): the plan's end
            self._done('done by the plan (no measured winch angles to check it)')
            return
        error = self.goal_error()
        if error is not None and error <= self.goal_tolerance:
            self._done('')
        elif now - self._ended > self.settle_timeout:
            where = 'no estimate of the payload' if error is None else \
                f'{error * 1e3:.2f} mm from the target'
            self._end_early(f'{self.goal} ended {where} (goal_tolerance '
                            f'{self.goal_tolerance * 1e3:.2f} mm)')
            self.plan = self.samples = None
            self.task = self.ik = self.held_q = None
        if plan is not None and self.plan is None and self.state == MotionState.IDLE:
            end = plan.segments[-1]
            self.task, self.ik = end.end.copy(), None
            self.held_q = samples.q[-1].copy()       # where the bridge holds: the last point
            self.payload_mass = plan.mass_at(plan.duration)

    def _done(self, message):
        self.progress = 1.0
        self.result = (True, message)
        self.state, self.detail = MotionState.IDLE, f'{self.goal} done'
        self.plan = self.samples = None

    def goal_error(self):
        """Return the distance (m) of the payload estimate to the goal's target, or None."""
        if self.target is None or self.estimate is None:
            return None
        return float(np.hypot(*(np.asarray(self.estimate[1]) - self.target)))

    def on_estimate(self, now, payload):
        """Take the payload point (xy) from the forward model of the measured winch angles."""
        self.estimate = (now, np.asarray(payload, float))

    def on_measured(self, now, q, stamp=None):
        """Check that the measured winch angles follow the trajectory; abort if not.

        ``stamp`` (s, the bridge's clock): when the drives were sampled; compared with the
        trajectory's samples of the ``tracking_window`` before it, a late arrival is no lag.
        """
        if self.state not in (MotionState.MOVING, MotionState.STOPPING) \
                or self.samples is None or self.start is None or stamp is None:
            self.tracking.rest()
            return
        t, half = float(stamp) - self.start, 0.5 * self.period
        why = self.tracking.judge(stamp, q, self.samples.between(
            t - self.tracking.window - half, t + half))
        if why:
            self.abort(why)

    def feedback(self):
        """Return (phase, progress, payload estimate xy or None) of the running goal."""
        return self.detail, self.progress, None if self.estimate is None else self.estimate[1]


def start_pose(crane, task, held_q, ik, mass, payload_mass):
    """(task state, winch angles) a plan starts from: the winches hold at ``held_q`` (rad).

    The task state is the equilibrium of those angles with ``payload_mass`` (the forward model,
    warm from ``ik``; where it has none, or the mass is the held ``mass``, the pose held
    ``task``), and the angles are where they hold (the plan's samples start there).
    """
    task = np.array(task, dtype=float)
    if held_q is not None and abs(float(payload_mass) - float(mass)) > 1e-12:
        try:
            fk = forward_kinematics(crane, held_q, payload_mass, guess=None if ik is None
                                    else [*ik.p, ik.theta, ik.drum_angle])
            task = np.array([fk.end_effector[0], fk.p[1], fk.hoist_length])
        except ValueError:
            pass
    return task, held_q


__all__ = ['MotionController', 'start_pose']
