# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's command follower: motor commands in, drive targets or a halt out.

Pure logic (no ROS, no threads, no bus): time is passed in, in seconds of the bridge's own
monotonic clock, and winch angles are in rad. The motor bridge calls
:meth:`CommandFollower.on_command` when a command arrives and :meth:`CommandFollower.sync` at
every SYNC, and sends the targets these return.

The rules, all judged by the bridge's clock and limits, never by the sender's stamps:

- **Capture.** After :meth:`~CommandFollower.reset` (activate, enable, recover) the targets rest
  at the drives' position and only a command stream that starts there is followed; a far command
  is ignored (``waiting``), never approached.
- **Limits.** The targets obey ``max_velocity`` and ``max_acceleration`` at every SYNC, catch-ups
  included: a command is reached at the next SYNC when the limits allow it, otherwise the targets
  approach it at the limits, braking so that they stop on a command that stopped (no overshoot).
  Where the limits are active the three winches are scaled together (their joint-space step keeps
  its direction) whenever that is feasible.
- **SYNC grid.** Each SYNC's targets stand for one cycle of plan time after the last SYNC's,
  not for the SYNC's own time: a SYNC that goes out a little late (a loaded bridge) steps the
  plan by one cycle, as the drives (which ride on meanwhile) expect. The grid follows the SYNCs'
  phase by ``GRID_GAIN`` of each one's deviation; a SYNC more than half a cycle off is placed at
  its own time.
- **Jumps.** A command that moves farther from the last accepted command than ``jump_tolerance``
  x ``max_velocity`` x (the bridge's time since that command, at least one stream period per
  command sent since, + one cycle) is a jump. The commands sent since are counted by the DDS
  publication sequence numbers (lost commands, a starved receiver), not by the sender's stamps.
- **Lag.** Targets that trail the command by more than ``max_lag`` x ``max_velocity`` halt.
- **Chatter.** More than ``chatter_reversals`` direction reversals of one winch's command, each a
  swing of at least ``chatter_amplitude``, within ``chatter_window`` halt.
- **Range.** A command outside ``[min_angle, max_angle]`` halts; the targets never leave it.
- **Velocity field.** A commanded velocity above ``max_velocity`` or not finite halts; the field
  is the feed-forward of the approach; where it is empty the follower estimates it from the
  positions and their arrival times, which makes a catch-up less exact.
- **Late commands.** A command with a velocity field overdue by more than the stream's period
  is carried on at its commanded velocity (and braking, to rest, if it was braking) for at most
  ``extrapolation`` s, so that a stream that is only late is not braked toward; then the targets
  stop where it was going.
- **Watchdog.** No command for ``command_timeout``: the targets stop (decelerate at the
  acceleration limit) and hold; a later command is judged as any other.
- **Halt.** A halt is latched until :meth:`~CommandFollower.reset`. The targets never move
  toward the offending command: they decelerate at the acceleration limit from their present
  velocity, all winches together, and at rest they stay put.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from cdpc_ros.bridge_core.command_stream import CommandStream
from cdpc_ros.bridge_core.follower_limits import (_fmt, _ReversalCounter, braking_speed,
                                                  check_command)
from cdpc_ros.bridge_core.follower_limits import (FollowerLimits, scaled_velocity, step,
                                                  stopping_distance)

__all__ = ['CommandFollower', 'FollowerLimits']


class CommandFollower:
    """Turn a stream of winch commands into drive targets under the bridge's own rules.

    Parameters
    ----------
    limits : FollowerLimits
    position : array_like, shape (n,)
        The drives' position (rad): the targets start there, at rest.

    Attributes
    ----------
    targets : ndarray, shape (n,)
        Targets the drives took at the last SYNC (rad).
    velocity : ndarray, shape (n,)
        Their velocity over the last cycle (rad/s).
    halted : str
        Why the follower halted ('' while it follows); latched until reset.
    waiting : bool
        Commands arrive that do not start at the targets (not captured): ignored.
    captured : bool
        Following a command stream that started at the targets.
    watchdog : bool
        No command for command_timeout: the targets stopped.
    lag : float
        How far the targets trail the command after the last SYNC (rad, largest winch).

    The arithmetic is on Python floats: for three winches it is several times faster than numpy
    (the follower runs at every command and every SYNC).
    """

    def __init__(self, limits: FollowerLimits, position: ArrayLike):
        self.limits = limits
        self.max_lag_seen = 0.0
        self.catch_up_cycles = 0
        self.lost = 0              # commands that never arrived (by their sequence numbers)
        self.reset(position)

    # -- state ----------------------------------------------------------------------------------
    def reset(self, position: ArrayLike) -> None:
        """Rest at ``position`` (rad) and wait for a stream that starts there; clear a halt."""
        x = [float(v) for v in np.asarray(position, dtype=float).ravel()]
        if np.ndim(position) != 1 or not all(math.isfinite(v) for v in x):
            raise ValueError(f'position must be finite winch angles, got {position!r}')
        self._x, self._v = x, [0.0] * len(x)
        self._v_before = list(self._v)     # the targets' velocity the cycle before
        self.halted = ''
        self.waiting = False
        self.captured = False
        self.watchdog = False
        self.lag = 0.0
        self._pending = None       # (targets, velocity, limited) computed since the last SYNC
        self._grid = None          # the plan time the last SYNC's targets stand for (s)
        self._at = None            # the plan time of the targets computed since (s)
        self.stream = CommandStream(self.limits)   # the accepted commands, their period and time
        self._reversals = [_ReversalCounter(self.limits.chatter_amplitude) for _ in x]

    @property
    def targets(self) -> np.ndarray:
        """Targets the drives took at the last SYNC (rad)."""
        return np.array(self._x)

    @property
    def velocity(self) -> np.ndarray:
        """The targets' velocity over the last cycle (rad/s)."""
        return np.array(self._v)

    @property
    def stopped(self) -> bool:
        """Whether the targets are at rest."""
        return not any(self._v)

    def halt(self, reason: str) -> str:
        """Halt (latched): the targets decelerate (jerk-limited, see _stop) and hold.

        Returns the reason. A second halt keeps the first reason.
        """
        if not self.halted:
            self.halted = str(reason)
            self.lag = 0.0
        self._pending = None
        return self.halted

    def take_over(self, position: ArrayLike, velocity: ArrayLike,
                  velocity_before: ArrayLike) -> None:
        """Go on from targets another source sent (a trajectory), then stop and hold.

        ``position`` (rad) and ``velocity`` (rad/s) are the last targets sent and their velocity
        over the last cycle, ``velocity_before`` the one of the cycle before: the targets
        decelerate from there, jerk-limited (see _stop), and hold where they stop, waiting for a
        stream that starts there, as after :meth:`reset`.
        """
        self.reset(position)
        self._v = [float(v) for v in velocity]
        self._v_before = [float(v) for v in velocity_before]

    def hold(self, position: ArrayLike) -> None:
        """Hold ``position`` at rest: the drives stopped by themselves (quick stop).

        Latches a halt (``'quick stop'``) unless one is latched already.
        """
        self.halt('quick stop')
        self._x = [float(v) for v in position]
        self._v = [0.0] * len(self._x)
        self._v_before = list(self._v)

    # -- commands -------------------------------------------------------------------------------
    def on_command(self, now: float, q: ArrayLike, qd: ArrayLike | None = None, lost: int = 0,
                   stamp: float | None = None) -> str:
        """Judge a command that arrived at ``now``; returns a halt reason or ''.

        Parameters
        ----------
        now : float
            Arrival time on the bridge's monotonic clock (s).
        q : array_like, shape (n,)
            Commanded winch angles (rad).
        qd : array_like, shape (n,), optional
            Commanded winch velocities (rad/s): the approach's feed-forward.
        lost : int
            Commands the sender published since the last one that never arrived (the DDS
            publication sequence numbers tell): each stands for one more stream period.
        stamp : float, optional
            The command's header stamp (s, the sender's clock): the time it is meant for.
            Stamps that increase place each command on the bridge's clock at ``stamp +
            offset``, the offset the smallest transport delay seen (see
            :meth:`CommandClock.place`);
            without them (0, None, or not increasing) the arrivals and the stream's period do.

        After it, :meth:`next_targets` gives the targets the next SYNC should apply.
        """
        lim = self.limits
        if self.halted:
            return self.halted
        n = len(self._x)
        q, qd, why = check_command(lim, n, q, qd)
        if why:
            return self.halt(why)
        x = self._x
        if not self.captured:
            # only a stream that starts at the targets is followed; a far one is never approached
            if max(abs(a - b) for a, b in zip(q, x)) > lim.jump_tolerance * lim.max_step:
                self.waiting = True
                return ''
            self.captured, self.waiting = True, False
        elif self.stream.command is not None:
            # the bridge's time since the last command, at least the stream's own period
            # (commands that arrive bunched each still stand for one period of the commander)
            t_last, q_last, _ = self.stream.command
            period = self.stream.period or 0.0
            span = max(now - t_last, (1 + max(int(lost), 0)) * period, 0.0) + lim.cycle
            self.lost += max(int(lost), 0)
            reach = lim.jump_tolerance * lim.max_velocity * span
            moved = [abs(a - b) for a, b in zip(q, q_last)]
            i = max(range(n), key=moved.__getitem__)
            if moved[i] > reach:
                return self.halt(
                    f'winch {i + 1}: command jumps {_fmt(q[i] - q_last[i])} rad in '
                    f'{span * 1e3:.1f} ms of the bridge\'s time since the last command, more than '
                    f'jump_tolerance x winches.max_velocity allows ({_fmt(reach)} rad)')
        lag = max(abs(a - b) for a, b in zip(q, x))
        limit = lim.max_lag * lim.max_velocity
        if lag > limit + lim.max_step:
            return self.halt(f'the command is {_fmt(lag)} rad from the drive targets, more than '
                             f'max_lag x winches.max_velocity ({_fmt(limit)} rad): a gap in the '
                             'command stream, or a commander faster than the winches')
        since = now - lim.chatter_window
        for i, (counter, qi) in enumerate(zip(self._reversals, q)):
            counter.add(now, qi)
            if counter.times:
                count = counter.count(since)
                if count > lim.chatter_reversals:
                    return self.halt(f'winch {i + 1}: the command reversed {count} times within '
                                     f'{_fmt(lim.chatter_window)} s (more than '
                                     f'chatter.max_reversals = {lim.chatter_reversals}): chatter')
        self.stream.accept(now, q, qd, lost, stamp)
        self.watchdog = False
        self._pending = None
        return ''

    # -- the cycle ------------------------------------------------------------------------------
    def next_targets(self, now: float) -> np.ndarray:
        """Targets for the next SYNC (rad), from the state at the last SYNC.

        The same until the next command or SYNC: the caller sends them when a command arrives.
        """
        if self._pending is None:
            self._pending = self._plan(now)
        return np.array(self._pending[0])

    def sync(self, now: float) -> tuple[np.ndarray, bool]:
        """Commit the targets that the SYNC going out at ``now`` applies.

        Returns
        -------
        targets : ndarray, shape (n,)
            What the drives apply at this SYNC (rad).
        fresh : bool
            True when no command since the last SYNC computed them (the caller has not sent
            them yet).
        """
        command = self.stream.command
        if command is not None and not self.halted and not self.watchdog \
                and now - command[0] > self.limits.command_timeout:
            self.watchdog = True
            self._pending = None
        fresh = self._pending is None
        targets, velocity, limited = self._plan(now) if fresh else self._pending
        self._pending = None
        # the plan time the next targets step from: the time these stand for, pulled a fraction
        # of the way to this SYNC's own (a late loop is followed in phase, its jitter is not);
        # targets for a time more than half a cycle off (before the first SYNC) anchor it here
        at = self._at
        if at is None or abs(now - at) > 0.5 * self.limits.cycle:
            self._grid = now
        else:
            self._grid = at + self.GRID_GAIN * (now - at)
        following = command is not None and self.captured and not self.halted \
            and not self.watchdog
        if limited and following:
            self.catch_up_cycles += 1
        self._v_before = self._v
        self._x, self._v = targets, velocity
        self.lag = max(abs(a - b) for a, b in zip(self.stream.aim(now)[0], targets)) if following \
            else 0.0
        self.max_lag_seen = max(self.max_lag_seen, self.lag)
        return np.array(targets), fresh

    def _plan(self, now):
        """(targets, velocity, limited) for the next SYNC, as lists."""
        self._at = self._sync_time(now)
        if self.halted or self.watchdog or self.stream.command is None or not self.captured:
            return self._stop()
        lim = self.limits
        x, v, dt = self._x, self._v, lim.cycle
        at = self._at
        q, vf = self.stream.aim(at)
        a, vmax = lim.max_acceleration, lim.max_velocity
        da = a * dt
        want, lo, hi = [], [], []
        for xi, vi, qi, wi in zip(x, v, q, vf):
            want.append((qi - xi) / dt)                  # on the command at the next SYNC
            low, high = max(vi - da, -vmax), min(vi + da, vmax)
            # approaching the command: never faster than stops where the command itself would
            # stop if it braked at the acceleration limit from its present velocity
            es = qi + math.copysign(stopping_distance(abs(wi), a, dt), wi) - xi
            brake = braking_speed(abs(es), a, dt)
            alow = -brake if es < 0 else -math.inf
            ahigh = brake if es > 0 else math.inf
            low2, high2 = max(low, alow), min(high, ahigh)
            if low2 > high2:
                # the approach asks for more than the acceleration limit gives (arrived too
                # fast): the limit comes first, the closest velocity it allows
                low2 = high2 = min(max(ahigh if es > 0 else alow, low), high)
            lo.append(low2)
            hi.append(high2)
        if all(l <= w <= h for w, l, h in zip(want, lo, hi)):
            return step(lim, x, want, limited=False)
        return step(lim, x, scaled_velocity(v, want, lo, hi), limited=True)

    #: How much of a SYNC's deviation from the plan-time grid the grid takes up per SYNC.
    GRID_GAIN = 0.2

    def _sync_time(self, now):
        """Return the plan time the targets of the next SYNC stand for (s).

        One cycle after the last SYNC's (its grid time, see :meth:`sync`), not the SYNC's own
        time: each SYNC steps the targets by one cycle of the plan, so a SYNC that goes out a
        millisecond late (the drives ride on at their velocity meanwhile) asks for no more
        velocity than the plan does, where stepping to its own time asked for 1.2x and met the
        acceleration limit (a held-back cycle, then a catch-up: a kink in a shaped profile). A
        SYNC later than half a cycle (a missed cycle, a stall) is placed at its own time, and the
        targets catch up within the limits.
        """
        if self._grid is None:
            return now
        expected = self._grid + self.limits.cycle
        return now if now - expected > 0.5 * self.limits.cycle else expected

    def _stop(self):
        """Decelerate, all winches together; at rest, stay put.

        The fastest winch's deceleration rises by ``stop_jerk`` x cycle per cycle from the one of
        the last cycle (none if it was not slowing down) to the acceleration limit.
        """
        lim, v = self.limits, self._v
        fastest = max((abs(w) for w in v), default=0.0)
        if fastest == 0.0:
            return list(self._x), list(v), False
        decel = lim.max_acceleration
        if math.isfinite(lim.stop_jerk):
            before = max((abs(w) for w in self._v_before), default=0.0)
            slowing = max(0.0, (before - fastest) / lim.cycle)
            decel = min(decel, slowing + lim.stop_jerk * lim.cycle)
        keep = max(0.0, 1.0 - decel * lim.cycle / fastest)
        return step(lim, self._x, [w * keep for w in v], limited=False)
