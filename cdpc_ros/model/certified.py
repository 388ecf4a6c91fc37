# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The certified fast path of :func:`.statics.stable_equilibrium`.

From theta = 0 outwards, bounds on the consistency function's slope and curvature (from the
crane's geometry) certify that no root lies within a radius of a sample; the first stable, taut
root found that way is the one the full scan would select, at a fraction of its samples.
"""

import math
from math import sqrt

from .consistency import _columns_row, _consistency_slope, _det, _rotation_row, _scan_table
from .consistency import SCAN_SAMPLES
from .roots import _hides_pair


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
