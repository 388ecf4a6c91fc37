# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Parasitic inclination: the ICR polynomial (eqs. 56-68) against sympy, eq. 56, exact model."""

import math
import os
import sys

from conftest import ROOT
import numpy as np
import pytest
from scipy.optimize import brentq

from cdpc_ros.model import GRAVITY
from cdpc_ros.model import inclination as inc
from cdpc_ros.model.geometry import rotation
from cdpc_ros.model.statics import equilibria, select_equilibrium
from cdpc_ros.model.wrench import hoisting_delta_t

sys.path.insert(0, os.path.join(ROOT, 'scripts'))


@pytest.fixture(scope='module')
def sympy_coefficients():
    from derive_icr_polynomial import coefficient_function

    return coefficient_function()


@pytest.mark.parametrize('p, ml, loaded', [((0.3, 2.1), 4.0, True), ((-0.6, 1.2), 9.0, False),
                                           ((0.7, 2.8), 0.0, True)])
def test_polynomial_matches_symbolic_derivation(crane, sympy_coefficients, p, ml, loaded):
    a12 = 0.5 * (crane.a[0] + crane.a[1])
    b12 = 0.5 * (crane.b[0] + crane.b[1])
    ref = sympy_coefficients(a12[0], a12[1], crane.a[2, 0], crane.a[2, 1], b12[0], b12[1],
                             crane.b[2, 0], crane.b[2, 1], p[0], p[1], crane.c[0], crane.c[1],
                             crane.h[0], crane.h[1], crane.mass, ml, GRAVITY, crane.r_p,
                             hoisting_delta_t(crane, ml, loaded))
    np.testing.assert_allclose(inc.icr_polynomial(crane, p, ml, loaded), ref, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize('p', [(0.0, 2.0), (-0.5, 2.5), (0.5, 1.5), (0.7, 0.7)])
def test_roots_solve_eq56_directly(crane, p):
    roots = inc.icr_roots(crane, p, 6.0)
    assert roots
    for th in roots:
        assert abs(inc.icr_moment(crane, p, th, 6.0)) < 1e-10
    # and no root of eq. 56 is missed: scan it at 1e-4 rad
    grid = np.arange(-math.pi / 2 + 1e-6, math.pi / 2, 1e-4)
    vals = inc.icr_moment(crane, p, grid, 6.0)
    changes = grid[:-1][(np.sign(vals[:-1]) != np.sign(vals[1:]))
                        & (np.abs(vals[:-1]) < 1e3) & (np.abs(vals[1:]) < 1e3)]
    for r in changes:
        assert min(abs(np.array(roots) - r)) < 2e-4


def test_icr_is_the_intersection_of_the_cable_lines(crane):
    p, th = np.array([0.2, 1.8]), 0.1
    i = inc.icr_point(crane, p, th)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    a12 = 0.5 * (crane.a[0] + crane.a[1])
    b12 = p + rot @ (0.5 * (crane.b[0] + crane.b[1]))
    b3 = p + rot @ crane.b[2]
    for a, b in ((a12, b12), (crane.a[2], b3)):
        d1, d2 = b - a, i - a
        assert abs(d1[0] * d2[1] - d1[1] * d2[0]) < 1e-12   # I on the line A B


def _parallel_strands(crane, p, ml, loaded):
    """The crane with A_2 moved so that A_1B_1 || A_2B_2 at its own equilibrium at p.

    A_2 = A_1 + R(theta)(b_2 - b_1) makes A_1 B_1 B_2 A_2 a parallelogram; theta is iterated to the
    fixed point.
    """
    c = crane
    for _ in range(30):
        th = select_equilibrium(equilibria(c, p, ml, loaded)).theta
        a = c.a.copy()
        a[1] = a[0] + rotation(th) @ (c.b[1] - c.b[0])
        c = c.replace(geometry__exit_points=a.ravel().tolist())
    return c, th


@pytest.mark.parametrize('p', [(-0.3, 1.0), (0.4, 2.2)])
def test_icr_agrees_with_exact_where_strands_are_parallel(crane, p):
    """Natural case (delta_t = 0): with A_1B_1 || A_2B_2 the loop is one cable through B_12."""
    c, th = _parallel_strands(crane, p, 10.0, loaded=False)
    icr = inc.inclination(c, p, 10.0, 0.5, 'icr').theta_natural
    assert abs(icr - th) < 1e-9
    # on the default crane (A_1 A_2 level) the strands are not parallel and the methods differ
    gap = abs(inc.inclination(crane, p, 10.0, 0.5, 'icr').theta_natural
              - inc.inclination(crane, p, 10.0, 0.5, 'exact').theta_natural)
    assert gap > 1e-6


def test_loaded_gap_with_parallel_strands_is_the_cosine_of_the_couple(crane):
    """Loaded case with parallel strands: the fixed anchors B_1, B_2 of eq. 11 give the couple
    delta_t (d x u), d = R(b_2 - b_1)/2, which is r_p delta_t (eq. 57) only for strands normal to
    B_1B_2. Solving eq. 56 with that couple reproduces the exact theta_m.
    """
    p, ml = (-0.3, 1.0), 10.0
    c, exact = _parallel_strands(crane, p, ml, loaded=True)
    icr = inc.inclination(c, p, ml, 0.5, 'icr').theta_loaded
    assert abs(exact - icr) > 1e-4        # the plain ICR misses the cosine
    dt = hoisting_delta_t(c, ml)
    a12 = 0.5 * (c.a[0] + c.a[1])

    def eq56_couple(th):
        rot = rotation(th)
        b12 = np.asarray(p) + rot @ (0.5 * (c.b[0] + c.b[1]))
        u = (a12 - b12) / np.linalg.norm(a12 - b12)
        d = rot @ (0.5 * (c.b[1] - c.b[0]))
        return inc.icr_moment(c, p, th, ml) - c.r_p * dt + dt * (d[0] * u[1] - d[1] * u[0])

    reduced = brentq(eq56_couple, icr - 0.05, icr + 0.05, xtol=1e-15)
    assert abs(reduced - exact) < 1e-9


def test_end_effector_by_hand(crane):
    # eqs. 69-73: e = p + R(theta) h - [0, h_l]
    res = inc.inclination(crane, (0.1, 2.0), 5.0, 1.2, 'exact')
    for th, e in ((res.theta_natural, res.end_effector_natural),
                  (res.theta_loaded, res.end_effector_loaded)):
        hx = 0.1 + math.cos(th) * 0.03 - math.sin(th) * -0.21
        hy = 2.0 + math.sin(th) * 0.03 + math.cos(th) * -0.21
        np.testing.assert_allclose(e, [hx, hy - 1.2], atol=1e-15)
    assert res.positioning_error == pytest.approx(
        np.linalg.norm(res.end_effector_loaded - res.end_effector_natural))
    assert res.theta_parasitic == pytest.approx(res.theta_loaded - res.theta_natural)


def test_default_crane_gap_elsewhere(crane):
    """How far apart the two methods are on the default crane (reported in docs/model.md)."""
    e = inc.inclination(crane, (-0.3, 1.0), 10.0, 0.5, 'exact')
    i = inc.inclination(crane, (-0.3, 1.0), 10.0, 0.5, 'icr')
    assert 1e-5 < abs(e.theta_natural - i.theta_natural) < 1e-3
    assert 1e-4 < abs(e.theta_loaded - i.theta_loaded) < 1e-2
    # both see the same sign and size of parasitic inclination
    assert e.theta_parasitic * i.theta_parasitic > 0
    assert 0.5 < e.theta_parasitic / i.theta_parasitic < 1.5


@pytest.mark.parametrize('kwargs, words', [
    (dict(method='magic'), 'unknown inclination method'),
    (dict(hoist_length=-1.0), 'hoist length must be >= 0'),
    (dict(payload_mass=math.nan), 'payload mass must be finite'),
])
def test_bad_requests(crane, kwargs, words):
    args = dict(p=(0.0, 2.0), payload_mass=2.0, hoist_length=0.5, method='icr')
    args.update(kwargs)
    with pytest.raises(ValueError, match=words):
        inc.inclination(crane, **args)
