# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Compensated inverse kinematics along a whole path of task states, in arrays.

The plan check samples a plan at every control period (thousands of samples); each sample is
:func:`cdpc_ros.model.kinematics.inverse_kinematics` with the hoist length given and the
inclination warm-started from the sample before. Along a smooth path that chain follows one
branch of the consistency function's roots (eqs. 10-13: ``det[c1 c3 c0] = 0``), and the roots
of all samples can be found at once: the serial chain is solved at anchor samples only, the
inclination interpolated between them as the start, and the secant method (as in the scalar
solve, to 1e-14 rad) run on every sample together. The rest of the inverse kinematics (P_x from
eq. 72, the tensions of eq. 10 by Cramer's rule, the cable lengths, the drum angle, eq. 20's
loop lengths, the stretch ``t_i / k_i``) follows in arrays.

:func:`inverse_kinematics_path` returns None where the path is not that regular (a sample
whose root is not near its start, a step of the inclination the warm start would check, a pose
outside the frame, a slack cable, a payload above the hoist point): the caller then solves
sample by sample, which names the sample and the reason.

Units: m, rad, N, kg. Sign conventions: those of :mod:`cdpc_ros.model.kinematics`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .consistency import _consistency, _Kernel, _tensions
from .kinematics import inverse_kinematics, WARM_STEP
from .params import CraneParams, GRAVITY

#: Every how many samples the serial chain is solved to start the rest.
ANCHOR = 16
#: Largest distance (rad) of a sample's root from its interpolated start.
START_TOLERANCE = 0.01


@dataclass(frozen=True)
class PathIK:
    """The inverse kinematics of n samples (the fields of IKSolution, one row per sample).

    Attributes
    ----------
    p : ndarray, shape (n, 2)
        Platform reference point P (m).
    theta : ndarray, shape (n,)
        Platform inclination (rad, counter-clockwise).
    hoist_length : ndarray, shape (n,)
        h_l (m).
    drum_angle : ndarray, shape (n,)
        phi of D_p (rad).
    lengths : ndarray, shape (n, 3)
        Cable lengths |A_i - B_i| (m).
    tensions : ndarray, shape (n, 3)
        t_1, t_2, t_3 (N).
    unstretched : ndarray, shape (n, 3)
        The winches' pay-outs (m), eq. 20 less the stretch when elastic.
    motor_angles : ndarray, shape (n, 3)
        Winch angles (rad).
    """

    p: np.ndarray
    theta: np.ndarray
    hoist_length: np.ndarray
    drum_angle: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    unstretched: np.ndarray
    motor_angles: np.ndarray


def _secant(f, x0, tol=1e-14, maxiter=50):
    """Run secant iterations on every element of x0 at once (``f`` maps arrays to arrays).

    Returns the roots and whether each converged (a step under tol, or f exactly 0).
    """
    x0 = np.asarray(x0, float)
    x1 = x0 + 1e-6
    f0, f1 = f(x0), f(x1)
    done = f1 == 0.0
    for _ in range(maxiter):
        denom = f1 - f0
        live = ~done & (denom != 0.0)
        if not live.any():
            break
        step = np.zeros_like(x1)
        step[live] = f1[live] * (x1[live] - x0[live]) / denom[live]
        x2 = np.clip(x1 - step, -math.pi / 2 + 1e-12, math.pi / 2 - 1e-12)
        x0, f0, x1 = np.where(live, x1, x0), np.where(live, f1, f0), np.where(live, x2, x1)
        f1 = np.where(live, f(x1), f1)
        done |= live & ((np.abs(x1 - x0) < tol) | (f1 == 0.0))
    return x1, done


def inverse_kinematics_path(crane: CraneParams, ex: ArrayLike, py: ArrayLike, hl: ArrayLike,
                            masses: ArrayLike, mode: str = 'exact',
                            theta_guess: float | None = None,
                            elastic: bool = True) -> PathIK | None:
    """Compensated inverse kinematics (eqs. 10-13, 20, 72) of every sample of a path.

    Parameters
    ----------
    crane : CraneParams
    ex, py, hl : array_like, shape (n,)
        The task states: payload x E_x, platform height P_y, hoist length h_l (m).
    masses : array_like, shape (n,)
        Payload mass of each sample (kg).
    mode : {'exact', 'icr', 'none'}
        The compensation; 'icr' is solved sample by sample (its moment is not in arrays).
    theta_guess : float, optional
        The start of the first sample, as for inverse_kinematics.
    elastic : bool
        Subtract the cable stretch from the pay-outs.

    Returns
    -------
    PathIK or None
        None where the path is not regular (see the module docstring); then solve each sample
        with inverse_kinematics, warm-started from the one before, for the reason.
    """
    ex, py, hl, masses = (np.asarray(v, float).reshape(-1) for v in (ex, py, hl, masses))
    n = len(ex)
    if not n or not all(len(v) == n for v in (py, hl, masses)):
        raise ValueError('ex, py, hl and masses must be arrays of the same length > 0')
    if not np.all(np.isfinite(np.concatenate([ex, py, hl, masses]))) or np.any(hl < 0):
        return None
    hx, hy = float(crane.h[0]), float(crane.h[1])
    if mode == 'none':
        theta = np.zeros(n)
    elif mode == 'exact':
        theta = _exact_theta(crane, ex, py, hl, masses, theta_guess, hx, hy)
        if theta is None:
            return None
    else:
        return None
    cs, sn = np.cos(theta), np.sin(theta)
    px = ex - (cs * hx - sn * hy)
    if not _in_frame(crane, px, py, cs, sn):
        return None
    t = np.column_stack(_tensions(_kernel(crane, masses), px, py, theta, xp=np))
    if not np.all(t > 0):
        return None
    sc = crane.scalars
    lengths = np.empty((n, 3))
    for i, ((ax, ay), (bx, by)) in enumerate(zip(sc['a'], sc['b'])):
        lengths[:, i] = np.hypot(ax - px - (cs * bx - sn * by), ay - py - (sn * bx + cs * by))
    phi = geo.drum_angle_from_hoist_length(crane, hl)
    s = np.column_stack([lengths[:, 0] + crane.r_p * phi, lengths[:, 1] - crane.r_p * phi,
                         lengths[:, 2]])                                  # eq. 20
    if elastic:
        s = s - t / np.asarray(crane.k, float)
    return PathIK(np.column_stack([px, py]), theta, hl, phi, lengths, t, s,
                  s / crane.winch_radius)


def _exact_theta(crane, ex, py, hl, masses, theta_guess, hx, hy):
    """Return the inclinations of the exact compensation, or None where the path is irregular."""
    n = len(ex)
    anchors = sorted(set(range(0, n, ANCHOR)) | {n - 1})
    th, guess = {}, theta_guess
    try:
        for k in anchors:       # the serial chain, at the anchors
            ik = inverse_kinematics(crane, (ex[k], 0.0), masses[k], py[k], 'exact',
                                    theta_guess=guess, hoist_length=hl[k])
            th[k] = guess = ik.theta
    except ValueError:
        return None
    start = np.interp(np.arange(n), anchors, [th[k] for k in anchors])
    kernel = _kernel(crane, masses)

    def f(x):
        return _consistency(kernel, ex - (np.cos(x) * hx - np.sin(x) * hy), py, x, xp=np)
    theta, done = _secant(f, start)
    # the anchors' roots are the serial chain's, and no step between two samples is one the
    # warm start would have checked: the same branch of roots all along
    if not done.all() or np.max(np.abs(theta - start)) > START_TOLERANCE or \
            np.max(np.abs(theta[anchors] - [th[k] for k in anchors])) > 1e-10 or \
            (n > 1 and np.max(np.abs(np.diff(theta))) > WARM_STEP):
        return None
    return theta


def _kernel(crane, masses):
    """Return the consistency kernel (_Kernel) with a payload mass per sample (arrays)."""
    k = _Kernel(crane, 0.0, True)
    k.ml = masses
    k.delta = crane.loop_delta_t_per_kg * masses         # eq. 8, linear in the mass
    k.mc = -GRAVITY * (k.m * k.cx + masses * k.hx)        # the weights' moment and force
    k.ms = -GRAVITY * (k.m * k.cy + masses * k.hy)
    k.fy = -(k.m + masses) * GRAVITY
    return k


def _in_frame(crane, px, py, cs, sn):
    """Whether every pose has its anchors inside the frame and below their exit points."""
    sc = crane.scalars
    lo, hi = sc['frame_x']
    for (bx, by), (_, ay) in zip(sc['b'], sc['a']):
        wx = px + cs * bx - sn * by
        wy = py + sn * bx + cs * by
        if np.any(wx < lo - 1e-9) or np.any(wx > hi + 1e-9) or np.any(wy >= ay - 1e-6):
            return False
    return True


__all__ = ['inverse_kinematics_path', 'PathIK']
