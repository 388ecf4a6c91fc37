# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The consistency function of the equilibrium with P held, in scalar kernels (eqs. 10-13).

With P held, the four equilibrium equations ``W t + w_e = 0`` (eq. 10) in the three tensions have a
solution only where ``det[c1 c3 c0] = 0``: the consistency function of theta, whose roots are the
equilibria. The kernels work on pure floats (or numpy arrays with ``xp=np``) for the inverse
kinematics, the workspace grid and the equilibrium solvers alike.
"""

import math
from math import sqrt

import numpy as np

from .params import GRAVITY
from .wrench import hoisting_delta_t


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


#: Samples of the inclination scan over (-pi/2, pi/2); roots closer than this are found by the
#: extremum check of find_roots.
SCAN_SAMPLES = 181
_EDGE = 1e-9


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
