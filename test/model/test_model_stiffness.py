# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Stiffness model (eqs. 14-36) against finite differences of an independent wrench."""

import math

import numpy as np
import pytest

from cdpc_ros.model import GRAVITY
from cdpc_ros.model import statics, stiffness


def _wrench_on_platform(crane, r, tensions_at, ml):
    """Total wrench [f_x, f_y, m_P, m_D] on the platform at r = (p_x, p_y, theta, phi).

    Written from the free-body diagram; tensions_at(l_eff) gives the cable tensions.
    """
    px, py, th, phi = r
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    p = np.array([px, py])
    pts = [p + rot @ b for b in crane.b]
    lengths = np.array([np.linalg.norm(crane.a[i] - pts[i]) for i in range(3)])
    l_eff = lengths + np.array([crane.r_p * phi, -crane.r_p * phi, 0.0])
    t = tensions_at(l_eff)
    w = np.zeros(4)
    for i in range(3):
        f = t[i] * (crane.a[i] - pts[i]) / lengths[i]
        d = pts[i] - p
        w[:2] += f
        w[2] += d[0] * f[1] - d[1] * f[0]
    w[3] = crane.r_p * (t[1] - t[0])
    return w, l_eff, t


@pytest.mark.parametrize('p, ml', [((0.0, 2.0), 0.0), ((-0.5, 2.5), 5.0), ((0.6, 1.2), 10.0)])
def test_k_matches_finite_difference(crane, p, ml):
    eq = statics.stable_equilibrium(crane, p, ml)
    r0 = np.array([p[0], p[1], eq.theta, 0.3])
    _, l0, _ = _wrench_on_platform(crane, r0, lambda lengths: eq.tensions, ml)

    def cable_wrench(r):  # linear springs about the equilibrium (eq. 17)
        def springs(lengths):
            return eq.tensions + crane.k * (lengths - l0)

        return _wrench_on_platform(crane, r, springs, ml)[0]

    fd = np.zeros((4, 4))
    h = 1e-6
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        fd[:, j] = -(cable_wrench(r0 + d) - cable_wrench(r0 - d)) / (2 * h)
    k = stiffness.stiffness(crane, p, eq.theta, eq.tensions)
    np.testing.assert_allclose(k, fd, atol=1e-5 * np.max(np.abs(fd)))
    # K_a alone: the same at constant tensions
    fd_a = np.zeros((4, 4))
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        plus = _wrench_on_platform(crane, r0 + d, lambda lengths: eq.tensions, ml)[0]
        minus = _wrench_on_platform(crane, r0 - d, lambda lengths: eq.tensions, ml)[0]
        fd_a[:, j] = -(plus - minus) / (2 * h)
    np.testing.assert_allclose(stiffness.active_stiffness(crane, p, eq.theta, eq.tensions), fd_a,
                               atol=1e-6 * np.max(np.abs(fd_a)) + 1e-9)


def test_total_stiffness_is_the_symmetric_hessian(crane):
    # K_a + K_p + K_g is the Hessian of the potential energy: symmetric; a sign slip between the
    # translational and rotational blocks (eqs. 29 and 31) would break it
    eq = statics.stable_equilibrium(crane, (-0.5, 2.5), 5.0)
    kt = stiffness.total_stiffness(crane, (-0.5, 2.5), eq.theta, eq.tensions, 5.0)
    assert np.max(np.abs(kt - kt.T)) < 1e-9 * np.max(np.abs(kt))
    assert np.all(np.linalg.eigvalsh(kt) > 0) and eq.stable


def test_load_stiffness_by_hand(crane):
    # K_g[theta, theta] = -g (m (R c)_y + m_l (R h)_y); at theta = 0: -g (m c_y + m_l h_y)
    kg = stiffness.load_stiffness(crane, 0.0, 2.0)
    assert kg[2, 2] == pytest.approx(-GRAVITY * (crane.mass * -0.15 + 2.0 * -0.21))
    assert np.count_nonzero(kg) == 1


def test_passive_stiffness_drum_entry(crane):
    # K_p[phi, phi] = sum k_i w_3i^2 = (k_1 + k_2) r_p^2 (eq. 22)
    kp = stiffness.passive_stiffness(crane, (0.1, 2.0), 0.05)
    assert kp[3, 3] == pytest.approx((crane.k[0] + crane.k[1]) * crane.r_p**2)
    assert np.all(np.linalg.eigvalsh(kp) > -1e-9)
    assert np.linalg.matrix_rank(kp, tol=1e-6) == 3   # three cables, four coordinates


def test_single_pose_stiffness_matches_the_vectorised_one(crane):
    """stiffness_at (plain floats) against stiffness/positive_definite (numpy) at seeded poses."""
    rng = np.random.default_rng(3)
    unstable = 0
    for _ in range(200):
        px, py, th = rng.uniform(-0.8, 0.8), rng.uniform(0.5, 2.9), rng.uniform(-1.2, 1.2)
        t, ml = rng.uniform(-50, 300, 3), rng.uniform(0, 10)
        k, stable = stiffness.stiffness_at(crane, px, py, th, t, ml)
        np.testing.assert_allclose(k, stiffness.stiffness(crane, (px, py), th, t),
                                   rtol=1e-12, atol=1e-9)
        want = stiffness.positive_definite(stiffness.total_stiffness(crane, (px, py), th, t, ml))
        assert stable == bool(want)
        unstable += not stable
    assert 0 < unstable < 200   # both outcomes were exercised
