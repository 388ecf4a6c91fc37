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

import math

import numpy as np

from .model.kinematics import forward_kinematics, inverse_kinematics
from .motion import MotionState, SlewLimiter

#: Longest time (control periods) since the last command that a late cycle's command covers at
#: the slew rate. A control loop that ran late skips ahead to the plan's present sample: within
#: this reach, the command is that sample (the bridge's jitter buffer joins it to the one
#: before); beyond it the command trails the plan and catches up at the slew rate. Three
#: periods at the slew rate (0.9 winches.max_velocity) stay below the motor bridge's jump test
#: for commands however bunched they arrive (jump_tolerance 1.5 x max_velocity x one stream
#: period and one cycle): a late cycle is never a jump.
LATE_CYCLE_REACH = 3


class WinchWatch:
    """Plausibility of measured winch angles: jumps beyond the drives' limits are flagged.

    A sample is implausible when it is not finite or moves from the last plausible one faster
    than ``max_velocity`` allows over the time between their stamps (the bridge's SYNC times,
    plus ``slack`` s), or when its stamp is not later than that one's, or when the stamp is more
    than ``max_ahead`` s ahead of or ``max_age`` s behind the receiver's clock (a stamp in the
    far future would otherwise make every true sample after it look older).
    """

    #: How old (s) a sample's stamp may be by the receiver's clock (the default max_age).
    MAX_AGE = 2.0

    def __init__(self, max_velocity, slack=0.005, max_ahead=0.5, max_age=MAX_AGE):
        self.max_velocity, self.slack = float(max_velocity), float(slack)
        self.max_ahead, self.max_age = float(max_ahead), float(max_age)
        self.latest = None          # (arrival time, q) of the last plausible sample
        self.stamp = None           # its stamp
        self.run = 0                # plausible samples in a row
        self.rejected = 0
        self.reason = ''            # why the last flagged sample was flagged

    def add(self, stamp, q, now=None, clock=None):
        """Judge a sample stamped ``stamp`` (s), arrived at ``now``; '' if plausible.

        ``clock`` is the receiver's clock in the stamps' time base (s; None: not checked).
        """
        now = stamp if now is None else now
        q = np.asarray(q, dtype=float)
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            return self._reject(f'winch state {q.tolist()} is not three finite angles')
        if clock is not None and not clock - self.max_age <= stamp <= clock + self.max_ahead:
            return self._reject(f'winch state stamped {stamp - clock:+.4g} s from this node\'s '
                                f'clock (expected within -{self.max_age:g}..+{self.max_ahead:g} '
                                's)')
        if self.latest is not None:
            dt = stamp - self.stamp
            if dt <= 0:
                return self._reject(f'winch state stamped {dt * 1e3:.1f} ms after the last one')
            reach = self.max_velocity * (dt + self.slack)
            jump = float(np.max(np.abs(q - self.latest[1])))
            if jump > reach:
                # a real drive cannot move that far: flag it, do not solve for it; a run of
                # samples that agree with each other is accepted again
                self.run = 0
                return self._reject(f'winch state jumps {jump:.4g} rad in {dt * 1e3:.0f} ms, '
                                    f'more than the winches can move ({reach:.4g} rad at '
                                    'winches.max_velocity)')
        self.latest, self.stamp = (now, q), stamp
        self.run += 1
        return ''

    def reset(self):
        """Forget the samples (the bridge restarted, or samples were refused for long)."""
        self.latest, self.stamp, self.run = None, None, 0

    def _reject(self, reason):
        self.rejected += 1
        self.reason = reason
        return reason


class CommandLog:
    """The winch commands sent over the last ``span`` s: a ring of (time, q).

    Parameters
    ----------
    span : float
        How long the commands are kept (s).
    period : float
        The time between two commands (s): the ring holds ``span / period`` of them.
    """

    def __init__(self, span, period):
        self.size = max(2, int(math.ceil(span / period)) + 1)
        self.t = np.full(self.size, -np.inf)
        self.q = None
        self._i = 0

    def clear(self):
        """Forget every command."""
        self.t[:] = -np.inf

    def append(self, t, q):
        """Keep the command q (rad) sent at t (s)."""
        if self.q is None:
            self.q = np.zeros((self.size, len(q)))
        self.t[self._i], self.q[self._i] = t, q
        self._i = (self._i + 1) % self.size

    def between(self, t0, t1):
        """Return the commands sent in [t0, t1], shape (k, n) (in no particular order)."""
        if self.q is None:
            return np.zeros((0, 0))
        return self.q[(self.t >= t0) & (self.t <= t1)]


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
        self.tracking_tolerance = float(tracking_tolerance)
        self.tracking_timeout = float(tracking_timeout)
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
        self.history = float(history)
        self.tracking_window = tracking_window      # makes _sent, the commands sent
        self._off_since = None
        self._last_step = None

    @property
    def tracking_window(self):
        """How far back (s) from its measurement a sample is compared with the commands."""
        return self._window

    @tracking_window.setter
    def tracking_window(self, seconds):
        seconds = float(seconds)
        if not seconds > 0.0:
            raise ValueError(f'tracking_window must be > 0 s, got {seconds}')
        self._window = seconds
        old = getattr(self, '_sent', None)
        self._sent = CommandLog(seconds + self.history, self.period)
        if old is not None and old.q is not None:       # keep what was sent, oldest first
            for i in np.argsort(old.t):
                if np.isfinite(old.t[i]):
                    self._sent.append(old.t[i], old.q[i])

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
        self._sent.clear()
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
        self._off_since = None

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
        self._sent.append(now, q)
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
            placed by :class:`~cdpc_ros.stamps.StampClock`); default ``now``. The sample is
            compared with the commands of the ``tracking_window`` before it, so that a late
            arrival is not taken for a lag of the winches, and ``tracking_timeout`` is
            counted in measured time.
        """
        if self.state not in (MotionState.MOVING, MotionState.STOPPING):
            self._off_since = None
            return
        at = now if at is None else min(float(at), now)
        half = 0.5 * self.period
        sent = self._sent.between(at - self._window - half, at + half)
        if not len(sent):       # nothing sent in its window: measured before the motion
            return
        off = float(np.abs(sent - np.asarray(q, float)).max(axis=1).min())
        if off <= self.tracking_tolerance:
            self._off_since = None
            return
        if self._off_since is None:
            self._off_since = at
        elif at - self._off_since >= self.tracking_timeout:
            self.abort(f'the winches do not follow the commands: {off:.3f} rad from every '
                       f'command of the {self._window * 1e3:.0f} ms before each measurement, '
                       f'for {(at - self._off_since) * 1e3:.0f} ms of measurements '
                       f'(tracking_tolerance {self.tracking_tolerance} rad)')

    def feedback(self):
        """Return (phase, progress, payload estimate xy or None) of the running goal."""
        est = None if self.estimate is None else self.estimate[1]
        return self.detail, self.progress, est


__all__ = ['CommandLog', 'MotionController', 'WinchWatch']
