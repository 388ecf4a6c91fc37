# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Compensated inverse kinematics (the forward model is :mod:`.forward`).

Inverse (what the kinematics node runs each cycle): for a payload target E*, a payload mass and a
platform height P_y, find P_x and theta such that the loaded equilibrium (eq. 10) puts the payload
point (eq. 72) on E*, then the hoist length, the drum angle, the cable lengths and the winch
angles.
``E = P + R(theta) h - [0, h_l]`` fixes ``P_x = E*_x - (R(theta) h)_x`` and
``h_l = P_y + (R(theta) h)_y - E*_y``, which leaves one equation in theta: the equilibrium
consistency (statics) for mode 'exact', eq. 56 for mode 'icr', and theta = 0 for mode 'none'.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike

from . import geometry as geo
from .inclination import icr_moment
from .params import check_finite, check_mass
from .consistency import _consistency, _Kernel, _tensions, SCAN_SAMPLES
from .roots import find_roots, secant
from .statics import stable_equilibrium
from .stiffness import stiffness_at
from .params import CraneParams

MODES = ('exact', 'icr', 'none')


@dataclass(frozen=True)
class IKSolution:
    """Result of inverse_kinematics; lengths in m, angles in rad, tensions in N."""

    p: np.ndarray
    theta: float
    hoist_length: float
    drum_angle: float
    lengths: np.ndarray
    tensions: np.ndarray
    unstretched: np.ndarray
    motor_angles: np.ndarray


def inverse_kinematics(crane: CraneParams, target: ArrayLike, payload_mass: float,
                       platform_height: float, mode: str = 'exact',
                       theta_guess: float | None = None, elastic: bool = True,
                       hoist_length: float | None = None) -> IKSolution:
    """Compensated inverse kinematics.

    Parameters
    ----------
    crane : CraneParams
    target : array_like, shape (2,)
        Payload point E* in the base frame (m).
    payload_mass : float
        Payload mass (kg).
    platform_height : float
        P_y (m).
    mode : {'exact', 'icr', 'none'}
        Inclination model used for the compensation.
    theta_guess : float, optional
        Start of the search (the previous cycle's theta). A root more than WARM_STEP from it is
        kept only if it is taut and stable; a start that reaches no root, or another
        equilibrium, falls back on the cold search. Without it (cold): from the stable
        equilibrium at theta = 0's platform point, else every root of the theta scan that is
        taut, stable and in the frame, the smallest |theta| (see ``_cold_theta``).
    elastic : bool
        Subtract the cable stretch t_i / k_i from the commanded lengths.
    hoist_length : float, optional
        Prescribe h_l instead of E*_y (target[1] is then ignored): the task space of the
        trajectories, (E_x, P_y, h_l).

    Returns
    -------
    IKSolution

    Raises
    ------
    ValueError
        For bad numbers, a target that is not a point, an unknown mode, a payload above the
        hoist point, a pose outside the frame, or no taut stable equilibrium at the target.
    """
    point = _target_point(target)
    ex = check_finite('target x', point[0])
    if hoist_length is None:
        ey = check_finite('target y', point[1])
    else:
        hl = check_finite('hoist length', hoist_length)
        if hl < 0:
            raise ValueError(f'hoist length must be >= 0 m, got {hl}')
    py = check_finite('platform height', platform_height)
    ml = check_mass('payload mass', payload_mass)
    if mode not in MODES:
        raise ValueError(f'unknown compensation mode {mode!r}: use one of {MODES}')
    hx, hy = float(crane.h[0]), float(crane.h[1])

    def p_x(th):
        return ex - (math.cos(th) * hx - math.sin(th) * hy)

    if mode == 'none':
        th = 0.0
    else:
        if mode == 'exact':
            k = _Kernel(crane, ml, True)

            def f(th):
                return _consistency(k, p_x(th), py, th)
        else:
            def f(th):
                return float(icr_moment(crane, (p_x(th), py), th, ml))
        th = None
        if theta_guess is not None:
            th0 = check_finite('theta guess', theta_guess)
            th = _local_root(f, th0)
            # a root far from the guess may be another equilibrium: kept only if it is the
            # crane's (taut, stable); a warm start of the control loop moves microradians
            if th is not None and abs(th - th0) > WARM_STEP and \
                    not _acceptable(crane, p_x(th), py, th, ml, mode):
                th = None
        if th is None:
            th = _cold_theta(crane, f, p_x, py, ml, mode)
    px = p_x(th)
    geo.check_pose(crane, (px, py), th)
    if hoist_length is None:
        hl = py + (math.sin(th) * hx + math.cos(th) * hy) - ey
    if hl < 0:
        raise ValueError(f'target y = {ey:.4g} m is above the hoist point at platform height '
                         f'{py:.4g} m (hoist length {hl:.4g} m < 0)')
    k = _Kernel(crane, ml, True)
    t = _tensions(k, px, py, th)
    cs, sn = math.cos(th), math.sin(th)
    lengths = [math.hypot(ax - px - (cs * bx - sn * by), ay - py - (sn * bx + cs * by))
               for (ax, ay), (bx, by) in zip(k.a, k.b)]
    phi = float(geo.drum_angle_from_hoist_length(crane, hl))
    s = [lengths[0] + crane.r_p * phi, lengths[1] - crane.r_p * phi, lengths[2]]  # eq. 20
    if elastic:
        s = [s[i] - t[i] / crane.k[i] for i in range(3)]
    unstretched = np.array(s)
    return IKSolution(np.array([px, py]), th, hl, phi, np.array(lengths), np.array(t),
                      unstretched, unstretched / crane.winch_radius)


#: Largest change of theta (rad) a warm start may make without the root being checked as the
#: crane's equilibrium (taut, stable).
WARM_STEP = 0.02


def _target_point(target):
    """Return the payload target as two floats, or raise a ValueError naming its shape."""
    try:
        point = np.asarray(target, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'target must be a point (x, y) in m, got {target!r}') from None
    if point.shape != (2,):
        raise ValueError(f'target must be a point (x, y) in m, got shape {point.shape}: '
                         f'{target!r}')
    return point


def _local_root(f, th0):
    """Return the root of f the secant method reaches from th0, or None.

    Only a root: a sign change of f within 1e-9 rad (or f exactly 0). The secant is kept inside
    (-pi/2, pi/2); from a start far off it can stall at that bound, where f has no root.
    """
    try:
        th = secant(f, th0, th0 + 1e-6)
    except ValueError:
        return None
    if not -math.pi / 2 < th < math.pi / 2:
        return None
    f0 = f(th)
    if f0 == 0.0:
        return th
    lo, hi = f(th - 1e-9), f(th + 1e-9)
    return th if (lo <= 0.0 <= hi) or (hi <= 0.0 <= lo) else None


def _acceptable(crane, px, py, th, ml, mode):
    """Whether theta at P = (px, py) is a pose of the crane.

    In the frame, taut, and (exact mode) a stable equilibrium.
    """
    try:
        geo.check_pose(crane, (px, py), th)
    except ValueError:
        return False
    t = _tensions(_Kernel(crane, ml, True), px, py, th)
    if not all(ti > 0 for ti in t):
        return False
    return mode != 'exact' or bool(stiffness_at(crane, px, py, th, t, ml)[1])


def _cold_theta(crane, f, p_x, py, ml, mode):
    """Theta of the crane's equilibrium at the target, without a start.

    First the root the secant reaches from the stable equilibrium at theta = 0's platform point
    (one solve where that equilibrium exists and leads to the target's); where that fails or
    gives no pose of the crane, every root of f on the scan grid of stable_equilibrium
    (SCAN_SAMPLES over (-pi/2, pi/2), refined by find_roots) that is taut and stable, the
    smallest |theta| of them.

    Raises
    ------
    ValueError
        If no theta puts the payload on the target with the crane taut and stable.
    """
    outside = None
    try:
        geo.check_pose(crane, (p_x(0.0), py))
    except ValueError as err:
        outside = err          # the answer unless an inclined pose is in the frame
    try:
        start = None if outside else stable_equilibrium(crane, (p_x(0.0), py), ml).theta
    except ValueError:
        start = None
    if start is not None:
        th = _local_root(f, start)
        if th is not None and _acceptable(crane, p_x(th), py, th, ml, mode):
            return th
    grid = np.linspace(-math.pi / 2 + 1e-9, math.pi / 2 - 1e-9, SCAN_SAMPLES)
    values = np.array([f(g) for g in grid])
    roots = sorted(find_roots(f, grid, values), key=abs)
    for th in roots:
        if _acceptable(crane, p_x(th), py, th, ml, mode):
            return float(th)
    if outside is not None:
        raise outside
    raise ValueError('no stable equilibrium with taut cables puts the payload on the target at '
                     f'this platform height ({len(roots)} inclinations balance it, none with '
                     'the crane taut, stable and in the frame)')
