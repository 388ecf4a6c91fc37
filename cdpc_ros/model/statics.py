# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Geometrico-static model of the CDPC (eqs. 4-13) and its equilibria for a held point P.

The wrench is ordered ``[f_x, f_y, m_P, m_D]``: force on the platform (N), moment about P (N m,
counter-clockwise), moment on the loop drum D_p (N m). The external wrench holds the platform
weight at its centre of mass C, the payload weight at the hoist point H (eq. 71) and, on the drum,
the hoisting torque ``m_fr = -m_l g r_h / ratio`` that the loop balances with ``r_p delta_t`` (eq.
8).
"""

from dataclasses import dataclass
import math
from math import sqrt

import numpy as np

from .geometry import cable_vectors, check_pose, rotation
from .params import check_mass, GRAVITY


def wrench_matrix(crane, p, theta):
    """Wrench matrix W of eq. 11.

    Parameters
    ----------
    crane : CraneParams
    p : array_like, shape (..., 2)
        Platform reference point (m).
    theta : float or ndarray, shape (...)
        Inclination (rad).

    Returns
    -------
    ndarray, shape (..., 4, 3)
        Column i is ``[u_i; (R b_i)^T E^T u_i; w_3i]`` with the drum row ``[-r_p, r_p, 0]``.
    """
    _, _, u, rb = cable_vectors(crane, p, theta)
    moment = rb[..., 0] * u[..., 1] - rb[..., 1] * u[..., 0]  # (R b_i)^T E^T u_i
    drum = np.broadcast_to(np.array([-crane.r_p, crane.r_p, 0.0]), moment.shape)
    return np.concatenate([np.swapaxes(u, -1, -2), moment[..., None, :], drum[..., None, :]], -2)


def hoisting_delta_t(crane, payload_mass, loaded=True):
    """Loop tension difference t2 - t1 (N) that holds the payload, from eq. 8.

    ``r_p delta_t + m_fr = 0`` with ``m_fr = -m_l g r_h / ratio``; zero when not ``loaded``
    (delta_t = 0: the natural case of section 5, the hoist held by its brake).
    """
    return crane.loop_delta_t_per_kg * payload_mass if loaded else 0.0


def external_wrench(crane, theta, payload_mass, loaded=True):
    """External wrench w_e of eq. 12, extended with the payload.

    Parameters
    ----------
    theta : float or ndarray, shape (...)
        Inclination (rad).
    payload_mass : float
        Payload mass m_l (kg), hanging from H.
    loaded : bool
        Whether the loop carries the hoisting torque (delta_t != 0) or the hoist brake does.

    Returns
    -------
    ndarray, shape (..., 4)
        ``[0, -(m + m_l) g, moment about P of both weights, m_fr]``.
    """
    theta = np.asarray(theta, dtype=float)
    rot = rotation(theta)
    rc = rot @ crane.c
    rh = rot @ crane.h
    moment = -GRAVITY * (crane.mass * rc[..., 0] + payload_mass * rh[..., 0])
    m_fr = -crane.r_p * hoisting_delta_t(crane, payload_mass, loaded)
    fy = np.full_like(theta, -(crane.mass + payload_mass) * GRAVITY)
    return np.stack([np.zeros_like(theta), fy, moment, np.full_like(theta, m_fr)], -1)


class _Kernel:
    """Scalar constants of one crane and payload for the consistency function (pure floats).

    ``flat`` holds ``a_1x, a_1y, b_1x, b_1y, ..., b_3y`` for the float kernels; ``mc``, ``ms`` are
    the weights' moment about P as ``mc cos(theta) - ms sin(theta)`` (N m); ``fy`` their force.
    """

    __slots__ = ('a', 'b', 'cx', 'cy', 'hx', 'hy', 'm', 'ml', 'delta', 'flat', 'mc', 'ms', 'fy')

    def __init__(self, crane, payload_mass, loaded):
        sc = crane.scalars
        self.a, self.b = sc['a'], sc['b']
        self.cx, self.cy = sc['c']
        self.hx, self.hy = sc['h']
        self.m = float(crane.mass)
        self.ml = float(payload_mass)
        self.delta = float(hoisting_delta_t(crane, payload_mass, loaded))
        self.flat = sc['flat']
        self.mc = -GRAVITY * (self.m * self.cx + self.ml * self.hx)
        self.ms = -GRAVITY * (self.m * self.cy + self.ml * self.hy)
        self.fy = -(self.m + self.ml) * GRAVITY


def _columns(k, px, py, th, xp):
    """Columns of the reduced equilibrium ``t1 c1 + t3 c3 + c0 = 0`` (t2 = t1 + delta_t).

    Works on floats (xp=math) and on arrays (xp=numpy). Returns the unit vectors and moments too.
    """
    cs, sn = xp.cos(th), xp.sin(th)
    out = []
    for (ax, ay), (bx, by) in zip(k.a, k.b):
        rbx = cs * bx - sn * by
        rby = sn * bx + cs * by
        lx = ax - px - rbx
        ly = ay - py - rby
        inv = 1.0 / xp.sqrt(lx * lx + ly * ly)
        ux, uy = lx * inv, ly * inv
        out.append((ux, uy, rbx * uy - rby * ux))
    (u1x, u1y, m1), (u2x, u2y, m2), (u3x, u3y, m3) = out
    mom = -GRAVITY * (k.m * (cs * k.cx - sn * k.cy) + k.ml * (cs * k.hx - sn * k.hy))
    fy = -(k.m + k.ml) * GRAVITY
    d = k.delta
    c1 = (u1x + u2x, u1y + u2y, m1 + m2)
    c3 = (u3x, u3y, m3)
    c0 = (d * u2x, d * u2y + fy, d * m2 + mom)
    return c1, c3, c0


def _rotation_row(flat, th):
    """``cos, sin`` and per cable ``A_i - R b_i``, ``E R b_i`` at one inclination (floats).

    ``flat`` is ``crane.scalars['flat']``; the rows of :func:`_sample_table` are these on the
    scan grid.
    """
    a1x, a1y, b1x, b1y, a2x, a2y, b2x, b2y, a3x, a3y, b3x, b3y = flat
    cs, sn = math.cos(th), math.sin(th)
    r1x, r1y = cs * b1x - sn * b1y, sn * b1x + cs * b1y
    r2x, r2y = cs * b2x - sn * b2y, sn * b2x + cs * b2y
    r3x, r3y = cs * b3x - sn * b3y, sn * b3x + cs * b3y
    return (cs, sn, a1x - r1x, a1y - r1y, -r1y, r1x, a2x - r2x, a2y - r2y, -r2y, r2x,
            a3x - r3x, a3y - r3y, -r3y, r3x)


def _columns_row(k, row, px, py):
    """:func:`_columns` in floats, from a :func:`_rotation_row` (the root searches' kernel).

    Returns ``c1x, c1y, c1z, c3x, c3y, c3z, c0x, c0y, c0z``.
    """
    cs, sn, a1x, a1y, e1x, e1y, a2x, a2y, e2x, e2y, a3x, a3y, e3x, e3y = row
    lx, ly = a1x - px, a1y - py
    inv = 1.0 / math.sqrt(lx * lx + ly * ly)
    u1x, u1y = lx * inv, ly * inv
    lx, ly = a2x - px, a2y - py
    inv = 1.0 / math.sqrt(lx * lx + ly * ly)
    u2x, u2y = lx * inv, ly * inv
    lx, ly = a3x - px, a3y - py
    inv = 1.0 / math.sqrt(lx * lx + ly * ly)
    u3x, u3y = lx * inv, ly * inv
    m2 = e2x * u2x + e2y * u2y                 # (R b_2)^T E^T u_2 = (E R b_2) . u_2
    d = k.delta
    return (u1x + u2x, u1y + u2y, e1x * u1x + e1y * u1y + m2, u3x, u3y, e3x * u3x + e3y * u3y,
            d * u2x, d * u2y + k.fy, d * m2 + k.mc * cs - k.ms * sn)


def _det(c1x, c1y, c1z, c3x, c3y, c3z, c0x, c0y, c0z):
    """det[c1 c3 c0] of the columns of :func:`_columns`."""
    return (c1x * (c3y * c0z - c3z * c0y) - c3x * (c1y * c0z - c1z * c0y)
            + c0x * (c1y * c3z - c1z * c3y))


def _consistency_slope(k, px, py, th):
    """Return the consistency function f = det[c1 c3 c0] and df/dtheta at one inclination.

    Returns ``(f, df/dtheta)`` (N, N/rad), floats. Per cable, with ``l_i = A_i - P - R b_i``
    (``dl_i/dtheta = -e_i``, ``e_i = E R b_i``, ``de_i/dtheta = -R b_i``) and
    ``u_i = l_i / |l_i|``:
    ``du_i = (u_i (u_i . e_i) - e_i) / |l_i|`` and the moment ``m_i = e_i . u_i`` has
    ``dm_i = (E e_i) . u_i + ((u_i . e_i)^2 - |e_i|^2) / |l_i|``; the weights' moment
    ``mc cos - ms sin`` has ``-mc sin - ms cos``. With ``X = c3 x c0``, ``Y = c0 x c1``,
    ``Z = c1 x c3``: ``f = c1 . X`` and ``f' = c1' . X + c3' . Y + c0' . Z``.
    """
    cs, sn, a1x, a1y, e1x, e1y, a2x, a2y, e2x, e2y, a3x, a3y, e3x, e3y = _rotation_row(k.flat, th)
    out = []   # per cable: u = l / r, m = u . e, u' = (v_x, v_y), m' = n
    for ax, ay, ex, ey in ((a1x, a1y, e1x, e1y), (a2x, a2y, e2x, e2y), (a3x, a3y, e3x, e3y)):
        lx, ly = ax - px, ay - py
        r = sqrt(lx * lx + ly * ly)
        ux, uy = lx / r, ly / r
        w = ux * ex + uy * ey
        out.append((ux, uy, w, (ux * w - ex) / r, (uy * w - ey) / r,
                    ex * uy - ey * ux + (w * w - ex * ex - ey * ey) / r))
    (u1x, u1y, m1, v1x, v1y, n1), (u2x, u2y, m2, v2x, v2y, n2), (u3x, u3y, m3, v3x, v3y, n3) = out
    d = k.delta
    c1x, c1y, c1z = u1x + u2x, u1y + u2y, m1 + m2
    c0x, c0y, c0z = d * u2x, d * u2y + k.fy, d * m2 + k.mc * cs - k.ms * sn
    xx, xy, xz = u3y * c0z - m3 * c0y, m3 * c0x - u3x * c0z, u3x * c0y - u3y * c0x   # c3 x c0
    yx, yy, yz = c0y * c1z - c0z * c1y, c0z * c1x - c0x * c1z, c0x * c1y - c0y * c1x  # c0 x c1
    zx, zy, zz = c1y * m3 - c1z * u3y, c1z * u3x - c1x * m3, c1x * u3y - c1y * u3x    # c1 x c3
    f = c1x * xx + c1y * xy + c1z * xz
    slope = ((v1x + v2x) * xx + (v1y + v2y) * xy + (n1 + n2) * xz
             + v3x * yx + v3y * yy + n3 * yz
             + d * v2x * zx + d * v2y * zy + (d * n2 - k.mc * sn - k.ms * cs) * zz)
    return f, slope


def newton_in(fs, lo, hi, flo, fhi, step_tol=1e-8, maxiter=8):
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


def _consistency(k, px, py, th, xp=math):
    """det[c1 c3 c0] (N): zero exactly where a tension vector balances the wrench at (p, theta)."""
    if xp is math:
        return _det(*_columns_row(k, _rotation_row(k.flat, th), px, py))
    return _det(*(c for col in _columns(k, px, py, th, xp) for c in col))


def _tensions(k, px, py, th, xp=math, residual=False):
    """Tensions (t1, t2, t3) that balance the two force rows at (p, theta) (Cramer's rule).

    With ``residual``, also the largest component of the reduced equilibrium
    ``t1 c1 + t3 c3 + c0`` (the drum row holds by t2 = t1 + delta_t).
    """
    if xp is math:
        c1x, c1y, c1z, c3x, c3y, c3z, c0x, c0y, c0z = _columns_row(k, _rotation_row(k.flat, th),
                                                                   px, py)
    else:
        (c1x, c1y, c1z), (c3x, c3y, c3z), (c0x, c0y, c0z) = _columns(k, px, py, th, xp)
    det = c1x * c3y - c1y * c3x
    if xp is math and det == 0:
        raise ValueError(f'degenerate pose ({px:.4g}, {py:.4g}, theta {th:.4g}): the loop '
                         'strands and cable 3 are parallel, no tension balances the weight')
    t1 = (c0y * c3x - c0x * c3y) / det
    t3 = (c1y * c0x - c1x * c0y) / det
    if residual:
        res = max(abs(t1 * c1x + t3 * c3x + c0x), abs(t1 * c1y + t3 * c3y + c0y),
                  abs(t1 * c1z + t3 * c3z + c0z))
        return (t1, t1 + k.delta, t3), res
    return t1, t1 + k.delta, t3


def brent(f, xa, xb, fa=None, fb=None, xtol=2e-12, rtol=4 * np.finfo(float).eps, maxiter=100):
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


@dataclass(frozen=True)
class Equilibrium:
    """One static equilibrium of the platform with P held.

    Attributes
    ----------
    theta : float
        Inclination (rad).
    tensions : ndarray, shape (3,)
        t1, t2, t3 (N).
    delta_t : float
        t2 - t1 (N), eq. 9.
    residual : float
        Largest component of ``W t + w_e`` (N and N m).
    stable : bool or None
        Total stiffness (``K_a + K_p + K_g``) positive definite (None: not checked).
    stiffness : ndarray, shape (4, 4), or None
        The paper's K = K_a + K_p (eq. 16) at this equilibrium.
    """

    theta: float
    tensions: np.ndarray
    delta_t: float
    residual: float
    stable: bool
    stiffness: np.ndarray = None

    @property
    def taut(self):
        """All tensions positive (a cable cannot push)."""
        return bool(np.all(self.tensions > 0))


#: Samples of the inclination scan over (-pi/2, pi/2); roots closer than this are found by the
#: extremum check of find_roots.
SCAN_SAMPLES = 181
_EDGE = 1e-9
_RTOL = 4 * np.finfo(float).eps


def _scan_table(crane, samples):
    """Grid, A_i - R b_i, E R b_i and the weights' moments on the scan grid (cached per crane)."""
    key = ('consistency_scan', samples)
    table = crane.tables.get(key)
    if table is None:
        grid = np.linspace(-math.pi / 2 + _EDGE, math.pi / 2 - _EDGE, samples)
        cs, sn = np.cos(grid), np.sin(grid)
        bx, by = crane.b[:, 0, None], crane.b[:, 1, None]
        rb = np.stack([cs * bx - sn * by, sn * bx + cs * by], 1)        # (3, 2, n)
        (cx, cy), (hx, hy) = crane.c, crane.h
        table = (grid, crane.a[:, :, None] - rb, np.stack([-rb[:, 1], rb[:, 0]], 1),
                 -GRAVITY * crane.mass * (cs * cx - sn * cy), -GRAVITY * (cs * hx - sn * hy))
        crane.tables[key] = table
    return table


def _scan(crane, k, px, py, samples=SCAN_SAMPLES):
    """Sample the consistency function over the scan grid: (grid, values), shape (n,) each.

    The same function as :func:`_consistency`, with the three cables as one array axis and the
    inclination-only terms (``a_i - R b_i``, ``E R b_i``, the weights' moments) from a table.
    """
    grid, a_rb, perp, mom_c, mom_h = _scan_table(crane, samples)
    lvec = a_rb - np.array(((px,), (py,)))                                # (3, 2, n)
    sq = lvec * lvec
    u = lvec * (1.0 / np.sqrt(sq[:, 0] + sq[:, 1]))[:, None]
    pu = perp * u
    (u1x, u1y), (u2x, u2y), (u3x, u3y) = u
    m1, m2, m3 = pu[:, 0] + pu[:, 1]                                      # moments about P
    d = k.delta
    c1x, c1y, c1z = u1x + u2x, u1y + u2y, m1 + m2
    c0x = d * u2x
    c0y = d * u2y - (k.m + k.ml) * GRAVITY
    c0z = d * m2 + mom_c + k.ml * mom_h
    return grid, (c1x * (u3y * c0z - m3 * c0y) - u3x * (c1y * c0z - c1z * c0y)
                  + c0x * (c1y * m3 - c1z * u3y))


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


def find_roots(f, grid, values, xtol=1e-14):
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


def equilibrium_residual(crane, p, theta, tensions, payload_mass, loaded=True):
    """Residual ``W t + w_e`` of eq. 10 (shape (4,)): force (N), moments (N m)."""
    w = wrench_matrix(crane, p, theta)
    return w @ np.asarray(tensions, float) + external_wrench(crane, theta, payload_mass, loaded)


def equilibria(crane, p, payload_mass, loaded=True, samples=SCAN_SAMPLES):
    """Every equilibrium (theta, t) of the platform with P held, theta in (-pi/2, pi/2).

    Solves eq. 10 for the inclination and the three tensions: the drum row fixes delta_t
    (eq. 8), the remaining three rows are consistent only where ``det[c1 c3 c0] = 0``, which is
    scanned and refined to machine precision. Tensions may be negative (not physical; see
    Equilibrium.taut).

    Parameters
    ----------
    crane : CraneParams
    p : array_like, shape (2,)
        Platform reference point P (m).
    payload_mass : float
        Payload mass (kg).
    loaded : bool
        delta_t from eq. 8 (True) or zero (natural inclination).

    Returns
    -------
    list of Equilibrium
        Sorted by theta.
    """
    px, py, _ = check_pose(crane, p)
    ml = check_mass('payload mass', payload_mass)
    k = _Kernel(crane, ml, loaded)
    grid, values = _scan(crane, k, px, py, samples)
    return [_equilibrium(crane, k, px, py, th, ml)
            for th in find_roots(lambda t: _consistency(k, px, py, t), grid, values)]


def _equilibrium(crane, k, px, py, th, ml, check_stability=True, tensions=None):
    """Tensions, residual, stiffness and stability at a root theta of the consistency function.

    ``tensions``: the ``(t, residual)`` of :func:`_tensions` when the caller has them.
    """
    t, res = tensions or _tensions(k, px, py, th, residual=True)
    stable = kmat = None
    if check_stability:
        from .stiffness import stiffness_at   # stiffness imports this module

        kmat, stable = stiffness_at(crane, px, py, th, t, ml)
    return Equilibrium(float(th), np.array(t), t[1] - t[0], float(res), stable, kmat)


def secant(f, x0, x1, tol=1e-14, maxiter=50, bounds=(-math.pi / 2, math.pi / 2)):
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


def equilibrium_near(crane, p, payload_mass, theta_guess, loaded=True, check_stability=True):
    """Find the equilibrium nearest to theta_guess by a local solve (a control loop's warm start).

    One unknown (theta) instead of four: the secant method on the consistency function, then the
    tensions by Cramer's rule. Not a search: :func:`equilibria` finds every root.

    Returns
    -------
    Equilibrium
        With ``stable`` from the total stiffness (None when ``check_stability`` is False).
    """
    px, py, _ = check_pose(crane, p)
    ml = check_mass('payload mass', payload_mass)
    k = _Kernel(crane, ml, loaded)
    th0 = float(theta_guess)
    th = secant(lambda t: _consistency(k, px, py, t), th0, th0 + 1e-6)
    return _equilibrium(crane, k, px, py, th, ml, check_stability)


def select_equilibrium(equilibria_list):
    """Pick the equilibrium the crane settles in: stable, all cables taut, smallest |theta|.

    Raises
    ------
    ValueError
        If no equilibrium is stable with taut cables.
    """
    good = [e for e in equilibria_list if e.stable and e.taut]
    if not good:
        raise ValueError('no stable equilibrium with taut cables at this point')
    return min(good, key=lambda e: abs(e.theta))


def _sample_table(crane, samples=SCAN_SAMPLES):
    """Return the scan grid as floats with its tabled rotations (cached per crane).

    Per sample ``cos, sin`` and per cable ``A_i - R b_i`` and ``E R b_i``: what a sample of
    :func:`_outward_intervals` needs besides P and the payload. Also the order in which it
    samples: ``(j, old, nb, near, lo, hi, i, side, |theta_j|)`` for sample j next to the
    sampled ``old`` (and ``nb`` beyond it, -1 if not sampled yet), ``near`` the smallest |theta|
    of an interval that sample j can reveal, ``(lo, hi, i)`` the interval between j and old,
    ``side`` 1 above theta = 0 and 0 below, and |theta_j|. Sample ``mid`` (theta = 0) comes
    first.
    """
    key = ('consistency_samples', samples)
    table = crane.tables.get(key)
    if table is None:
        grid = _scan_table(crane, samples)[0].tolist()
        rows = [_rotation_row(crane.scalars['flat'], th) for th in grid]
        mid = samples // 2
        order = [(mid, mid, -1, 0.0, 0.0, 0.0, mid, 1, 0.0)]   # theta = 0 first, then out
        for step in range(1, mid + 1):
            # the closest interval sample j can reveal: the close pair around its neighbour
            near = grid[mid + step - 2] if step >= 2 else 0.0
            j = mid + step
            order.append((j, j - 1, j - 2 if step >= 2 else -1, near, grid[j - 1], grid[j], j - 1,
                          1, abs(grid[j])))
            j = mid - step
            order.append((j, j + 1, j + 2, near, grid[j], grid[j + 1], j, 0, abs(grid[j])))
        table = crane.tables[key] = (grid, rows, order)
    return table


def _column_bounds(crane, k, px, py):
    """Bounds over every inclination of the columns of det[c1 c3 c0] and of their derivatives.

    Returns ``((|c1|, |c1'|, |c1''|), (|c3|, ...), (|c0|, ...))`` or None when a cable could
    shrink to zero length. Per cable, with ``L_i = |A_i - P| - |b_i|`` bounding the cable length
    from below and ``beta_i = |b_i| / L_i`` (``|e_i| = |e_i'| = |e_i''| = |b_i|``, ``r_i' = -u_i .
    e_i``): ``|u_i| = 1``, ``|u_i'| <= beta_i``, ``|u_i''| <= beta_i (2 + 3 beta_i)`` (from
    ``u_i'' = (u_i' w_i + u_i w_i' - e_i') / r_i + (u_i w_i - e_i) w_i / r_i^2``, ``w_i = u_i .
    e_i``); ``|m_i| <= |b_i|``, ``|m_i'| <= |b_i| (1 + beta_i)``, ``|m_i''| <= |b_i| (1 + 4
    beta_i + 3 beta_i^2)`` (from ``m_i'' = e_i'' . u_i + 2 e_i' . u_i' + e_i . u_i''``); the
    weights' moment and its derivatives by ``sqrt(mc^2 + ms^2)``.
    """
    beta, mu, gam, nu = [], [], [], []
    for (ax, ay), bn in zip(k.a, crane.scalars['b_norm']):
        shortest = math.hypot(ax - px, ay - py) - bn
        if shortest <= 0:
            return None
        be = bn / shortest
        beta.append(be)
        mu.append(bn * (1.0 + be))
        gam.append(be * (2.0 + 3.0 * be))
        nu.append(bn * (1.0 + be * (4.0 + 3.0 * be)))
    b1, b2, b3 = crane.scalars['b_norm']
    moment = math.hypot(k.mc, k.ms)
    d = abs(k.delta)
    c1 = (math.sqrt(4.0 + (b1 + b2) ** 2), math.hypot(beta[0] + beta[1], mu[0] + mu[1]),
          math.hypot(gam[0] + gam[1], nu[0] + nu[1]))
    c3 = (math.sqrt(1.0 + b3 * b3), math.hypot(beta[2], mu[2]), math.hypot(gam[2], nu[2]))
    c0 = (math.hypot(d + abs(k.fy), d * b2 + moment), math.hypot(d * beta[1], d * mu[1] + moment),
          math.hypot(d * gam[1], d * nu[1] + moment))
    return c1, c3, c0


def _slope_bound(crane, k, px, py):
    """Upper bound of ``|d f / d theta|`` over every inclination, f = :func:`_consistency` (N/rad).

    f = det[c1 c3 c0] (eq. 10 reduced as in :func:`_columns`), so by the product rule and
    Hadamard's inequality ``|f'| <= |c1'||c3||c0| + |c1||c3'||c0| + |c1||c3||c0'|``, with the
    columns' sizes bounded over theta (:func:`_column_bounds`).
    Returns inf when a cable could shrink to zero length (``L_i <= 0``). About 2.5 times the
    largest slope on the scan grid at the median pose.
    """
    bounds = _column_bounds(crane, k, px, py)
    if bounds is None:
        return math.inf
    (n1, d1, _), (n3, d3, _), (n0, d0, _) = bounds
    return d1 * n3 * n0 + n1 * d3 * n0 + n1 * n3 * d0


def _curvature_bound(crane, k, px, py):
    """Upper bound of ``|d^2 f / d theta^2|`` over every inclination, f = :func:`_consistency`.

    As :func:`_slope_bound`, one order up (N/rad^2). With ``f = det[c1 c3 c0]``,
    ``f'' = det[c1'' c3 c0] + det[c1 c3'' c0] + det[c1 c3 c0''] + 2 (det[c1' c3' c0] +
    det[c1' c3 c0'] + det[c1 c3' c0'])``, each bounded by Hadamard's inequality with the
    columns' bounds of :func:`_column_bounds`. Returns inf when a cable could shrink to zero
    length. About 5 times the largest curvature on a fine grid at the median pose.
    """
    bounds = _column_bounds(crane, k, px, py)
    if bounds is None:
        return math.inf
    (n1, d1, s1), (n3, d3, s3), (n0, d0, s0) = bounds
    return (s1 * n3 * n0 + n1 * s3 * n0 + n1 * n3 * s0
            + 2.0 * (d1 * d3 * n0 + d1 * n3 * d0 + n1 * d3 * d0))


def _free_radius(f, slope, direction, curv):
    """How far from a sample (f, f') f certainly has no root in ``direction`` (+1 or -1) (rad).

    Taylor with ``|f''| <= curv``: ``|f(t + s h)| >= |f| + q h - curv h^2 / 2`` where ``q = s f'
    sign(f)``, positive up to the larger root of that quadratic.
    """
    q = slope * direction if f > 0 else -slope * direction
    return (q + sqrt(q * q + 2.0 * curv * abs(f))) / curv


def _certified_root(k, px, py, curv, grid, maxiter=12, extends=3):
    """Return the root of f closest to theta = 0 if Newton's method and a bound prove it is.

    Newton's method from theta = 0 on :func:`_consistency_slope` finds a root theta*; with
    ``|f''| <= curv`` (:func:`_curvature_bound`) f has no other root within ``2 |f'(theta*)| /
    curv`` of it (``|f(theta* + h)| >= |f'(theta*)| |h| - curv h^2 / 2``). The rest of
    ``[-|theta*|, |theta*|]`` is proven root-free by :func:`_free_radius` from theta = 0, extended
    from the end of each radius at most ``extends`` times per side. The grid step of the scan
    (``grid``) that holds theta* must lie inside the root's own interval too, so that the scan of
    :func:`equilibria` sees it as one sign change: then theta* is the root closest to 0 that
    :func:`equilibria` finds as well.

    Returns
    -------
    float or None
        theta* (rad), or None if Newton left (-1.5, 1.5) rad or did not converge, or the proof
        did not close (the caller then searches the scan's grid).
    """
    f0, g0 = _consistency_slope(k, px, py, 0.0)
    x, fx, gx = 0.0, f0, g0
    for _ in range(maxiter):
        if gx == 0:
            return None
        step = fx / gx
        root = x - step
        if not -1.5 < root < 1.5:
            return None
        # Newton's error after the step is about curv step^2 / (2 |f'|): converged below 1e-15
        if curv * step * step <= 2e-15 * abs(gx):
            break
        x = root
        fx, gx = _consistency_slope(k, px, py, x)
    else:
        return None
    ball = 2.0 * (abs(gx) - curv * abs(step)) / curv * (1.0 - 1e-9)
    last = len(grid) - 2
    j = min(max(int((root - grid[0]) // (grid[1] - grid[0])), 0), last)
    while j > 0 and grid[j] > root:          # the rounding of the division, either way
        j -= 1
    while j < last and grid[j + 1] <= root:
        j += 1
    if not root - ball < grid[j] <= root < grid[j + 1] < root + ball:
        return None
    near = abs(root)
    for side in (1.0, -1.0):
        # [0, near] on this side outside the root's interval: up to near - ball towards the
        # root; all of it on the other side, unless the interval reaches past 0 that far
        need = near - ball if side * root > 0 else (near if ball < 2.0 * near else 0.0)
        if need <= 0:
            continue
        t, ft, gt = 0.0, f0, g0
        for _ in range(extends + 1):
            if ft == 0:
                return None
            reach = abs(t) + _free_radius(ft, gt, side, curv)
            if reach >= need:
                break
            t = side * reach * (1.0 - 1e-12)
            ft, gt = _consistency_slope(k, px, py, t)
        else:
            return None
    return root


def _outward_intervals(k, px, py, table, values, limit, lip=0.0):
    """Yield the root intervals of :func:`_root_intervals` as sampling reveals them outwards.

    Samples :func:`_consistency` at the grid of ``table`` (:func:`_sample_table`) in its order,
    from theta = 0 outwards, into ``values`` (a list: None where not sampled yet, a sample
    already there is kept); stops when no unsampled interval can lie closer to theta = 0 than
    ``limit[0]`` (the caller lowers it as it finds roots), or when every sample is taken. Over
    the whole grid it yields the intervals that :func:`_root_intervals` finds in the same values.

    With ``lip`` > 0, a bound on ``|df/dtheta|`` (:func:`_slope_bound`), a sample v proves f
    root-free within ``|v| / lip`` of it: grid steps wholly inside are not sampled (a sign
    change or a close pair cannot lie there), and the tests of the scan run, with the samples
    they need taken then, only where a step is not proven root-free. Every interval that can
    hold a root is still yielded; only intervals proven empty are left out.
    """
    grid, rows, order = table

    def sample(j):   # into values: a sample already there is kept
        v = values[j]
        if v is None:
            v = values[j] = _det(*_columns_row(k, rows[j], px, py))
        return v

    inv = 1.0 / lip if lip > 0 else 0.0
    reach = [0.0, 0.0]         # |theta| below which the - and + side are proven root-free
    proof = [0.0, 0.0]         # the sample that proved it, per side (its sign is f's there)
    for j, old, nb, near, lo, hi, i, side, at in order:
        if near >= limit[0]:
            return
        if at < reach[side]:
            # no root from old to j. The proving sample is old or lies inside of it, so its
            # radius covers the step from nb to old as well (for old itself: a radius over one
            # step): no close pair around old either, nothing to test here
            continue
        v = sample(j)
        v1 = values[old]
        if v1 is None:
            # old was proven root-free, not sampled: f there has the proving sample's sign and
            # |f| >= lip (reach - |theta_old|); the scan's tests need it only for a sign change
            # or if |f(old)| could be below |v| (a minimum of |f| at old)
            sgn = v * proof[side]
            if sgn < 0 or (sgn > 0 and nb >= 0 and lip * (reach[side] - abs(grid[old])) < abs(v)):
                v1 = sample(old)
        if inv:
            r = at + abs(v) * inv
            if r > reach[side]:
                reach[side], proof[side] = r, v
                if j == old:     # theta = 0 proves both sides
                    reach[0], proof[0] = r, v
        if v == 0:
            yield grid[j], grid[j], j, 'zero'
        if v1 is None:
            continue             # same sign as old, and |f(old)| >= |v|: no interval here
        if v * v1 < 0:
            yield lo, hi, i, 'sign'
        if nb >= 0 and abs(v1) < abs(v) and v1 * v > 0:
            # old is a minimum of |f| between samples of its sign: a close pair?
            v2 = sample(nb)
            if abs(v1) < abs(v2) and v1 * v2 > 0 and _hides_pair(v, v1, v2):
                yield grid[min(j, nb)], grid[max(j, nb)], old, 'pair'


def _taut_stable(crane, k, px, py, th, ml):
    """Return the equilibrium at a root theta if its cables are taut and it is stable, or None.

    The stiffness is computed only for taut cables.
    """
    tr = _tensions(k, px, py, th, residual=True)
    if min(tr[0]) <= 0:
        return None
    eq = _equilibrium(crane, k, px, py, th, ml, tensions=tr)
    return eq if eq.stable else None


def stable_equilibrium(crane, p, payload_mass, loaded=True):
    """Return the stable equilibrium at P: ``select_equilibrium(equilibria(...))``, lazily.

    First :func:`_certified_root`: Newton's method from theta = 0 on f and its slope, with a bound
    on f'' (:func:`_curvature_bound`) proving that no root lies closer to 0 and that the scan's
    grid step around the root holds no other (at every one of 3000 random poses of the bench's
    range, 2990 of 3000 with |x| <= 0.8 m, 0.3 <= y <= 2.95 m; about 4 evaluations of f and
    f'). If that root is taut and stable it is the answer. Otherwise the grid search below runs.

    The grid search: the consistency function is sampled on the scan grid of
    :func:`equilibria` from theta = 0 outwards, one float sample at a time, and the same root
    intervals are found (sign changes, exact zeros, close pairs at minima of |f|); a root's
    stiffness is computed only if its cables are taut. Sampling ends once no unsampled interval
    can hold a root closer to 0 than the stable one found, and grid steps that a sample proves
    root-free through a bound on the slope of f (:func:`_slope_bound`) are not sampled: 15
    samples at the median pose instead of all 181 (25 without the bound), in plain floats. The
    roots found are those :func:`equilibria` finds within that range; a sign change is refined
    by Newton's method (:func:`newton_in`) from the two samples.

    Raises
    ------
    ValueError
        For bad input, if no equilibrium exists, or if none is stable with taut cables.
    """
    px, py, _ = check_pose(crane, p)
    ml = check_mass('payload mass', payload_mass)
    k = _Kernel(crane, ml, loaded)
    table = _sample_table(crane)
    grid = table[0]
    th = _certified_root(k, px, py, _curvature_bound(crane, k, px, py), grid)
    if th is not None:   # no other root is closer to 0: the answer if it is taut and stable
        eq = _taut_stable(crane, k, px, py, th, ml)
        if eq is not None:
            return eq
    values = [None] * len(grid)
    limit = [math.inf]
    best, found = None, False

    def f(t):
        return _consistency(k, px, py, t)

    def fs(t):
        return _consistency_slope(k, px, py, t)

    lip = _slope_bound(crane, k, px, py)
    for interval in _outward_intervals(k, px, py, table, values, limit, lip):
        lo, hi, i, kind = interval
        if kind == 'sign':   # Newton from the bracket's samples (Brent in _roots_in)
            roots = (newton_in(fs, lo, hi, values[i], values[i + 1]),)
        else:
            roots = _roots_in(f, grid, values, interval)
        for th in roots:
            found = True
            if best is not None and abs(th) >= abs(best.theta):
                continue
            eq = _taut_stable(crane, k, px, py, th, ml)
            if eq is not None:
                best = eq
                limit[0] = abs(eq.theta)
    if best is None:
        if not found:
            raise ValueError('no equilibrium exists with the platform held at '
                             f'({px:.4g}, {py:.4g})')
        raise ValueError('no stable equilibrium with taut cables at this point')
    return best


def tension_margin(crane, tensions):
    """Smallest distance of a tension to [t_min, t_max] (N): negative when outside.

    Parameters
    ----------
    tensions : sequence of 3 float
        t1, t2, t3 (N).

    Returns
    -------
    margin : float
    feasible : bool
    """
    lo, hi = crane.t_min, crane.t_max
    t1, t2, t3 = (float(t) for t in tensions)
    margin = min(t1 - lo, t2 - lo, t3 - lo, hi - t1, hi - t2, hi - t3)
    return margin, margin >= 0
