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
- **Jumps.** A command that moves farther from the last accepted command than ``jump_tolerance``
  x ``max_velocity`` x (the bridge's time since that command + one cycle) is a jump.
- **Lag.** Targets that trail the command by more than ``max_lag`` x ``max_velocity`` halt.
- **Chatter.** More than ``chatter_reversals`` direction reversals of one winch's command, each a
  swing of at least ``chatter_amplitude``, within ``chatter_window`` halt.
- **Range.** A command outside ``[min_angle, max_angle]`` halts; the targets never leave it.
- **Velocity field.** A commanded velocity above ``max_velocity`` or not finite halts; the field
  is the feed-forward of the approach; where it is empty the follower estimates it from the
  positions and their arrival times, which makes a catch-up less exact.
- **Watchdog.** No command for ``command_timeout``: the targets stop (decelerate at the
  acceleration limit) and hold; a later command is judged as any other.
- **Halt.** A halt is latched until :meth:`~CommandFollower.reset`. The targets never move
  toward the offending command: they decelerate at the acceleration limit from their present
  velocity, all winches together, and at rest they stay put.
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

__all__ = ['CommandFollower', 'FollowerLimits']


@dataclass(frozen=True)
class FollowerLimits:
    """Limits and rules of a :class:`CommandFollower` (SI units, winch angles in rad).

    Attributes
    ----------
    cycle : float
        SYNC period (s).
    max_velocity : float
        Largest winch velocity (rad/s), ``winches.max_velocity``.
    max_acceleration : float
        Largest winch acceleration (rad/s^2), ``winches.max_acceleration``.
    min_angle, max_angle : float
        Winch angle range (rad), ``winches.min_angle`` / ``winches.max_angle``.
    command_timeout : float
        Watchdog (s).
    jump_tolerance : float
        Multiple of max_velocity a command may move by since the last accepted one (>= 1).
    max_lag : float
        Farthest the targets may trail the command, in seconds at max_velocity.
    chatter_reversals : int
        Reversals of one winch's command allowed within chatter_window.
    chatter_window : float
        (s)
    chatter_amplitude : float
        Smallest swing between two turning points that counts as a reversal (rad).
    """

    cycle: float
    max_velocity: float
    max_acceleration: float
    min_angle: float = -math.inf
    max_angle: float = math.inf
    command_timeout: float = 0.1
    jump_tolerance: float = 1.5
    max_lag: float = 0.25
    chatter_reversals: int = 4
    chatter_window: float = 1.0
    chatter_amplitude: float = 0.01

    def __post_init__(self):
        positive = ('cycle', 'max_velocity', 'max_acceleration', 'command_timeout',
                    'chatter_window', 'chatter_amplitude')
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not (math.isfinite(self.jump_tolerance) and self.jump_tolerance >= 1.0):
            raise ValueError(f'jump_tolerance must be >= 1, got {self.jump_tolerance!r}')
        if not (math.isfinite(self.max_lag) and self.max_lag >= 0.0):
            raise ValueError(f'max_lag must be >= 0 s, got {self.max_lag!r}')
        if not (isinstance(self.chatter_reversals, int) and self.chatter_reversals >= 1):
            raise ValueError(f'chatter_reversals must be an integer >= 1, got '
                             f'{self.chatter_reversals!r}')
        if not self.min_angle < self.max_angle:
            raise ValueError(f'min_angle {self.min_angle} must be below max_angle '
                             f'{self.max_angle}')

    @property
    def max_step(self):
        """Largest target step in one cycle (rad)."""
        return self.max_velocity * self.cycle


def _fmt(x):
    """Format a number for a message: 4 significant digits, never hundreds of digits."""
    return f'{x:.4g}' if math.isfinite(x) else str(x)


def braking_speed(distance, acceleration, cycle):
    """Largest speed (rad/s) from which discrete steps stop within ``distance`` (rad).

    With the speed lowered by ``acceleration * cycle`` every cycle and the position advanced by
    the speed of the cycle, a speed v covers ``cycle (v + (v - aT) + ...)``, about
    ``v^2 / (2 a) + v T / 2``; the root of that quadratic is returned (0 at distance 0).
    """
    at2 = 0.5 * acceleration * cycle
    return -at2 + math.sqrt(at2 * at2 + 2.0 * acceleration * max(distance, 0.0))


def stopping_distance(speed, acceleration, cycle):
    """Distance (rad) that discrete steps cover from ``speed`` while braking at ``acceleration``.

    The inverse of :func:`braking_speed`: ``v^2 / (2 a) + v T / 2``.
    """
    return speed * speed / (2.0 * acceleration) + 0.5 * speed * cycle


class _ReversalCounter:
    """Direction reversals of one signal whose swings are at least ``amplitude``."""

    def __init__(self, amplitude):
        self.amplitude = amplitude
        self.times = deque()
        self.last = None        # last value
        self.direction = 0      # +1 / -1 of the last move
        self.turn = None        # value at the last counted turning point (or the start)

    def add(self, t, value):
        if self.last is None:
            self.last = self.turn = value
            return
        move = value - self.last
        if move == 0.0:
            return
        direction = 1 if move > 0 else -1
        if self.direction and direction != self.direction:
            # self.last was a turning point: a reversal if the swing into it was large enough
            if abs(self.last - self.turn) >= self.amplitude:
                self.times.append(t)
            self.turn = self.last
        self.direction = direction
        self.last = value

    def count(self, since):
        while self.times and self.times[0] < since:
            self.times.popleft()
        return len(self.times)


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
    """

    #: Commands whose inter-arrival times give the stream's period (the feed-forward estimate).
    STREAM_SAMPLES = 16

    def __init__(self, limits, position):
        self.limits = limits
        self.max_lag_seen = 0.0
        self.catch_up_cycles = 0
        self.reset(position)

    # -- state ----------------------------------------------------------------------------------
    def reset(self, position):
        """Rest at ``position`` (rad) and wait for a stream that starts there; clear a halt."""
        x = np.array(position, dtype=float)
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            raise ValueError(f'position must be finite winch angles, got {position!r}')
        self.targets = x
        self.velocity = np.zeros_like(x)
        self.halted = ''
        self.waiting = False
        self.captured = False
        self.watchdog = False
        self.lag = 0.0
        self._command = None       # (arrival time, q, feed-forward velocity)
        self._accepted = None      # (arrival time, q) of the last accepted command
        self._pending = None       # (targets, velocity, limited) computed since the last SYNC
        self._previous_q = None    # the accepted command before the last one
        self._arrivals = deque(maxlen=self.STREAM_SAMPLES + 1)
        self._reversals = [_ReversalCounter(self.limits.chatter_amplitude) for _ in x]

    @property
    def stopped(self):
        """Whether the targets are at rest."""
        return not np.any(self.velocity)

    def halt(self, reason):
        """Halt (latched): the targets decelerate at the acceleration limit and hold.

        Returns the reason. A second halt keeps the first reason.
        """
        if not self.halted:
            self.halted = str(reason)
            self.lag = 0.0
        self._pending = None
        return self.halted

    def hold(self, position):
        """Hold ``position`` at rest: the drives stopped by themselves (quick stop).

        Latches a halt (``'quick stop'``) unless one is latched already.
        """
        self.halt('quick stop')
        self.targets = np.array(position, dtype=float)
        self.velocity = np.zeros_like(self.targets)

    # -- commands -------------------------------------------------------------------------------
    def on_command(self, now, q, qd=None):
        """Judge a command that arrived at ``now``; returns a halt reason or ''.

        Parameters
        ----------
        now : float
            Arrival time on the bridge's monotonic clock (s).
        q : array_like, shape (n,)
            Commanded winch angles (rad).
        qd : array_like, shape (n,), optional
            Commanded winch velocities (rad/s): the approach's feed-forward.

        After it, :meth:`next_targets` gives the targets the next SYNC should apply.
        """
        lim = self.limits
        if self.halted:
            return self.halted
        q = np.asarray(q, dtype=float)
        if q.shape != self.targets.shape or not np.all(np.isfinite(q)):
            return self.halt(f'malformed command {q.tolist()!r}: expected '
                             f'{len(self.targets)} finite winch angles')
        outside = [i for i, qi in enumerate(q) if not lim.min_angle <= qi <= lim.max_angle]
        if outside:
            i = outside[0]
            return self.halt(f'winch {i + 1}: command {_fmt(q[i])} rad is outside the winch '
                             f'range [{_fmt(lim.min_angle)}, {_fmt(lim.max_angle)}] rad')
        if qd is not None:
            qd = np.asarray(qd, dtype=float)
            if qd.shape != q.shape or not np.all(np.isfinite(qd)):
                return self.halt(f'commanded velocities {qd.tolist()!r} are not '
                                 f'{len(q)} finite numbers')
            over = np.nonzero(np.abs(qd) > lim.max_velocity * 1.001)[0]
            if len(over):
                i = over[0]
                return self.halt(f'winch {i + 1}: commanded velocity {_fmt(qd[i])} rad/s '
                                 f'exceeds winches.max_velocity {_fmt(lim.max_velocity)} rad/s')
        if not self.captured:
            # only a stream that starts at the targets is followed; a far one is never approached
            if np.max(np.abs(q - self.targets)) > lim.jump_tolerance * lim.max_step:
                self.waiting = True
                return ''
            self.captured, self.waiting = True, False
        elif self._accepted is not None:
            t_last, q_last = self._accepted
            span = max(now - t_last, 0.0) + lim.cycle
            reach = lim.jump_tolerance * lim.max_velocity * span
            moved = np.abs(q - q_last)
            if np.max(moved) > reach:
                i = int(np.argmax(moved))
                return self.halt(
                    f'winch {i + 1}: command jumps {_fmt(q[i] - q_last[i])} rad in '
                    f'{span * 1e3:.1f} ms of the bridge\'s time since the last command, more than '
                    f'jump_tolerance x winches.max_velocity allows ({_fmt(reach)} rad)')
        lag = float(np.max(np.abs(q - self.targets)))
        limit = lim.max_lag * lim.max_velocity
        if lag > limit + lim.max_step:
            return self.halt(f'the command is {_fmt(lag)} rad from the drive targets, more than '
                             f'max_lag x winches.max_velocity ({_fmt(limit)} rad): a gap in the '
                             'command stream, or a commander faster than the winches')
        since = now - lim.chatter_window
        for i, (counter, qi) in enumerate(zip(self._reversals, q)):
            counter.add(now, float(qi))
            n = counter.count(since)
            if n > lim.chatter_reversals:
                return self.halt(f'winch {i + 1}: the command reversed {n} times within '
                                 f'{_fmt(lim.chatter_window)} s (more than '
                                 f'chatter.max_reversals = {lim.chatter_reversals}): chatter')
        self._arrivals.append(now)
        self._previous_q = None if self._accepted is None else self._accepted[1]
        self._command = (now, q, None if qd is None else qd)
        self._accepted = (now, q)
        self.watchdog = False
        self._pending = None
        return ''

    def stream_period(self):
        """Median time between the last commands' arrivals (s), or None before two."""
        if len(self._arrivals) < 2:
            return None
        return float(np.median(np.diff(self._arrivals)))

    def _feed_forward(self, now):
        """Velocity at which the command moves (rad/s): the velocity field, or the stream's."""
        t, q, qd = self._command
        period = self.stream_period()
        if period is None or now - t > 1.5 * max(period, self.limits.cycle):
            return np.zeros_like(q)   # the stream paused: the command is a point to stop on
        if qd is None:
            # from the positions: over the time between the two arrivals, or the stream's
            # period when they came closer (a burst)
            if self._previous_q is None:
                return np.zeros_like(q)
            gap = self._arrivals[-1] - self._arrivals[-2]
            qd = (q - self._previous_q) / max(gap, period, 1e-3)
        v = self.limits.max_velocity
        return np.clip(qd, -v, v)

    # -- the cycle ------------------------------------------------------------------------------
    def next_targets(self, now):
        """Targets for the next SYNC (rad), from the state at the last SYNC.

        The same until the next command or SYNC: the caller sends them when a command arrives.
        """
        if self._pending is None:
            self._pending = self._plan(now)
        return self._pending[0]

    def sync(self, now):
        """Commit the targets that the SYNC going out at ``now`` applies.

        Returns
        -------
        targets : ndarray, shape (n,)
            What the drives apply at this SYNC (rad).
        fresh : bool
            True when no command since the last SYNC computed them (the caller has not sent
            them yet).
        """
        if self._command is not None and not self.halted and not self.watchdog \
                and now - self._command[0] > self.limits.command_timeout:
            self.watchdog = True
            self._pending = None
        fresh = self._pending is None
        targets, velocity, limited = self._plan(now) if fresh else self._pending
        self._pending = None
        following = self._command is not None and self.captured and not self.halted \
            and not self.watchdog
        if limited and following:
            self.catch_up_cycles += 1
        self.targets, self.velocity = targets, velocity
        self.lag = float(np.max(np.abs(self._command[1] - targets))) if following else 0.0
        self.max_lag_seen = max(self.max_lag_seen, self.lag)
        return targets, fresh

    def _plan(self, now):
        """(targets, velocity, limited) for the next SYNC."""
        if self.halted or self.watchdog or self._command is None or not self.captured:
            return self._stop()
        lim = self.limits
        x, v, dt = self.targets, self.velocity, lim.cycle
        q = self._command[1]
        e = q - x
        want = e / dt                                        # on the command at the next SYNC
        vf = self._feed_forward(now)
        da = lim.max_acceleration * dt
        lo = np.maximum(v - da, -lim.max_velocity)
        hi = np.minimum(v + da, lim.max_velocity)
        # approaching the command: never faster than stops where the command itself would
        # stop if it braked at the acceleration limit from its present velocity
        a = lim.max_acceleration
        stop = q + np.sign(vf) * np.array([stopping_distance(abs(w), a, dt) for w in vf])
        es = stop - x
        brake = np.array([braking_speed(abs(d), a, dt) for d in es])
        alo = np.where(es < 0, -brake, -np.inf)
        ahi = np.where(es > 0, brake, np.inf)
        lo2, hi2 = np.maximum(lo, alo), np.minimum(hi, ahi)
        # where the approach asks for more than the acceleration limit gives (arrived too
        # fast), the limit comes first: the closest velocity it allows
        late = lo2 > hi2
        closest = np.clip(np.where(es > 0, ahi, alo), lo, hi)
        lo = np.where(late, closest, lo2)
        hi = np.where(late, closest, hi2)
        if np.all((want >= lo) & (want <= hi)):
            return self._clamped(x, want, limited=False)
        new = self._scaled(v, want, lo, hi)
        return self._clamped(x, new, limited=True)

    @staticmethod
    def _scaled(v, want, lo, hi):
        """``v + s (want - v)`` with the largest s in [0, 1] inside [lo, hi] for every winch.

        Falls back on each winch clipped to its own interval where v itself is outside one.
        """
        if np.any(v < lo - 1e-12) or np.any(v > hi + 1e-12):
            return np.clip(want, lo, hi)
        d = want - v
        s = 1.0
        for di, vi, l, h in zip(d, v, lo, hi):
            if di > 0:
                s = min(s, (h - vi) / di)
            elif di < 0:
                s = min(s, (l - vi) / di)
        return np.clip(v + max(s, 0.0) * d, lo, hi)

    def _stop(self):
        """Decelerate at the acceleration limit, all winches together; at rest, stay put."""
        v = self.velocity
        fastest = float(np.max(np.abs(v))) if len(v) else 0.0
        if fastest == 0.0:
            return self.targets.copy(), v.copy(), False
        da = self.limits.max_acceleration * self.limits.cycle
        new = v * max(0.0, 1.0 - da / fastest)
        return self._clamped(self.targets, new, limited=False)

    def _clamped(self, x, velocity, limited):
        """Step x at velocity for one cycle, kept inside the winch range."""
        lim = self.limits
        new = np.clip(x + velocity * lim.cycle, lim.min_angle, lim.max_angle)
        return new, (new - x) / lim.cycle, limited
