# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Parasitic inclination (section 5): the ICR method (eqs. 56-68) and the exact equilibrium.

ICR method. The loop strands are taken as one cable C_12 from A_12 to B_12 (eqs. 61-62) carrying
t1 + t2, plus the couple m_12 = r_p delta_t of the tension difference (eq. 57). The platform then
turns about the intersection I of the lines L_12 and L_3 (eqs. 59-60, 63-64), and the moments
about I balance (eq. 56): ``m_12 + m_w = 0``, ``m_w = sum (c_j - i)^T E^T m_j g`` over the platform
weight at C (eq. 58) and the payload weight at H. With g = [0, -g] the moment of a weight about I
depends on i_x only: ``m_w = -g sum m_j (x_j - i_x)``. Every coordinate is linear in
(cos, sin, 1) of theta, so
``i_x = N(theta) / D(theta)`` with N, D quadratic forms, and multiplying eq. 56 by D and by
(1 + t^2)^3 after the half-angle substitution (eqs. 66-67) gives the 6th-order polynomial eq. 68.
The coefficients C_0..C_6 are computed numerically here by polynomial products;
scripts/derive_icr_polynomial.py derives them symbolically with sympy and the tests compare both.

Paper erratum: the printed eq. 65 garbles some terms (e.g. lambda_2); lambda, mu, nu here come
straight from the line equations 59-60: ``lambda = b_y - a_y``, ``mu = a_x - b_x``,
``nu = a_y b_x - a_x b_y``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from .geometry import check_pose, end_effector
from .params import check_finite, check_mass, GRAVITY
from .statics import equilibria, select_equilibrium
from .wrench import hoisting_delta_t
from .params import CraneParams


def _lin_to_poly(alpha, beta, gamma):
    """Write alpha cos + beta sin + gamma as a numerator over (1 + t^2), t = tan(theta/2), eq. 66.

    Returns coefficients in increasing powers of t (numpy.polynomial convention).
    """
    return np.array([alpha + gamma, 2.0 * beta, gamma - alpha])


def icr_polynomial(crane: CraneParams, p: ArrayLike, payload_mass: float,
                   loaded: bool = True) -> np.ndarray:
    """Coefficients C_0..C_6 of eq. 68 (increasing powers of t = tan(theta/2)).

    Parameters
    ----------
    crane : CraneParams
    p : array_like, shape (2,)
        Platform reference point (m).
    payload_mass : float
        Payload mass (kg).
    loaded : bool
        delta_t of eq. 8 (theta_m) or zero (theta_n).

    Returns
    -------
    ndarray, shape (7,)
        C_0 .. C_6 in N m.
    """
    P = np.polynomial.polynomial
    px, py = float(p[0]), float(p[1])
    a12 = 0.5 * (crane.a[0] + crane.a[1])      # eq. 61
    b12 = 0.5 * (crane.b[0] + crane.b[1])      # eq. 62 (platform frame)
    lines = []
    for a, b in ((a12, b12), (crane.a[2], crane.b[2])):
        bx = (b[0], -b[1], px)                 # x of p + R b as (cos, sin, 1) form
        by = (b[1], b[0], py)
        lam = _lin_to_poly(by[0], by[1], by[2] - a[1])             # lambda = b_y - a_y
        mu = _lin_to_poly(-bx[0], -bx[1], a[0] - bx[2])            # mu = a_x - b_x
        nu = _lin_to_poly(a[1] * bx[0] - a[0] * by[0], a[1] * bx[1] - a[0] * by[1],
                          a[1] * bx[2] - a[0] * by[2])              # nu = a_y b_x - a_x b_y
        lines.append((lam, mu, nu))
    (l1, m1, n1), (l2, m2, n2) = lines
    num = P.polysub(P.polymul(m1, n2), P.polymul(m2, n1))   # eq. 64 numerator of i_x
    den = P.polysub(P.polymul(l1, m2), P.polymul(l2, m1))   # eq. 64 denominator
    m, ml = crane.mass, float(payload_mass)
    mtot = m + ml
    # r_p delta_t - g (m C_x + m_l H_x), C_x = p_x + (R c)_x, H_x = p_x + (R h)_x
    q = _lin_to_poly(-GRAVITY * (m * crane.c[0] + ml * crane.h[0]),
                     GRAVITY * (m * crane.c[1] + ml * crane.h[1]),
                     crane.r_p * hoisting_delta_t(crane, ml, loaded) - GRAVITY * mtot * px)
    one_plus_t2 = np.array([1.0, 0.0, 1.0])
    coeffs = P.polyadd(P.polymul(q, den), GRAVITY * mtot * P.polymul(num, one_plus_t2))
    out = np.zeros(7)
    out[:len(coeffs)] = coeffs
    return out


def icr_point(crane: CraneParams, p: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """Instantaneous centre of rotation I (eqs. 59-64), base frame (m), shape (..., 2)."""
    from .geometry import rotation

    rot = rotation(theta)
    a12 = 0.5 * (crane.a[0] + crane.a[1])
    b12 = np.asarray(p, float) + rot @ (0.5 * (crane.b[0] + crane.b[1]))
    b3 = np.asarray(p, float) + rot @ crane.b[2]
    lam = np.array([b12[..., 1] - a12[1], b3[..., 1] - crane.a[2, 1]])
    mu = np.array([a12[0] - b12[..., 0], crane.a[2, 0] - b3[..., 0]])
    nu = np.array([a12[1] * b12[..., 0] - a12[0] * b12[..., 1],
                   crane.a[2, 1] * b3[..., 0] - crane.a[2, 0] * b3[..., 1]])
    ix = (mu[0] * nu[1] - mu[1] * nu[0]) / (lam[0] * mu[1] - lam[1] * mu[0])
    iy = (-nu[0] - lam[0] * ix) / mu[0]
    return np.stack([ix, iy], -1)


def icr_moment(crane: CraneParams, p: ArrayLike, theta: ArrayLike, payload_mass: float,
               loaded: bool = True) -> np.ndarray:
    """Left side of eq. 56, m_12 + m_w (N m), evaluated directly (no polynomial)."""
    from .geometry import hoist_point, rotation

    i = icr_point(crane, p, theta)
    c = np.asarray(p, float) + rotation(theta) @ crane.c
    h = hoist_point(crane, p, theta)
    m_w = -GRAVITY * (crane.mass * (c[..., 0] - i[..., 0])
                      + payload_mass * (h[..., 0] - i[..., 0]))
    return crane.r_p * hoisting_delta_t(crane, payload_mass, loaded) + m_w


def icr_roots(crane: CraneParams, p: ArrayLike, payload_mass: float,
              loaded: bool = True) -> list[float]:
    """Every real inclination in (-pi/2, pi/2) that solves eq. 68 (rad), sorted.

    Real roots of the polynomial are polished by Newton steps; roots where the lines L_12 and
    L_3 are parallel (D = 0, no ICR) are discarded.
    """
    P = np.polynomial.polynomial
    coeffs = icr_polynomial(crane, p, payload_mass, loaded)
    nz = np.nonzero(np.abs(coeffs) > 1e-14 * np.max(np.abs(coeffs)))[0]
    coeffs = coeffs[:nz[-1] + 1]
    d1 = P.polyder(coeffs)
    out = []
    for r in P.polyroots(coeffs):
        if abs(r.imag) > 1e-7 * max(1.0, abs(r.real)):
            continue
        t = r.real
        for _ in range(3):
            dv = P.polyval(t, d1)
            if dv == 0:
                break
            t -= P.polyval(t, coeffs) / dv
        if abs(t) < 1.0:  # |theta| < pi/2
            out.append(2.0 * math.atan(t))
    return sorted(out)


@dataclass(frozen=True)
class Inclination:
    """Natural, loaded and parasitic inclination at one platform point (rad), section 5."""

    theta_natural: float
    theta_loaded: float
    roots_natural: tuple
    roots_loaded: tuple
    end_effector_natural: np.ndarray
    end_effector_loaded: np.ndarray

    @property
    def theta_parasitic(self) -> float:
        """theta_m - theta_n (rad)."""
        return self.theta_loaded - self.theta_natural

    @property
    def positioning_error(self) -> float:
        """|e_m - e_n| (m), the payload displacement caused by the hoisting torque."""
        return float(np.linalg.norm(self.end_effector_loaded - self.end_effector_natural))


def _closest(roots, theta_ref=0.0):
    return min(roots, key=lambda r: abs(r - theta_ref))


def inclination(crane: CraneParams, p: ArrayLike, payload_mass: float, hoist_length: float,
                method: str = 'exact') -> Inclination:
    """theta_n, theta_m, theta_p and the end-effector points e_n, e_m (eqs. 69-73).

    Parameters
    ----------
    crane : CraneParams
    p : array_like, shape (2,)
        Platform reference point (m).
    payload_mass : float
        Payload mass (kg).
    hoist_length : float
        Hoist cable length h_l (m), >= 0.
    method : {'exact', 'icr'}
        'icr': roots of eq. 68; 'exact': the full equilibrium of eq. 10 (stable, taut root).

    Raises
    ------
    ValueError
        For an unknown method, bad numbers, a point outside the frame, or no solution.
    """
    px, py, _ = check_pose(crane, p)
    ml = check_mass('payload mass', payload_mass)
    hl = check_finite('hoist length', hoist_length)
    if hl < 0:
        raise ValueError(f'hoist length must be >= 0 m, got {hl}')
    if method == 'icr':
        rn = icr_roots(crane, (px, py), ml, loaded=False)
        rm = icr_roots(crane, (px, py), ml, loaded=True)
        if not rn or not rm:
            raise ValueError('the ICR polynomial (eq. 68) has no real root in (-pi/2, pi/2) here')
        th_n = _closest(rn)
        th_m = _closest(rm, th_n)
    elif method == 'exact':
        en = equilibria(crane, (px, py), ml, loaded=False)
        em = equilibria(crane, (px, py), ml, loaded=True)
        rn = [e.theta for e in en]
        rm = [e.theta for e in em]
        th_n = select_equilibrium(en).theta
        th_m = select_equilibrium(em).theta
    else:
        raise ValueError(f"unknown inclination method {method!r}: use 'exact' or 'icr'")
    e_n = end_effector(crane, (px, py), th_n, hl)
    e_m = end_effector(crane, (px, py), th_m, hl)
    return Inclination(th_n, th_m, tuple(rn), tuple(rm), e_n, e_m)
