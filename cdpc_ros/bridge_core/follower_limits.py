# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The command follower's limits and rules (:class:`FollowerLimits`), and its kinematic helpers.

Braking speeds and stopping distances of a target stepped once per SYNC cycle at a constant
acceleration, and the reversal counter of the chatter rule; :mod:`.follower` applies them.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math

__all__ = ['braking_speed', 'FollowerLimits', 'stopping_distance']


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
    extrapolation : float
        A command overdue by more than the stream's period is carried on at its velocity for at
        most this long (s); then the targets stop on it (0: no extrapolation).
    stop_jerk : float
        Jerk of a halt's or the watchdog's stop (rad/s^3): its deceleration rises to
        max_acceleration at this rate. ``inf``: at once (the deceleration steps).
    command_delay : float
        Stamped commands are followed this long (s) after the time their stamps place them at
        (a jitter buffer): one that arrives up to this much later than the fastest one is
        followed exactly, between the commands before and after it, instead of extrapolated
        and then caught up at the limits. 0: at once.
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
    extrapolation: float = 0.05
    stop_jerk: float = math.inf
    command_delay: float = 0.0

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
        if not (math.isfinite(self.extrapolation)
                and 0.0 <= self.extrapolation <= self.command_timeout):
            raise ValueError(f'extrapolation must be in [0, command_timeout] s, got '
                             f'{self.extrapolation!r}')
        if not (math.isfinite(self.command_delay)
                and 0.0 <= self.command_delay < self.command_timeout):
            raise ValueError(f'command_delay must be in [0, command_timeout) s (the watchdog '
                             f'would stop a stream still in the buffer), got '
                             f'{self.command_delay!r}')
        if not (isinstance(self.chatter_reversals, int) and self.chatter_reversals >= 1):
            raise ValueError(f'chatter_reversals must be an integer >= 1, got '
                             f'{self.chatter_reversals!r}')
        if not (self.stop_jerk > 0 and not math.isnan(self.stop_jerk)):
            raise ValueError(f'stop_jerk must be > 0 rad/s^3 (inf: none), got '
                             f'{self.stop_jerk!r}')
        if not self.min_angle < self.max_angle:
            raise ValueError(f'min_angle {self.min_angle} must be below max_angle '
                             f'{self.max_angle}')

    @property
    def max_step(self) -> float:
        """Largest target step in one cycle (rad)."""
        return self.max_velocity * self.cycle


def _fmt(x):
    """Format a number for a message: 4 significant digits, never hundreds of digits."""
    return f'{x:.4g}' if math.isfinite(x) else str(x)


def braking_speed(distance: float, acceleration: float, cycle: float) -> float:
    """Largest speed (rad/s) from which discrete steps stop within ``distance`` (rad).

    With the speed lowered by ``acceleration * cycle`` every cycle and the position advanced by
    the speed of the cycle, a speed v covers ``cycle (v + (v - aT) + ...)``, about
    ``v^2 / (2 a) + v T / 2``; the root of that quadratic is returned (0 at distance 0).
    """
    at2 = 0.5 * acceleration * cycle
    return -at2 + math.sqrt(at2 * at2 + 2.0 * acceleration * max(distance, 0.0))


def stopping_distance(speed: float, acceleration: float, cycle: float) -> float:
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


def check_command(limits: FollowerLimits, n: int, q: Sequence[float],
                  qd: Sequence[float] | None = None
                  ) -> tuple[list[float] | None, list[float] | None, str]:
    """Validate one motor command against the winches' range and velocity limit.

    Parameters
    ----------
    limits : FollowerLimits
    n : int
        Number of winches.
    q : array_like, shape (n,)
        Commanded winch angles (rad).
    qd : array_like, shape (n,), optional
        Commanded winch velocities (rad/s).

    Returns
    -------
    q : list of float or None
    qd : list of float or None
    reason : str
        Why the command is refused ('' when it is valid): malformed, not finite, outside
        ``[min_angle, max_angle]``, or a velocity above ``max_velocity`` (0.1 % tolerance).
    """
    lim = limits
    given, q = q, _finite(q, n)
    if q is None:
        return None, None, f'malformed command {given!r}: expected {n} finite winch angles'
    for i, qi in enumerate(q):
        if not lim.min_angle <= qi <= lim.max_angle:
            return None, None, (f'winch {i + 1}: command {_fmt(qi)} rad is outside the winch '
                                f'range [{_fmt(lim.min_angle)}, {_fmt(lim.max_angle)}] rad')
    if qd is not None:
        given, qd = qd, _finite(qd, n)
        if qd is None:
            return None, None, f'commanded velocities {given!r} are not {n} finite numbers'
        for i, v in enumerate(qd):
            if abs(v) > lim.max_velocity * 1.001:
                return None, None, (f'winch {i + 1}: commanded velocity {_fmt(v)} rad/s '
                                    f'exceeds winches.max_velocity {_fmt(lim.max_velocity)} '
                                    'rad/s')
    return q, qd, ''


def _finite(values, n):
    """``values`` as n finite floats, or None."""
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        return None
    return out if len(out) == n and all(math.isfinite(v) for v in out) else None


def scaled_velocity(v: Sequence[float], want: Sequence[float], lo: Sequence[float],
                    hi: Sequence[float]) -> list[float]:
    """``v + s (want - v)`` with the largest s in [0, 1] inside [lo, hi] for every winch.

    All lists of rad/s, one entry per winch: the winches' joint-space step keeps its direction
    where the limits ``[lo, hi]`` allow it. Falls back on each winch clipped to its own interval
    where v itself is outside one.
    """
    if any(vi < l - 1e-12 or vi > h + 1e-12 for vi, l, h in zip(v, lo, hi)):
        return [min(max(w, l), h) for w, l, h in zip(want, lo, hi)]
    s = 1.0
    for wi, vi, l, h in zip(want, v, lo, hi):
        di = wi - vi
        if di > 0:
            s = min(s, (h - vi) / di)
        elif di < 0:
            s = min(s, (l - vi) / di)
    s = max(s, 0.0)
    return [min(max(vi + s * (wi - vi), l), h) for wi, vi, l, h in zip(want, v, lo, hi)]


def step(limits: FollowerLimits, x: Sequence[float], velocity: Sequence[float],
         limited: bool) -> tuple[list[float], list[float], bool]:
    """Step the targets ``x`` (rad) at ``velocity`` (rad/s) for one cycle, inside the range.

    Returns ``(targets, velocity, limited)``: the new targets, the velocity they moved at (the
    range may have clipped them), and ``limited`` passed through.
    """
    dt = limits.cycle
    new = [min(max(xi + w * dt, limits.min_angle), limits.max_angle)
           for xi, w in zip(x, velocity)]
    return new, [(b - a) / dt for a, b in zip(x, new)], limited
