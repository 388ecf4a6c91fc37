# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A winch trajectory as the motor bridge plays it: validated whole, interpolated between points.

Pure logic (no ROS, no bus). Between two points the bridge follows the cubic Hermite curve
through both positions and velocities (rad, rad/s; times in s from the trajectory's start), the
curve its validation checks: :func:`validate` refuses a trajectory whose joint names, values or
times are wrong, whose start is not the drives' present targets, or whose interpolation leaves
the winch range or exceeds ``max_velocity`` or ``max_acceleration`` anywhere between the points
(the acceleration of a cubic is linear over a segment, its velocity quadratic: the extremes are
at the ends or at the vertex, found in closed form).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: The joints of a winch trajectory, in winch order.
JOINTS = ('winch_1', 'winch_2', 'winch_3')
#: Relative tolerance of the velocity and acceleration limits (rounding of the sender's samples).
LIMIT_TOLERANCE = 1e-3
#: How a refusal names a first point off the drives' present targets (a planner re-measures).
START_OFF = "from the drives' present target"


@dataclass(frozen=True)
class TrajectoryLimits:
    """What the bridge checks a trajectory against (rad, rad/s, rad/s^2, s).

    ``start_tolerance``: largest distance of the first point from the drives' present targets;
    ``cycle``: the SYNC period (a velocity at the start or the end must be reachable from rest
    within one cycle at ``max_acceleration``).
    """

    min_angle: float
    max_angle: float
    max_velocity: float
    max_acceleration: float
    cycle: float
    start_tolerance: float = 1e-3


class WinchTrajectory:
    """Points of the three winches and the cubic Hermite curve between them.

    Parameters
    ----------
    t : array_like, shape (n,)
        Times from the start (s), strictly increasing, ``t[0] == 0``.
    q, qd : array_like, shape (n, 3)
        Positions (rad) and velocities (rad/s) at the points.
    """

    def __init__(self, t: ArrayLike, q: ArrayLike, qd: ArrayLike):
        self.t = np.asarray(t, dtype=float)
        self.q = np.asarray(q, dtype=float)
        self.qd = np.asarray(qd, dtype=float)

    @property
    def duration(self) -> float:
        """Time of the last point (s)."""
        return float(self.t[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (rad) and velocity (rad/s) at time t; the end points outside [0, duration]."""
        if t <= 0.0:
            return self.q[0].copy(), self.qd[0].copy()
        if t >= self.t[-1]:
            return self.q[-1].copy(), self.qd[-1].copy()
        k = int(np.searchsorted(self.t, t, side='right')) - 1
        h = self.t[k + 1] - self.t[k]
        s = (t - self.t[k]) / h
        p0, p1, m0, m1 = self.q[k], self.q[k + 1], self.qd[k], self.qd[k + 1]
        s2, s3 = s * s, s * s * s
        pos = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * m0
               + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * m1)
        vel = ((6 * s2 - 6 * s) * (p0 - p1) / h + (3 * s2 - 4 * s + 1) * m0
               + (3 * s2 - 2 * s) * m1)
        return pos, vel

    def extremes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per segment and winch: lowest and highest position, largest |velocity| and |accel|.

        Returns arrays of shape (n - 1, 3) (rad, rad, rad/s, rad/s^2).
        """
        h = np.diff(self.t)[:, None]
        p0, p1, m0, m1 = self.q[:-1], self.q[1:], self.qd[:-1], self.qd[1:]
        d = p0 - p1
        # acceleration, linear in s: its ends
        a0 = (-6 * p0 - 4 * h * m0 + 6 * p1 - 2 * h * m1) / (h * h)
        a1 = (6 * p0 + 2 * h * m0 - 6 * p1 + 4 * h * m1) / (h * h)
        acc = np.maximum(np.abs(a0), np.abs(a1))
        # velocity v(s) = A s^2 + B s + C: its ends and its vertex
        A = (6 * d + 3 * h * m0 + 3 * h * m1) / h
        B = (-6 * d - 4 * h * m0 - 2 * h * m1) / h
        vel = np.maximum(np.abs(m0), np.abs(m1))
        with np.errstate(divide='ignore', invalid='ignore'):
            sv = np.where(A != 0.0, -B / (2 * A), -1.0)
        inside = (sv > 0.0) & (sv < 1.0)
        vel = np.where(inside, np.maximum(vel, np.abs(A * sv * sv + B * sv + m0)), vel)
        # position: its ends and where the velocity is zero
        low, high = np.minimum(p0, p1), np.maximum(p0, p1)
        disc = B * B - 4 * A * m0
        for sign in (-1.0, 1.0):
            with np.errstate(divide='ignore', invalid='ignore'):
                s = np.where((A != 0.0) & (disc >= 0.0),
                             (-B + sign * np.sqrt(np.maximum(disc, 0.0))) / (2 * A),
                             np.where(B != 0.0, -m0 / B, -1.0))
            ok = (s > 0.0) & (s < 1.0)
            s2, s3 = s * s, s * s * s
            pos = ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * m0
                   + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * m1)
            low = np.where(ok, np.minimum(low, pos), low)
            high = np.where(ok, np.maximum(high, pos), high)
        return low, high, vel, acc


def _first(mask):
    """(segment, winch) of the first True of a (n, 3) mask."""
    k, i = np.argwhere(mask)[0]
    return int(k), int(i)


def validate(names: Sequence[str], t: ArrayLike, q: ArrayLike, qd: ArrayLike,
             limits: TrajectoryLimits, present: ArrayLike) -> WinchTrajectory:
    """Check a whole trajectory; return it in winch order.

    Parameters
    ----------
    names : sequence of str
        Joint names: winch_1, winch_2 and winch_3, each once, in any order.
    t : array_like, shape (n,)
        Times from the start (s).
    q, qd : array_like, shape (n, 3)
        Positions (rad) and velocities (rad/s), columns in the order of ``names``.
    limits : TrajectoryLimits
    present : array_like, shape (3,)
        The drives' present targets (rad), in winch order.

    Raises
    ------
    ValueError
        Saying which rule the trajectory breaks, where.
    """
    names = list(names)
    if sorted(names) != sorted(JOINTS) or len(set(names)) != len(names):
        raise ValueError(f'joint names must be {list(JOINTS)} (each once), got {names}')
    order = [names.index(j) for j in JOINTS]
    try:
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f'the points are not numbers: {err}') from None
    n = len(t)
    if n < 2 or q.shape != (n, 3) or qd.shape != (n, 3):
        raise ValueError(f'a trajectory needs at least 2 points, each with 3 positions and 3 '
                         f'velocities; got {n} times, positions {q.shape}, velocities '
                         f'{qd.shape}')
    q, qd = q[:, order], qd[:, order]
    for what, values in (('time', t), ('position', q), ('velocity', qd)):
        bad = ~np.isfinite(values)
        if bad.any():
            k = int(np.argwhere(bad)[0][0])
            raise ValueError(f'point {k}: a {what} is not finite')
    if t[0] != 0.0:
        raise ValueError(f'the first point must be at time 0, not {t[0]:.6g} s')
    steps = np.diff(t)
    if not np.all(steps > 0.0):
        k = int(np.argwhere(steps <= 0.0)[0][0]) + 1
        raise ValueError(f'times must increase strictly: point {k} at {t[k]:.6g} s after '
                         f'{t[k - 1]:.6g} s')
    lim = limits
    off = np.abs(q[0] - np.asarray(present, dtype=float))
    if off.max() > lim.start_tolerance:
        i = int(off.argmax())
        raise ValueError(f'winch {i + 1}: the trajectory starts {off[i]:.4g} rad {START_OFF}, '
                         f'more than {lim.start_tolerance:g} rad')
    reach = lim.max_acceleration * lim.cycle
    for where, v in (('first', qd[0]), ('last', qd[-1])):
        if np.abs(v).max() > reach * (1 + LIMIT_TOLERANCE):
            i = int(np.abs(v).argmax())
            raise ValueError(f'winch {i + 1}: the {where} point moves at {v[i]:.4g} rad/s; a '
                             f'trajectory starts and ends at rest (within {reach:.4g} rad/s)')
    traj = WinchTrajectory(t, q, qd)
    low, high, vel, acc = traj.extremes()
    for what, mask, value in (
            ('leaves the winch range', (low < lim.min_angle) | (high > lim.max_angle),
             lambda k, i: f'[{low[k, i]:.6g}, {high[k, i]:.6g}] rad outside '
                          f'[{lim.min_angle:g}, {lim.max_angle:g}] rad'),
            ('is too fast', vel > lim.max_velocity * (1 + LIMIT_TOLERANCE),
             lambda k, i: f'{vel[k, i]:.4g} rad/s, more than winches.max_velocity '
                          f'{lim.max_velocity:g} rad/s'),
            ('accelerates too hard', acc > lim.max_acceleration * (1 + LIMIT_TOLERANCE),
             lambda k, i: f'{acc[k, i]:.4g} rad/s^2, more than winches.max_acceleration '
                          f'{lim.max_acceleration:g} rad/s^2')):
        if mask.any():
            k, i = _first(mask)
            raise ValueError(f'winch {i + 1} {what} between points {k} and {k + 1} '
                             f'({t[k]:.3f} to {t[k + 1]:.3f} s, as the bridge interpolates): '
                             f'{value(k, i)}')
    return traj


def grid_time(scheduled: float, start: float, cycle: float) -> float:
    """Trajectory time (s) of the SYNC scheduled at ``scheduled`` for a start at ``start``.

    A whole number of cycles: the SYNCs' own grid, whatever their wake-up jitter.
    """
    return max(0.0, round((scheduled - start) / cycle) * cycle)


__all__ = ['grid_time', 'JOINTS', 'TrajectoryLimits', 'validate', 'WinchTrajectory']
