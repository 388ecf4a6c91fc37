# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Loop closure, cable-loop strands, hoist and winches (eqs. 1-3, 69-73 of the paper).

Conventions (docs/model.md): base frame x horizontal, y up; theta counter-clockwise about z_b;
the drum angle phi of D_p is counter-clockwise and positive phi hoists the payload up.
A cable vector points from B_i to A_i (eq. 1), so tensions pull the platform towards A_i.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .params import check_finite
from .params import CraneParams

#: The skew matrix E of eq. 42: ``E @ v`` turns v by +90 degrees.
E = np.array([[0.0, -1.0], [1.0, 0.0]])


def rotation(theta: ArrayLike) -> np.ndarray:
    """Rotation matrix bR_p of eq. 2.

    Parameters
    ----------
    theta : float or ndarray, shape (...)
        Platform inclination (rad).

    Returns
    -------
    ndarray, shape (..., 2, 2)
    """
    if np.ndim(theta) == 0:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s], [s, c]])
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def check_pose(crane: CraneParams, p: ArrayLike, theta: float = 0.0) -> tuple[float, float, float]:
    """Validate a platform pose: finite, every anchor below its exit point, inside the frame.

    Raises
    ------
    ValueError
        Saying which coordinate is not finite, or which cable would leave the frame.
    """
    px = check_finite('platform x', p[0])
    py = check_finite('platform y', p[1])
    th = check_finite('platform inclination', theta)
    if not -math.pi / 2 < th < math.pi / 2:
        raise ValueError(f'platform inclination {th} rad is outside (-pi/2, pi/2)')
    sc = crane.scalars
    lo, hi = sc['frame_x']
    cs, sn = math.cos(th), math.sin(th)
    for i, ((bx, by), (_, ay)) in enumerate(zip(sc['b'], sc['a'])):
        wx = px + cs * bx - sn * by
        wy = py + sn * bx + cs * by
        if wx < lo - 1e-9 or wx > hi + 1e-9:
            raise ValueError(
                f'platform point ({px:.4g}, {py:.4g}) is outside the frame: anchor B_{i + 1} at '
                f'x = {wx:.4g} m is not between the exit points ({lo:.4g} .. {hi:.4g} m)')
        if wy >= ay - 1e-6:
            raise ValueError(
                f'platform point ({px:.4g}, {py:.4g}) is outside the frame: anchor B_{i + 1} at '
                f'y = {wy:.4g} m is not below its exit point A_{i + 1} (y = {ay:.4g} m)')
    return px, py, th


def cable_vectors(crane: CraneParams, p: ArrayLike,
                  theta: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cable vectors, lengths and unit vectors of eqs. 1 and 3.

    Parameters
    ----------
    crane : CraneParams
    p : array_like, shape (..., 2)
        Platform reference point P in the base frame (m).
    theta : float or ndarray, shape (...)
        Inclination (rad).

    Returns
    -------
    l_vec : ndarray, shape (..., 3, 2)
        ``l_i = a_i - p - R b_i`` (m), from B_i to A_i.
    length : ndarray, shape (..., 3)
        Geometric lengths |A_i B_i| (m).
    u : ndarray, shape (..., 3, 2)
        Unit vectors u_i = l_i / l_i.
    rb : ndarray, shape (..., 3, 2)
        Anchor points relative to P in the base frame, R b_i (m).
    """
    p = np.asarray(p, dtype=float)
    rb = np.einsum('...jk,ik->...ij', rotation(theta), crane.b)
    l_vec = crane.a - p[..., None, :] - rb
    length = np.linalg.norm(l_vec, axis=-1)
    return l_vec, length, l_vec / length[..., None], rb


def drum_angle_from_hoist_length(crane: CraneParams, hoist_length: ArrayLike) -> np.ndarray:
    """Drum angle phi of D_p (rad) that gives the hoist length h_l (m).

    The hoist drum turns phi / gear_ratio; positive phi winds the hoist cable up:
    ``h_l = hoist_zero_length - r_h phi / gear_ratio``.
    """
    return crane.gear_ratio * (crane.hoist_zero_length - np.asarray(hoist_length)) / crane.r_h


def hoist_length_from_drum_angle(crane: CraneParams, phi: ArrayLike) -> np.ndarray:
    """Hoist length h_l (m) for a drum angle phi (rad); inverse of drum_angle_from_hoist_length."""
    return crane.hoist_zero_length - crane.r_h * np.asarray(phi) / crane.gear_ratio


def effective_lengths(crane: CraneParams, length: ArrayLike, phi: ArrayLike) -> np.ndarray:
    """Cable lengths as the winches see them, with the loop drum's rotation.

    Turning D_p by phi pays strand 1 out and takes strand 2 in, so
    ``L = [l_1 + r_p phi, l_2 - r_p phi, l_3]``; this is the length vector whose gradient gives
    ``W^T = -dL/dr`` (eq. 20) with the drum row [-r_p, r_p, 0] of eq. 11.

    Parameters
    ----------
    length : ndarray, shape (..., 3)
        Geometric lengths (m).
    phi : float or ndarray, shape (...)
        Drum angle (rad).
    """
    length = np.asarray(length, dtype=float)
    phi = np.asarray(phi, dtype=float)
    delta = np.stack([crane.r_p * phi, -crane.r_p * phi, np.zeros_like(phi)], -1)
    return length + delta


def to_frame(pose: ArrayLike, xy: ArrayLike) -> np.ndarray:
    """Base-frame points seen from a planar frame at ``pose``: R(a)^T (X - t), R of eq. 2.

    Parameters
    ----------
    pose : array_like, shape (3,)
        The frame in the base frame: origin t = (x, y) (m) and angle a about z (rad).
    xy : array_like, shape (..., 2)
        Points in the base frame (m).

    Returns
    -------
    ndarray, shape (..., 2)
        The points in that frame (m).
    """
    x, y, a = (float(v) for v in pose)
    return np.einsum('kj,...k->...j', rotation(a), np.asarray(xy, dtype=float) - (x, y))


def from_frame(pose: ArrayLike, xy: ArrayLike) -> np.ndarray:
    """Points of a planar frame at ``pose`` in the base frame: R(a) X + t (inverse of to_frame)."""
    x, y, a = (float(v) for v in pose)
    return np.einsum('jk,...k->...j', rotation(a), np.asarray(xy, dtype=float)) + (x, y)


def motor_angles(crane: CraneParams, unstretched: ArrayLike) -> np.ndarray:
    """Winch angles (rad) that pay out the unstretched effective lengths (m): q = L0 / r_w.

    Zero winch angle is zero cable paid out; drive offsets and signs live in the drive config.
    """
    return np.asarray(unstretched, dtype=float) / crane.winch_radius


def unstretched_lengths(crane: CraneParams, q: ArrayLike) -> np.ndarray:
    """Unstretched lengths (m) paid out by winch angles q (rad): inverse of motor_angles."""
    return np.asarray(q, dtype=float) * crane.winch_radius


def hoist_point(crane: CraneParams, p: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """Hoist point H in the base frame, eqs. 70 and 73: ``h = p + R(theta) ph`` (m)."""
    p = np.asarray(p, dtype=float)
    return p + np.einsum('...jk,k->...j', rotation(theta), crane.h)


def end_effector(crane: CraneParams, p: ArrayLike, theta: ArrayLike,
                 hoist_length: ArrayLike) -> np.ndarray:
    """End-effector (payload) point E, eqs. 69 and 72: ``e = h + [0, -h_l]`` (m)."""
    e = hoist_point(crane, p, theta)
    return e - np.stack([np.zeros_like(np.asarray(hoist_length, float)),
                         np.asarray(hoist_length, float)], -1)
