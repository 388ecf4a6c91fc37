# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Equilibria of the CDPC for a held point P (eqs. 10-13), their stability and tension margins.

The wrench matrix and external wrench are in :mod:`.wrench` (orders and signs there); the
equilibria are the roots of the consistency function (:mod:`.consistency`) in theta, found by
scanning (-pi/2, pi/2) (:func:`equilibria`), by a local solve from a guess
(:func:`equilibrium_near`), or first from theta = 0 outwards with the certified fast path of
:mod:`.certified` (:func:`stable_equilibrium`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from .certified import _certified_root, _curvature_bound, _outward_intervals, _sample_table
from .certified import _slope_bound
from .consistency import _consistency, _consistency_slope, _Kernel, _scan, _tensions
from .consistency import SCAN_SAMPLES
from .geometry import check_pose
from .params import check_mass
from .roots import _roots_in, find_roots, newton_in, secant
from .stiffness import stiffness_at
from .wrench import external_wrench, wrench_matrix
from .params import CraneParams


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
    def taut(self) -> bool:
        """All tensions positive (a cable cannot push)."""
        return bool(np.all(self.tensions > 0))


def equilibrium_residual(crane: CraneParams, p: ArrayLike, theta: float, tensions: ArrayLike,
                         payload_mass: float, loaded: bool = True) -> np.ndarray:
    """Residual ``W t + w_e`` of eq. 10 (shape (4,)): force (N), moments (N m)."""
    w = wrench_matrix(crane, p, theta)
    return w @ np.asarray(tensions, float) + external_wrench(crane, theta, payload_mass, loaded)


def equilibria(crane: CraneParams, p: ArrayLike, payload_mass: float, loaded: bool = True,
               samples: int = SCAN_SAMPLES) -> list[Equilibrium]:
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

        kmat, stable = stiffness_at(crane, px, py, th, t, ml)
    return Equilibrium(float(th), np.array(t), t[1] - t[0], float(res), stable, kmat)


def equilibrium_near(crane: CraneParams, p: ArrayLike, payload_mass: float, theta_guess: float,
                     loaded: bool = True, check_stability: bool = True) -> Equilibrium:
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


def select_equilibrium(equilibria_list: Sequence[Equilibrium]) -> Equilibrium | None:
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


def _taut_stable(crane, k, px, py, th, ml):
    """Return the equilibrium at a root theta if its cables are taut and it is stable, or None.

    The stiffness is computed only for taut cables.
    """
    tr = _tensions(k, px, py, th, residual=True)
    if min(tr[0]) <= 0:
        return None
    eq = _equilibrium(crane, k, px, py, th, ml, tensions=tr)
    return eq if eq.stable else None


def stable_equilibrium(crane: CraneParams, p: ArrayLike, payload_mass: float,
                       loaded: bool = True) -> Equilibrium | None:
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


def tension_margin(crane: CraneParams, tensions: ArrayLike) -> tuple[float, bool]:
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
