# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Input shaping of the payload's horizontal motion against its pendulum swing.

The payload hangs from the hoist point H on the hoist cable: a pendulum of length h_l with angular
frequency ``w = sqrt(g / h_l)`` (period ``2 pi sqrt(h_l / g)``). A reference ``x(t)`` convolved
with the impulses of a shaper, ``x_s(t) = sum_i A_i x(t - t_i)``, moves H so that the swing it
excites cancels at the shaper's frequency (Singer and Seering, "Preshaping command inputs to reduce
system vibration", J. Dyn. Sys. Meas. Control 112, 1990):

- ZV: ``A = (1, K) / (1 + K)`` at ``t = (0, T_d / 2)``, ``K = exp(-zeta pi / sqrt(1 - zeta^2))``.
- ZVD: ``A = (1, 2 K, K^2) / (1 + K)^2`` at ``t = (0, T_d / 2, T_d)``: also zero derivative of the
  residual with respect to the frequency, so robust to an error in it.

``T_d = 2 pi / (w sqrt(1 - zeta^2))`` is the damped period. The amplitudes sum to 1 and are
positive, so the shaped reference stays within the reference's velocity, acceleration and jerk
limits and ends where it does, later by the shaper's length.
"""

import math

from .model.params import GRAVITY

#: The shapers by name; 'none' is no shaping.
SHAPERS = ('none', 'zv', 'zvd')


def pendulum_period(hoist_length):
    """Small-swing period (s) of a point payload on a hoist cable of hoist_length (m).

    Raises
    ------
    ValueError
        If the length is not a finite number > 0.
    """
    h = float(hoist_length)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f'hoist length must be a finite number > 0 m, got {hoist_length!r}')
    return 2.0 * math.pi * math.sqrt(h / GRAVITY)


def impulses(kind, period, damping=0.0):
    """Return the times (s) and amplitudes of a shaper for a mode of undamped ``period`` (s).

    Parameters
    ----------
    kind : {'none', 'zv', 'zvd'}
    period : float
        Undamped period of the mode (s), e.g. :func:`pendulum_period`.
    damping : float
        Damping ratio zeta of the mode, in [0, 1).

    Returns
    -------
    list of (float, float)
        ``(t_i, A_i)``, t_0 = 0, amplitudes summing to 1.

    Raises
    ------
    ValueError
        For an unknown kind, a period that is not > 0 or a damping outside [0, 1).
    """
    if kind not in SHAPERS:
        raise ValueError(f'unknown shaper {kind!r}: use one of {SHAPERS}')
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f'the shaped period must be > 0 s, got {period!r}')
    if not (math.isfinite(damping) and 0.0 <= damping < 1.0):
        raise ValueError(f'damping ratio must be in [0, 1), got {damping!r}')
    if kind == 'none':
        return [(0.0, 1.0)]
    root = math.sqrt(1.0 - damping * damping)
    k = math.exp(-damping * math.pi / root)
    half = 0.5 * period / root
    if kind == 'zv':
        return [(0.0, 1.0 / (1.0 + k)), (half, k / (1.0 + k))]
    norm = (1.0 + k) ** 2
    return [(0.0, 1.0 / norm), (half, 2.0 * k / norm), (2.0 * half, k * k / norm)]


def residual(shaper, period, damping=0.0):
    """Return the residual swing a shaper leaves on a mode, relative to no shaping (0..1).

    The magnitude of ``sum_i A_i exp(zeta w t_i) exp(j w_d t_i)`` relative to its value for a
    single impulse (the vibration at the last impulse's time, Singer and Seering eq. 6), for a
    mode of undamped ``period`` and damping ratio ``damping``: the shaper's sensitivity curve
    when evaluated over a range of periods.
    """
    w = 2.0 * math.pi / period
    wd = w * math.sqrt(1.0 - damping * damping)
    last = shaper[-1][0]
    c = sum(a * math.exp(damping * w * (t - last)) * math.cos(wd * t) for t, a in shaper)
    s = sum(a * math.exp(damping * w * (t - last)) * math.sin(wd * t) for t, a in shaper)
    return math.hypot(c, s)
