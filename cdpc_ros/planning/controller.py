# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's motion controller, without ROS: time and measurements passed in.

It holds the running plan and turns it, every control cycle, into winch commands through the
compensated inverse kinematics and a slew limiter (:meth:`MotionController.step`). Around that:

- it starts only from a measured pose (:meth:`~MotionController.start_from`), or from home when
  told there is no bridge (:meth:`~MotionController.start_home`); before that it waits;
- it accepts a goal only when it holds a pose, the bridge follows its commands and no emergency
  stop is active (:meth:`~MotionController.refusal`);
- it aborts when the bridge stops following, when the measured winch angles leave the commands
  by more than ``tracking_tolerance`` for ``tracking_timeout``, or on an emergency stop;
- a goal is done only when the payload estimated from the measured angles is within
  ``goal_tolerance`` of its target, within ``settle_timeout`` of the plan's end; otherwise the
  goal is aborted with the distance (without a bridge, ``verify_goals`` False, at the plan's
  end);
- a cancel replaces the rest of the plan by a jerk-limited stop (:meth:`~MotionController.cancel`).
"""

import numpy as np

from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.planning.motion import MotionState, SlewLimiter
from cdpc_ros.planning.tracking import TrackingCheck

#: Longest time (control periods) since the last command that a late cycle's command covers at
#: the slew rate. A control loop that ran late skips ahead to the plan's present sample: within
#: this reach, the command is that sample (the bridge's jitter buffer joins it to the one
#: before); beyond it the command trails the plan and catches up at the slew rate. Three
#: periods at the slew rate (0.9 winches.max_velocity) stay below the motor bridge's jump test
#: for commands however bunched they arrive (jump_tolerance 1.5 x max_velocity x one stream
#: period and one cycle): a late cycle is never a jump.
LATE_CYCLE_REACH = 3


class MotionController:
    """State, plan and command stream of the kinematics node (see the module docstring).

    Parameters
    ----------
    crane : CraneParams
    rate : float
        Control rate (Hz).
    command_slew : float
        Largest command rate as a fraction of winches.max_velocity.
    goal_tolerance, tracking_tolerance : float
        (m of payload, rad of winch)
    tracking_timeout, settle_timeout : float
        (s)
    tracking_window : float
        How far back (s) from the time a sample was measured it is compared with the
        commands: the drives reach a command through the bridge's timeline and their own
        following, and trail it by up to that long.
    history : float
        How old (s) a measured sample may be when it arrives: the commands are kept this much
        longer than the window (the winch states' way back, a starved receiver).
    """

    def __init__(self, crane, rate, command_slew=0.9, goal_tolerance=0.002,
                 tracking_tolerance=2.0, tracking_timeout=0.5, settle_timeout=2.0,
                 tracking_window=0.3, history=2.0):
        self.crane = crane
        self.period = 1.0 / float(rate)
        self.slew = SlewLimiter(command_slew * crane.winch_max_velocity,
                                LATE_CYCLE_REACH * self.period)
        self.goal_tolerance = float(goal_tolerance)
        self.tracking = TrackingCheck(self.period, tracking_tolerance, tracking_timeout,
                                      tracking_window, history)
        self.settle_timeout = float(settle_timeout)
        self.state, self.detail = MotionState.WAITING, 'waiting for winch states from the bridge'
        self.goal, self.progress, self.target = '', 0.0, None
        self.plan, self.plan_t0 = None, 0.0
        self.task = self.ik = None
        self.payload_mass = 0.0
        self.estop = False
        self.following = False
        self.verify_goals = True       # a goal is done only on the measured payload
        self.estimate = None           # (time, payload xy) from the measured angles
        self.result = None             # (success, message) of the last goal
        self._last_step = None

    # -- poses ----------------------------------------------------------------------------------
    @property
    def holding(self):
        """Whether it has a pose (it started from a measured one, or from home)."""
        return self.task is not None

    def start_from(self, fk, q, payload_mass):
        """Hold the pose of measured winch angles q (rad) with its forward solution fk."""
        self.payload_mass = float(payload_mass)
        self.task = np.array([fk.end_effector[0], fk.p[1], fk.hoist_length])
        self.ik, self._hold = None, None
        self.slew.reset(q)
        self.tracking.clear()
        self.state, self.detail = MotionState.IDLE, 'holding the measured pose'

    def start_home(self, task, ik, payload_mass):
        """Hold a pose given in task space (no bridge: start_from_home)."""
        self.payload_mass = float(payload_mass)
        self.task, self.ik, self._hold = np.asarray(task, float), ik, None
        self.slew.reset(ik.motor_angles)
        self.state, self.detail = MotionState.IDLE, 'holding the home pose (start_from_home)'

    def lose_pose(self, why):
        """Forget the pose (the bridge restarted or stopped following): wait for a measured one."""
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            self.abort(why)
        self.task = self._hold = None
        self.state, self.detail = MotionState.WAITING, why

    # -- goals ----------------------------------------------------------------------------------
    def refusal(self):
        """Say why a goal cannot start now ('' when it can)."""
        if self.estop:
            return 'refused: emergency stop is active (publish false on cdpc/estop)'
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            return (f'refused: busy with {self.goal} ({100 * self.progress:.0f} % done); wait '
                    'for it to end, cancel it, or send cdpc/estop')
        if not self.holding:
            return f'refused: no pose yet ({self.detail})'
        if not self.following:
            return f'refused: the motor bridge does not follow the commands ({self.detail})'
        return ''

    def begin(self, plan, goal, target, now):
        """Start a checked plan for a goal whose payload target is ``target`` (xy)."""
        self.plan, self.plan_t0, self.goal = plan, now, goal
        self._hold = None
        self.target = np.asarray(target, float)
        self.progress, self.result = 0.0, None
        self.state, self.detail = MotionState.MOVING, plan.segments[0].label
        self.tracking.rest()

    def cancel(self, now, limits):
        """Replace the rest of the plan by a jerk-limited stop; returns (plan, from time).

        Raises ValueError if no goal runs or the stop cannot be planned.
        """
        if self.state != MotionState.MOVING or self.plan is None:
            raise ValueError('no goal to cancel')
        t = now - self.plan_t0
        stop = self.plan.stopped(t, limits)
        return stop, t

    def stop_with(self, plan, reason=None):
        """Run a checked stop plan (from :meth:`cancel`).

        The goal then ends canceled, or aborted with ``reason`` if one is given.
        """
        self.plan, self._stop_reason = plan, reason
        self.state, self.detail = MotionState.STOPPING, 'stopping'

    _stop_reason = None

    def abort(self, reason):
        """Abort the motion: hold the last command.

        The last command is the slew limiter's output, which trails the plan when cycles come
        late: that command is held exactly (not the plan's last sample, which the winches would
        otherwise move on toward), and the pose a next plan starts from becomes its equilibrium
        (forward model, warm-started). If it has no equilibrium the pose stays the plan's last
        sample, which a next plan then reaches through the slew limiter.
        """
        if self.state in (MotionState.MOVING, MotionState.STOPPING):
            self.result = (False, reason)
        self.plan = None
        self.state, self.detail = MotionState.ABORTED, reason
        q = self.slew.value
        if q is None or self.ik is None:
            return
        self._hold = q.copy()
        if np.array_equal(q, self.ik.motor_angles):
            return
        ik = self.ik
        try:
            fk = forward_kinematics(self.crane, q, self.payload_mass,
                                    guess=[*ik.p, ik.theta, ik.drum_angle])
        except ValueError as err:
            self.detail = f'{reason}; the held command has no equilibrium ({err})'
            return
        self.task = np.array([fk.end_effector[0], fk.p[1], fk.hoist_length])
        self.ik = None

    _hold = None     # winch angles (rad) held since an abort, until the next plan or pose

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
        """Take the bridge's state: a motion aborts when the bridge stops following.

        With ``abort=False`` the running motion is left to its caller (a planned stop).
        """
        was, self.following = self.following, bool(following)
        moving = self.state in (MotionState.MOVING, MotionState.STOPPING)
        if was and not self.following and moving and abort:
            self.abort(f'the motor bridge stopped following: {why}')

    # -- the cycle ------------------------------------------------------------------------------
    def step(self, now, mode):
        """Return the winch command (q, qd) of this cycle, or None before a pose exists.

        Raises ValueError when the inverse kinematics fails (the caller aborts); after an abort
        the held command is returned even when the pose has no solution (``ik`` stays None).
        """
        if not self.holding:
            return None
        if self.plan is not None:
            t = now - self.plan_t0
            seg, task, _ = self.plan.sample(t)
            self.detail = seg.label if self.state == MotionState.MOVING else 'stopping'
            self.payload_mass = self.plan.mass_at(t)
            duration = self.plan.duration
            self.progress = min(1.0, t / duration) if duration else 1.0
            self.task = task
            self.ik = inverse_kinematics(self.crane, (task[0], 0.0), self.payload_mass, task[1],
                                         mode, theta_guess=None if self.ik is None
                                         else self.ik.theta, hoist_length=task[2])
            if t >= duration:
                self._finish_plan(now, t - duration)
        elif self.ik is None:
            try:
                self.ik = inverse_kinematics(self.crane, (self.task[0], 0.0), self.payload_mass,
                                             self.task[1], mode, hoist_length=self.task[2])
            except ValueError:
                if self._hold is None:
                    raise                 # held: the command needs no solution (monitors do)
        dt = self.period if self._last_step is None else now - self._last_step
        self._last_step = now
        q, qd = self.slew.step(self.ik.motor_angles if self._hold is None else self._hold, dt)
        self.tracking.sent(now, q)
        return q, qd

    def _finish_plan(self, now, late):
        if self.state == MotionState.STOPPING:
            self.plan = None
            if self._stop_reason:
                self.result = (False, self._stop_reason)
                self.state, self.detail = MotionState.ABORTED, self._stop_reason
            else:
                self.result = (False, 'canceled')
                self.state, self.detail = MotionState.IDLE, f'{self.goal} canceled'
            return
        if not self.verify_goals:       # no measurement (start_from_home): the plan's end
            self.plan = None
            self.progress = 1.0
            self.result = (True, 'done by the plan (no measured winch angles to check it)')
            self.state, self.detail = MotionState.IDLE, f'{self.goal} done'
            return
        self.detail = 'settling on the target'
        error = self.goal_error()
        if error is not None and error <= self.goal_tolerance:
            self.plan = None
            self.progress = 1.0
            self.result = (True, '')
            self.state, self.detail = MotionState.IDLE, f'{self.goal} done'
        elif late > self.settle_timeout:
            where = 'no estimate of the payload' if error is None else \
                f'{error * 1e3:.2f} mm from the target'
            self.abort(f'{self.goal} ended {where} (goal_tolerance '
                       f'{self.goal_tolerance * 1e3:.2f} mm)')

    def goal_error(self):
        """Return the distance (m) of the payload estimate to the goal's target, or None."""
        if self.target is None or self.estimate is None:
            return None
        t, xy = self.estimate
        if self._last_step is not None and self._last_step - t > 0.5:
            return None               # stale: the winch states stopped
        return float(np.hypot(*(np.asarray(xy) - self.target)))

    def on_estimate(self, now, payload):
        """Take the payload point (xy) from the forward model of the measured winch angles."""
        self.estimate = (now, np.asarray(payload, float))

    def on_measured(self, now, q, at=None):
        """Check that the measured winch angles follow the commands; abort if not.

        Parameters
        ----------
        now : float
            When the sample arrived (s, the controller's clock).
        q : array_like, shape (3,)
            Measured winch angles (rad).
        at : float, optional
            When the drives were sampled (s, the controller's clock: the winch state's stamp
            placed by :class:`~cdpc_ros.timing.stamps.StampClock`); default ``now``. The sample is
            compared with the commands of the ``tracking_window`` before it, so that a late
            arrival is not taken for a lag of the winches, and ``tracking_timeout`` is
            counted in measured time.
        """
        if self.state not in (MotionState.MOVING, MotionState.STOPPING):
            self.tracking.rest()
            return
        why = self.tracking.judge(now, q, at)
        if why:
            self.abort(why)

    def feedback(self):
        """Return (phase, progress, payload estimate xy or None) of the running goal."""
        est = None if self.estimate is None else self.estimate[1]
        return self.detail, self.progress, est


__all__ = ['MotionController']
