# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The forward geometrico-static model: winch angles and payload mass to the equilibrium.

From the three winch angles and the payload mass to the equilibrium pose, tensions and payload
point, with linear-elastic cables (eq. 17, ``t_i = k_i (L_i(r) - L0_i)``, solved by Newton with
the total stiffness as Jacobian) or rigid cables.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .params import check_mass
from .consistency import _Kernel, _tensions
from .statics import equilibrium_residual
from .wrench import external_wrench, hoisting_delta_t, wrench_matrix
from .stiffness import active_stiffness, load_stiffness, positive_definite
from .stiffness import total_stiffness
from .params import CraneParams

#: Largest tension the forward model accepts, in units of t_max: beyond it the winch angles
#: stretch the cables to a pose no crane reaches (angles that pay out no cable at all give
#: 10 kN, 48 t_max, on the default crane; the inverse kinematics' poses stay below 3 t_max).
MAX_TENSION_RATIO = 10.0


@dataclass(frozen=True)
class FKSolution:
    """Result of forward_kinematics: the equilibrium reached with given winch angles."""

    p: np.ndarray
    theta: float
    drum_angle: float
    hoist_length: float
    tensions: np.ndarray
    end_effector: np.ndarray
    residual: float
    iterations: int


def _initial_guess(crane, s):
    """Pose with theta = 0 whose mean loop strand and cable 3 have the paid-out lengths."""
    a12 = 0.5 * (crane.a[0] + crane.a[1])
    b12 = 0.5 * (crane.b[0] + crane.b[1])
    # circles around A_12 - b12 (radius s12) and A_3 - b3 (radius s3) for P
    c1, c2 = a12 - b12, crane.a[2] - crane.b[2]
    r1 = 0.5 * (s[0] + s[1])
    r2 = s[2]
    d = np.linalg.norm(c2 - c1)
    x = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    y2 = r1 * r1 - x * x
    if y2 < 0:
        # the unstretched lengths do not reach (cables under high tension, near the ceiling):
        # on the line between the circles, where they come closest; the elastic solve stretches
        x = min(max(x, 0.01 * d), 0.99 * d)
        y2 = (0.01 * d) ** 2
    ex = (c2 - c1) / d
    ey = np.array([-ex[1], ex[0]])
    p = c1 + x * ex - math.sqrt(y2) * ey * np.sign(ey[1])
    _, length, _, _ = geo.cable_vectors(crane, p, 0.0)
    phi = (s[0] - length[0]) / crane.r_p
    return np.array([p[0], p[1], 0.0, phi])


def forward_kinematics(crane: CraneParams, motor_angles: ArrayLike, payload_mass: float,
                       guess: ArrayLike | None = None, elastic: bool = True, tol: float = 1e-9,
                       maxiter: int = 60) -> FKSolution:
    """Forward geometrico-static model: winch angles to the equilibrium pose.

    Parameters
    ----------
    crane : CraneParams
    motor_angles : array_like, shape (3,)
        Winch angles q (rad).
    payload_mass : float
        Payload mass (kg).
    guess : array_like, shape (4,), optional
        (p_x, p_y, theta, phi) to start from (the previous solution); default from geometry.
    elastic : bool
        Linear-elastic cables (eq. 17) or rigid cables.

    Returns
    -------
    FKSolution
        The stable equilibrium (total stiffness positive definite); a warm start that fails or
        lands on an unstable one is retried from the geometric guess.

    Raises
    ------
    ValueError
        If the angles are not finite or no stable equilibrium with taut cables is reached.
    """
    q = np.asarray(motor_angles, dtype=float)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        raise ValueError(f'motor angles must be three finite numbers, got {motor_angles!r}')
    ml = check_mass('payload mass', payload_mass)
    s = geo.unstretched_lengths(crane, q)
    if guess is not None:       # a warm start: kept if it lands on the stable equilibrium
        try:
            r, t, res, it = _solve(crane, s, ml, np.array(guess, dtype=float), elastic, tol,
                                   maxiter)
            if is_stable(crane, r[:2], float(r[2]), t, ml):
                return _fk_solution(crane, r, t, res, it)
        except ValueError:
            pass
    first = None
    for theta0 in COLD_STARTS:
        try:
            start = _initial_guess(crane, s)
            start[2] = theta0
            r, t, res, it = _solve(crane, s, ml, start, elastic, tol, maxiter, rigid_first=True)
        except ValueError as err:
            first = first or err
            continue
        if np.max(t) > MAX_TENSION_RATIO * crane.t_max:
            i = int(np.argmax(t))
            raise ValueError(f'the winch angles pull cable {i + 1} to {t[i]:.0f} N, more than '
                             f'{MAX_TENSION_RATIO:g} x t_max ({crane.t_max:g} N): too little '
                             'cable paid out for any pose of the crane')
        if is_stable(crane, r[:2], float(r[2]), t, ml):
            return _fk_solution(crane, r, t, res, it)
        first = first or ValueError('the winch angles reach only an unstable equilibrium')
    raise first


#: Inclinations (rad) the cold forward model starts from, in turn, until one reaches the stable
#: equilibrium: strongly inclined ones (a platform near a side with the strands nearly slack)
#: are not reached from theta = 0.
COLD_STARTS = (0.0, 0.35, -0.35, 0.7, -0.7, 1.05, -1.05)


def _fk_solution(crane, r, t, res, it):
    p, th, phi = r[:2], float(r[2]), float(r[3])
    hl = float(geo.hoist_length_from_drum_angle(crane, phi))
    return FKSolution(p, th, phi, hl, t, geo.end_effector(crane, p, th, hl), res, it)


def _solve(crane, s, ml, r, elastic, tol, maxiter, rigid_first=False):
    """Return (r, t, residual, iterations) of the equilibrium Newton reaches from r.

    ``rigid_first`` (a cold start): the rigid equilibrium first; for elastic cables a second
    rigid solve with the lengths stretched by the rigid tensions starts Newton next to the
    elastic equilibrium. Where the unstretched cables cannot reach any pose (near the ceiling
    only their stretch lets the platform hang), Newton on the elastic model from r itself.
    """
    t = res = it = None
    if rigid_first or not elastic:
        try:
            r, t, res, it = _solve_rigid(crane, s, ml, r, tol, maxiter)
            if elastic:
                r, t, _, _ = _solve_rigid(crane, s + t / crane.k, ml, r, tol, maxiter)
        except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
            if not elastic:
                raise ValueError('no equilibrium with taut rigid cables for these winch '
                                 'angles') from None
    if elastic:
        r, t, res, it = _solve_elastic(crane, s, ml, r, tol, maxiter)
    if t is None:
        raise ValueError('no equilibrium for these winch angles')
    return r, t, res, it


def _no_equilibrium(res):
    return ValueError('no equilibrium with taut cables for these winch angles '
                      f'(residual {res:.3g})')


def _elastic_tensions(crane, r, s):
    _, length, _, _ = geo.cable_vectors(crane, r[:2], r[2])
    stretch = geo.effective_lengths(crane, length, r[3]) - s
    return crane.k * np.maximum(stretch, 0.0), stretch > 0


def _balance_drum(crane, r, s, ml):
    """Set the drum angle of r so that the drum row of eq. 10 holds at r's pose.

    With the pose fixed the drum row is linear in phi: ``r_p (t2 - t1) = m_l g r_h / ratio`` with
    ``t1 = k1 (l1 + r_p phi - s1)``, ``t2 = k2 (l2 - r_p phi - s2)``. A warm start taken from the
    previous cycle then carries the strands' tensions over, not a stale drum angle.
    """
    _, length, _, _ = geo.cable_vectors(crane, r[:2], r[2])
    k1, k2 = crane.k[0], crane.k[1]
    d = hoisting_delta_t(crane, ml)
    r = np.array(r, dtype=float)
    r[3] = (k2 * (length[1] - s[1]) - k1 * (length[0] - s[0]) - d) / (crane.r_p * (k1 + k2))
    return r


def _solve_elastic(crane, s, ml, r, tol, maxiter):
    r = _balance_drum(crane, r, s, ml)

    def residual(r):
        t, taut = _elastic_tensions(crane, r, s)
        w = wrench_matrix(crane, r[:2], r[2])
        return w @ t + external_wrench(crane, r[2], ml), t, taut, w

    f, t, taut, w = residual(r)
    it = 0
    while it < maxiter and np.max(np.abs(f)) >= tol:
        it += 1
        # Newton step with the total stiffness as Jacobian. Every spring counts, slack or not: a
        # warm start a little off (a cable a millimetre slack) must step back to tension, not
        # along the direction the slack cable no longer holds
        jac = -(active_stiffness(crane, r[:2], r[2], t) + load_stiffness(crane, r[2], ml)
                + np.einsum('ij,j,kj->ik', w, crane.k, w))
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(jac, -f, rcond=None)[0]
        norm0 = np.max(np.abs(f))
        alpha = 1.0
        while True:
            trial = r + alpha * step
            if abs(trial[2]) < math.pi / 2:
                new = residual(trial)
                if np.max(np.abs(new[0])) < max(norm0, tol) or alpha < 1e-6:
                    break
            alpha *= 0.5
        r = trial
        f, t, taut, w = new
        # at the rounding floor of k * stretch (a step below a femtometre): no better answer
        if np.max(np.abs(alpha * step)) < 1e-15 or alpha < 1e-6:
            break
    res = float(np.max(np.abs(f)))
    if res > 1e-6 or not np.all(t > 0):
        raise _no_equilibrium(res)
    return r, t, res, it


def _solve_rigid(crane, s, ml, r, tol, maxiter):
    """Rigid cables: unknowns (p_x, p_y, theta, t1, t3), t2 = t1 + delta_t."""
    k = _Kernel(crane, ml, True)
    x = np.array([r[0], r[1], r[2], 0.0, 0.0])
    x[3], _, x[4] = _tensions(k, x[0], x[1], x[2])

    def residual(x):
        t = np.array([x[3], x[3] + k.delta, x[4]])
        w = wrench_matrix(crane, x[:2], x[2])
        _, length, _, _ = geo.cable_vectors(crane, x[:2], x[2])
        f = w[:3] @ t + external_wrench(crane, x[2], ml)[:3]
        return np.concatenate([f, [length[0] + length[1] - s[0] - s[1], length[2] - s[2]]]), t, w

    f, t, w = residual(x)
    for it in range(1, maxiter + 1):
        jac = np.zeros((5, 5))
        jac[:3, :3] = -(active_stiffness(crane, x[:2], x[2], t)
                        + load_stiffness(crane, x[2], ml))[:3, :3]
        jac[:3, 3] = w[:3, 0] + w[:3, 1]
        jac[:3, 4] = w[:3, 2]
        jac[3, :3] = -(w[:3, 0] + w[:3, 1])  # dl/dr = -W^T (eq. 20)
        jac[4, :3] = -w[:3, 2]
        step = np.linalg.solve(jac, -f)
        x = x + step
        f, t, w = residual(x)
        if np.max(np.abs(f)) < tol or np.max(np.abs(step)) < 1e-15:
            break
    res = float(np.max(np.abs(f)))
    if res > 1e-6 or not np.all(t > 0) or not abs(x[2]) < math.pi / 2:
        raise _no_equilibrium(res)
    _, length, _, _ = geo.cable_vectors(crane, x[:2], x[2])
    phi = (s[0] - length[0]) / crane.r_p
    full = np.array([x[0], x[1], x[2], phi])
    fres = float(np.max(np.abs(equilibrium_residual(crane, x[:2], x[2], t, ml))))
    return full, t, max(res, fres), it


def is_stable(crane: CraneParams, p: ArrayLike, theta: float, tensions: ArrayLike,
              payload_mass: float) -> bool:
    """Total stiffness positive definite at a pose (see stiffness.total_stiffness)."""
    return bool(positive_definite(total_stiffness(crane, p, theta, tensions, payload_mass)))
