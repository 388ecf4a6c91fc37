# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Geometrico-static model of the CDPC: wrench matrix and external wrench (eqs. 4-13).

The wrench is ordered ``[f_x, f_y, m_P, m_D]``: force on the platform (N), moment about P (N m,
counter-clockwise), moment on the loop drum D_p (N m). The external wrench holds the platform
weight at its centre of mass C, the payload weight at the hoist point H (eq. 71) and, on the drum,
the hoisting torque ``m_fr = -m_l g r_h / ratio`` that the loop balances with ``r_p delta_t`` (eq.
8).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .geometry import cable_vectors, rotation
from .params import GRAVITY
from .params import CraneParams


def wrench_matrix(crane: CraneParams, p: ArrayLike, theta: ArrayLike) -> np.ndarray:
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


def hoisting_delta_t(crane: CraneParams, payload_mass: float, loaded: bool = True) -> float:
    """Loop tension difference t2 - t1 (N) that holds the payload, from eq. 8.

    ``r_p delta_t + m_fr = 0`` with ``m_fr = -m_l g r_h / ratio``; zero when not ``loaded``
    (delta_t = 0: the natural case of section 5, the hoist held by its brake).
    """
    return crane.loop_delta_t_per_kg * payload_mass if loaded else 0.0


def external_wrench(crane: CraneParams, theta: ArrayLike, payload_mass: float,
                    loaded: bool = True) -> np.ndarray:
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
