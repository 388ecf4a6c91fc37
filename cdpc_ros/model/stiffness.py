# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Elasto-static model: stiffness matrices of eqs. 14-36, over r = (p_x, p_y, theta, phi).

``K = K_a + K_p`` (eq. 16) is the paper's stiffness: the change of the external wrench that holds
the platform displaced by dr. K_a (eq. 27) comes from the turning cable directions at constant
tension, K_p = W K_l W^T (eq. 21) from the cable springs. Stability also needs the load stiffness
K_g of the weights, whose moment about P changes with theta; ``K_a + K_p + K_g`` is the Hessian of
the potential energy, symmetric at an equilibrium.

Sign note: the paper's eqs. 25 and 29 carry a sign slip (d l_i = -dp - R E b_i d theta from eq. 1);
the formulas below follow eq. 1 and are checked against finite differences in the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
from numpy.typing import ArrayLike

from .geometry import cable_vectors, E, rotation
from .params import GRAVITY
from .wrench import wrench_matrix
from .params import CraneParams


def active_stiffness(crane: CraneParams, p: ArrayLike, theta: ArrayLike,
                     tensions: ArrayLike) -> np.ndarray:
    """Active stiffness K_a = -sum t_i dw_i/dr (eqs. 23-36).

    Parameters
    ----------
    p : array_like, shape (..., 2)
    theta : float or ndarray, shape (...)
    tensions : array_like, shape (..., 3)
        Cable tensions (N).

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    t = np.asarray(tensions, float)
    _, length, u, rb = cable_vectors(crane, p, theta)
    eye = np.eye(2)
    proj = (eye - u[..., :, None] * u[..., None, :]) / length[..., None, None]  # (I - u u^T)/l
    reb = rb @ E.T  # rows (R E b_i)^T = (E R b_i)^T
    # broadcast products rather than einsum: the same sums, faster on one pose
    du_dp = -proj                                                 # eq. 28
    du_dth = -(proj * reb[..., None, :]).sum(-1)                  # eq. 29 (sign from eq. 1)
    rbe = rb @ E.T                                                # rows (R b_i)^T E^T
    dm_dp = (rbe[..., :, None] * du_dp).sum(-2)                   # eq. 31
    dm_dth = -np.sum(rb * u, -1) + np.sum(rbe * du_dth, -1)       # eq. 32
    shape = t.shape[:-1] + (4, 4)
    ka = np.zeros(np.broadcast_shapes(shape, length.shape[:-1] + (4, 4)))
    tt = t[..., :, None]
    ka[..., 0:2, 0:2] = -(tt[..., None] * du_dp).sum(-3)
    ka[..., 0:2, 2] = -(tt * du_dth).sum(-2)
    ka[..., 2, 0:2] = -(tt * dm_dp).sum(-2)
    ka[..., 2, 2] = -np.sum(t * dm_dth, -1)
    return ka  # drum column and row: eqs. 30, 33-36 are zero


def passive_stiffness(crane: CraneParams, p: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """Passive stiffness K_p = W K_l W^T of eqs. 21-22, shape (..., 4, 4)."""
    w = wrench_matrix(crane, p, theta)
    return np.einsum('...ij,j,...kj->...ik', w, crane.k, w)


def load_stiffness(crane: CraneParams, theta: ArrayLike, payload_mass: float) -> np.ndarray:
    """Load stiffness K_g = -d w_g / dr of the platform and payload weights, shape (..., 4, 4).

    Only the (theta, theta) entry is non-zero: ``-g (m (R c)_y + m_l (R h)_y)``, positive when the
    weights hang below P.
    """
    theta = np.asarray(theta, float)
    rot = rotation(theta)
    kg = np.zeros(theta.shape + (4, 4))
    kg[..., 2, 2] = -GRAVITY * (crane.mass * (rot @ crane.c)[..., 1]
                                + payload_mass * (rot @ crane.h)[..., 1])
    return kg


def stiffness(crane: CraneParams, p: ArrayLike, theta: ArrayLike,
              tensions: ArrayLike) -> np.ndarray:
    """Return the paper's stiffness K = K_a + K_p (eq. 16), shape (..., 4, 4)."""
    return active_stiffness(crane, p, theta, tensions) + passive_stiffness(crane, p, theta)


def stiffness_at(crane: CraneParams, px: float, py: float, theta: float, tensions: Sequence[float],
                 payload_mass: float) -> tuple[np.ndarray, bool]:
    """K = K_a + K_p (eq. 16) and the stability test at one pose, in plain floats.

    The same sums as :func:`active_stiffness` and :func:`passive_stiffness` written out for one
    pose (a tenth of their time there), for the equilibrium searches. Per cable, with
    ``P_i = (I - u_i u_i^T) / l_i`` and ``e_i = E R b_i``: ``K_a[0:2, 0:2] = sum t_i P_i``,
    ``K_a[0:2, 2] = sum t_i P_i e_i`` (eq. 29 with eq. 1's sign), ``K_a[2, 2] = sum t_i
    (R b_i . u_i + e_i^T P_i e_i)`` (eq. 32); ``K_p = sum k_i w_i w_i^T`` (eq. 21).

    Parameters
    ----------
    px, py, theta : float
        Pose (m, m, rad).
    tensions : sequence of 3 float
        t1, t2, t3 (N).
    payload_mass : float
        For the load stiffness K_g of the stability test (kg).

    Returns
    -------
    k : ndarray, shape (4, 4)
        K_a + K_p.
    stable : bool
        Whether ``K_a + K_p + K_g`` is positive definite: the same test as
        :func:`positive_definite` (K_a, K_p and K_g are symmetric here), by an LDL^T
        factorisation in floats.
    """
    sc = crane.scalars
    cs, sn = math.cos(theta), math.sin(theta)
    rp = crane.r_p
    ka00 = ka01 = ka11 = ka02 = ka12 = ka22 = 0.0
    # K_p = sum k_i w_i w_i^T (eq. 21), upper triangle, with w_i = (u_i, (R b_i)^T E^T u_i, dr_i)
    q00 = q01 = q02 = q03 = q11 = q12 = q13 = q22 = q23 = q33 = 0.0
    drum = (-rp, rp, 0.0)
    for (ax, ay), (bx, by), t, dr, ki in zip(sc['a'], sc['b'], tensions, drum, sc['k']):
        rbx, rby = cs * bx - sn * by, sn * bx + cs * by
        lx, ly = ax - px - rbx, ay - py - rby
        length = math.sqrt(lx * lx + ly * ly)
        ux, uy = lx / length, ly / length
        tl = t / length
        p00, p01, p11 = tl * (1.0 - ux * ux), -tl * ux * uy, tl * (1.0 - uy * uy)  # t_i P_i
        ex, ey = -rby, rbx
        pe0, pe1 = p00 * ex + p01 * ey, p01 * ex + p11 * ey
        ka00 += p00
        ka01 += p01
        ka11 += p11
        ka02 += pe0
        ka12 += pe1
        ka22 += t * (rbx * ux + rby * uy) + ex * pe0 + ey * pe1
        w2 = rbx * uy - rby * ux
        kx, ky, km, kd = ki * ux, ki * uy, ki * w2, ki * dr
        q00 += kx * ux
        q01 += kx * uy
        q02 += kx * w2
        q03 += kx * dr
        q11 += ky * uy
        q12 += ky * w2
        q13 += ky * dr
        q22 += km * w2
        q23 += km * dr
        q33 += kd * dr
    (cx, cy), (hx, hy) = sc['c'], sc['h']
    kg = -GRAVITY * (crane.mass * (sn * cx + cs * cy) + payload_mass * (sn * hx + cs * hy))
    k00, k01, k02, k03 = ka00 + q00, ka01 + q01, ka02 + q02, q03
    k11, k12, k13 = ka11 + q11, ka12 + q12, q13
    k22, k23, k33 = ka22 + q22, q23, q33
    k = np.array((k00, k01, k02, k03, k01, k11, k12, k13, k02, k12, k22, k23,
                  k03, k13, k23, k33)).reshape(4, 4)
    return k, _cholesky_positive(k00, k01, k02, k03, k11, k12, k13, k22 + kg, k23, k33)


def _cholesky_positive(a00, a01, a02, a03, a11, a12, a13, a22, a23, a33):
    """Whether the symmetric 4x4 matrix with this upper triangle is positive definite.

    Its LDL^T factorisation (Cholesky without square roots) has four positive pivots exactly
    when it is (Sylvester's criterion: the pivots are ratios of leading principal minors).
    """
    if not a00 > 0:
        return False
    l10, l20, l30 = a01 / a00, a02 / a00, a03 / a00
    d1 = a11 - l10 * a01
    if not d1 > 0:
        return False
    l21, l31 = (a12 - l20 * a01) / d1, (a13 - l30 * a01) / d1
    d2 = a22 - l20 * a02 - l21 * l21 * d1
    if not d2 > 0:
        return False
    l32 = (a23 - l30 * a02 - l31 * l21 * d1) / d2
    return a33 - l30 * a03 - l31 * l31 * d1 - l32 * l32 * d2 > 0


def positive_definite(k: ArrayLike) -> np.ndarray:
    """Whether a (stack of) stiffness matrix is positive definite, shape (..., 4, 4) -> (...).

    The symmetric part is tested: K_a + K_p + K_g is symmetric up to rounding (eq. 16 + K_g).
    """
    sym = 0.5 * (k + np.swapaxes(k, -1, -2))
    return np.linalg.eigvalsh(sym)[..., 0] > 0   # eigenvalues in ascending order


def total_stiffness(crane: CraneParams, p: ArrayLike, theta: ArrayLike, tensions: ArrayLike,
                    payload_mass: float) -> np.ndarray:
    """K_a + K_p + K_g: the Hessian of the potential energy; positive definite when stable."""
    return stiffness(crane, p, theta, tensions) + load_stiffness(crane, theta, payload_mass)
