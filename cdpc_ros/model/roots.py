# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Root finders of a scalar function on an interval, crane-agnostic.

Brent's method (with the bracket's values given when known), a Newton step safeguarded by the
bracket, the secant method kept inside bounds, and the roots of a function sampled on a grid
(sign changes and the pairs an extremum hides).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import math

import numpy as np

_RTOL = 4 * np.finfo(float).eps


def brent(f: Callable[[float], float], xa: float, xb: float, fa: float | None = None,
          fb: float | None = None, xtol: float = 2e-12, rtol: float = 4 * np.finfo(float).eps,
          maxiter: int = 100) -> float:
    """Root of a scalar f in [xa, xb] by Brent's method, with f(xa), f(xb) given when known.

    The iteration of scipy.optimize.brentq (inverse quadratic interpolation, secant steps and
    bisection; R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 4),
    written in Python so that a caller who has already sampled the ends skips two evaluations
    and scipy's wrapper (a third of the time of one root here). Stops when the bracket is below
    ``xtol + rtol |x|``.

    Raises
    ------
    ValueError
        If f(xa) and f(xb) have the same sign, or after maxiter steps.
    """
    xpre, xcur = float(xa), float(xb)
    fpre = f(xpre) if fa is None else fa
    fcur = f(xcur) if fb is None else fb
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if (fpre > 0) == (fcur > 0):
        raise ValueError('f(a) and f(b) must have different signs')
    xblk = fblk = spre = scur = 0.0
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and (fpre > 0) != (fcur > 0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = 0.5 * (xtol + rtol * abs(xcur))
        sbis = 0.5 * (xblk - xcur)
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)          # secant
            else:                                                     # inverse quadratic
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = f(xcur)
    raise ValueError(f'no convergence in {maxiter} steps')


def newton_in(fs: Callable[[float], tuple[float, float]], lo: float, hi: float, flo: float,
              fhi: float, step_tol: float = 1e-8, maxiter: int = 8) -> float:
    """Root of f in the bracket [lo, hi] (f(lo), f(hi) of opposite signs) by safeguarded Newton.

    ``fs(x)`` returns ``(f(x), f'(x))``. Starts from the secant point of the bracket, keeps the
    bracket updated and returns ``x - f/f'`` once that step is below ``step_tol`` (quadratic
    convergence: the root is then within about ``|f''/(2 f')| step_tol^2``). Falls back to
    :func:`brent` on the current bracket if a step leaves it, f' vanishes, or maxiter steps pass.
    """
    x = lo - flo * (hi - lo) / (fhi - flo)
    for _ in range(maxiter):
        fx, gx = fs(x)
        if fx == 0:
            return x
        if (fx > 0) == (flo > 0):
            lo, flo = x, fx
        else:
            hi, fhi = x, fx
        if gx == 0:
            break
        step = fx / gx
        xn = x - step
        if not lo < xn < hi:
            break
        if abs(step) < step_tol:
            return xn
        x = xn
    return brent(lambda t: fs(t)[0], lo, hi, flo, fhi, 1e-14, _RTOL)


def _root_intervals(grid, values):
    """Where the sampled f has roots: tuples (lo, hi, i, kind), kind 'zero', 'sign' or 'pair'.

    'sign': a sign change between samples i and i + 1. 'pair': a sampled minimum of |f| at i
    that keeps its sign but whose parabola through samples i - 1, i, i + 1 comes closer to zero
    than half the sampled minimum: two roots may lie within one sample step.
    """
    pos = values > 0
    if values.all():   # no sample exactly zero: a sign change is a change of "positive"
        out = []
        change = pos[:-1] != pos[1:]
    else:
        out = [(grid[i], grid[i], i, 'zero') for i in (values == 0).nonzero()[0]]
        change = (values[:-1] * values[1:]) < 0
    out += [(grid[i], grid[i + 1], i, 'sign') for i in change.nonzero()[0]]
    mag = np.abs(values)
    low = mag[1:-1]
    minima = (low < mag[:-2]) & (low < mag[2:]) & ~change[:-1] & ~change[1:]
    for i in minima.nonzero()[0] + 1:
        if values[i - 1] != 0 and values[i] != 0 and values[i + 1] != 0 and \
                _hides_pair(values[i - 1], values[i], values[i + 1]):
            out.append((grid[i - 1], grid[i + 1], i, 'pair'))
    return out


def _hides_pair(v0, v1, v2):
    """Whether three samples of one sign, |v1| the smallest, may hide two roots between them.

    True when the parabola through them comes closer to zero than half of |v1|, or crosses it.
    """
    curv = v2 - 2 * v1 + v0
    vertex = v1 - (v2 - v0) ** 2 / (8 * curv)
    return abs(vertex) <= 0.5 * abs(v1) or (vertex > 0) != (v1 > 0)


def _roots_in(f, grid, values, interval, xtol=1e-14):
    """Return the roots of f in one interval of :func:`_root_intervals`."""
    lo, hi, i, kind = interval
    if kind == 'zero':
        return [float(lo)]
    if kind == 'sign':   # the samples bracket the root: Brent starts from their values
        return [brent(f, lo, hi, float(values[i]), float(values[i + 1]), xtol, _RTOL)]
    # golden-section search for the extremum towards zero
    s = np.sign(values[i])
    gr = (math.sqrt(5) - 1) / 2
    x1, x2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
    f1, f2 = s * f(x1), s * f(x2)
    for _ in range(60):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - gr * (hi - lo)
            f1 = s * f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + gr * (hi - lo)
            f2 = s * f(x2)
        if min(f1, f2) < 0:
            break
    xm = x1 if f1 < f2 else x2
    fm = f(xm)
    if s * fm >= 0:
        return []
    return [brent(f, grid[i - 1], xm, fb=fm, xtol=xtol, rtol=_RTOL),
            brent(f, xm, grid[i + 1], fa=fm, xtol=xtol, rtol=_RTOL)]


def find_roots(f: Callable[[float], float], grid: Sequence[float], values: Sequence[float],
               xtol: float = 1e-14) -> list[float]:
    """Find all roots of a smooth scalar f on a sampled interval.

    Sign changes are refined with Brent's method. A sampled minimum of |f| that keeps its
    sign may hide two roots within one sample step: where the parabola through the three samples
    comes closer to zero than half the sampled minimum, its extremum is searched for a crossing.

    Parameters
    ----------
    f : callable
        Scalar function.
    grid, values : ndarray, shape (n,)
        Sample points and f at them.

    Returns
    -------
    list of float
        Sorted.
    """
    return sorted(r for iv in _root_intervals(grid, values)
                  for r in _roots_in(f, grid, values, iv, xtol))


def secant(f: Callable[[float], float], x0: float, x1: float, tol: float = 1e-14,
           maxiter: int = 50, bounds: tuple[float, float] = (-math.pi / 2, math.pi / 2)) -> float:
    """Root of a scalar f by the secant method from x0, x1, kept inside bounds.

    Raises
    ------
    ValueError
        If it does not converge (no root near the start).
    """
    f0, f1 = f(x0), f(x1)
    lo, hi = bounds
    for _ in range(maxiter):
        if f1 == 0.0:
            return x1
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        if not lo < x2 < hi:
            x2 = 0.5 * (x1 + (hi if x2 >= hi else lo))
        x0, f0, x1 = x1, f1, x2
        f1 = f(x1)
        if abs(x1 - x0) < tol:
            return x1
    if abs(f1) < 1e-9:
        return x1
    raise ValueError('no equilibrium near the start (the secant iteration did not converge)')
