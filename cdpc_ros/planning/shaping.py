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

import numpy as np

from cdpc_ros.model.params import GRAVITY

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


def zv_on_schedule(reference, omega, step, guess):
    """Return ZV impulses for a pendulum whose frequency changes along the motion.

    A fixed ZV shaper cancels the swing of a pendulum of one period. Along a traverse the
    payload's period changes with the pose (the hoist length and the hoist point's compliance
    change with the platform's inclination: 0.4 to 0.6 % over the default crane's 0.95 m
    traverse), and a ZV shaper for one period then leaves 0.6 to 1.3 mm peak-to-peak on the
    plant after that traverse, which swings by 0.6 m unshaped. This keeps the two impulses of
    ZV, ``(0, 1 - A)`` and ``(d, A)``, and chooses A and d so that the linear pendulum
    ``x'' = w(t)^2 (H(t) - x)``, with ``H = (1 - A) r(t) + A r(t - d)`` and ``w(t)`` the
    frequency at the motion's pose at time t, ends the motion at rest: zero vibration on the
    schedule of frequencies.

    The response is linear in H: the state at the end is ``(1 - A) Y(0) + A Y(d)``, ``Y(d)`` the
    response to the reference delayed by d, computed with the adjoint of the exact
    discretisation (H linear and w constant over each ``step``). d is the root of
    ``Y(0) x Y(d) = 0`` with ``Y(0) . Y(d) < 0`` nearest the guess, and
    ``A = |Y(0)| / (|Y(0)| + |Y(d)|)``.

    Parameters
    ----------
    reference : array_like, shape (n + 1,)
        The unshaped reference's shaped coordinate (m) at times ``k step``, k = 0..n, held at its
        end value over the last 1.3 guessed delays at least (the delayed copy must end too).
    omega : array_like, shape (n,)
        The swing's angular frequency (rad/s) at the pose the shaped motion has at the middle of
        each step, ``(k + 1/2) step``.
    step : float
        Time step of the samples (s).
    guess : sequence of (float, float)
        The ZV impulses for a constant period (:func:`impulses`), where the search starts.

    Returns
    -------
    list of (float, float)
        ``[(0, 1 - A), (d, A)]``; the guess itself when no such pair is found within 30 % of it.

    Raises
    ------
    ValueError
        If the guess is not two impulses, step is not > 0, the shapes do not match, omega is
        not > 0 and finite, or the reference is not held at its end for long enough.
    """
    if len(guess) != 2:
        raise ValueError(f'a ZV guess is two impulses, got {guess!r}')
    h = float(step)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f'the step must be > 0 s, got {step!r}')
    r = np.asarray(reference, dtype=float)
    w = np.asarray(omega, dtype=float)
    if r.ndim != 1 or w.shape != (r.size - 1,) or r.size < 2:
        raise ValueError(f'reference must have shape (n + 1,) and omega (n,), got '
                         f'{r.shape} and {w.shape}')
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError('reference must be finite and omega finite and > 0')
    d0 = float(guess[1][0])
    n = w.size
    held = int(math.ceil(1.3 * d0 / h)) + 1
    if held > n or np.ptp(r[-held:]) > 0:
        raise ValueError(f'the reference must be held at its end for {1.3 * d0:.3f} s '
                         f'(1.3 times the guessed delay)')
    t = h * np.arange(n + 1)
    # the adjoint: the end state's weights of each step's slope of H
    c, s = np.cos(w * h), np.sin(w * h)
    weights = np.empty((n, 2))
    l11, l12, l21, l22 = 1.0, 0.0, 0.0, 1.0
    for k in range(n - 1, -1, -1):
        ck, sk, wk = float(c[k]), float(s[k]), float(w[k])
        g1, g2 = -sk / wk, 1.0 - ck
        weights[k] = (l11 * g1 + l12 * g2, l21 * g1 + l22 * g2)
        # L <- L M_k, M_k = [[c, s / w], [-w s, c]]
        l11, l12 = l11 * ck - l12 * wk * sk, l11 * sk / wk + l12 * ck
        l21, l22 = l21 * ck - l22 * wk * sk, l21 * sk / wk + l22 * ck
    weights[:, 1] /= float(w[-1])          # (u, v / w): the swing's amplitude components

    def response(delay):
        shifted = np.interp(t - delay, t, r)
        return np.diff(shifted) / h @ weights

    y0 = response(0.0)

    def cross(delay):
        y = response(delay)
        return float(y0[0] * y[1] - y0[1] * y[0]), y

    grid = d0 * np.linspace(0.7, 1.3, 61)
    values = [cross(d) for d in grid]
    best = None
    for (da, (fa, ya)), (db, (fb, yb)) in zip(zip(grid, values), zip(grid[1:], values[1:])):
        if fa * fb <= 0 and float(y0 @ ya) < 0 and float(y0 @ yb) < 0:
            lo, hi, flo = da, db, fa
            for _ in range(32):             # to 1e-10 of the guess's delay
                mid = 0.5 * (lo + hi)
                fm, _ = cross(mid)
                if (fm <= 0) == (flo <= 0):
                    lo, flo = mid, fm
                else:
                    hi = mid
            d = 0.5 * (lo + hi)
            if best is None or abs(d - d0) < abs(best - d0):
                best = d
    if best is None:
        return [tuple(map(float, g)) for g in guess]
    yd = response(best)
    a = float(np.hypot(*y0) / (np.hypot(*y0) + np.hypot(*yd)))
    return [(0.0, 1.0 - a), (float(best), a)]
