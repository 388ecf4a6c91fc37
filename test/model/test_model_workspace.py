# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Static workspace and required height (eqs. 37-55)."""

import math

import numpy as np
import pytest

from cdpc_ros.model import GRAVITY
from cdpc_ros.model import workspace as ws
from cdpc_ros.model.statics import stable_equilibrium, tension_margin


def _two_cable_tensions(l_b, l_p, h_b, m, x, y):
    """Tensions (t_12, t_3) of eq. 40 at theta = 0, solved as a 2x2 system."""
    b12 = np.array([x - l_p / 2, y])
    b3 = np.array([x + l_p / 2, y])
    u12 = np.array([-l_b / 2, h_b]) - b12
    u3 = np.array([l_b / 2, h_b]) - b3
    u12, u3 = u12 / np.linalg.norm(u12), u3 / np.linalg.norm(u3)
    return np.linalg.solve(np.column_stack([u12, u3]), [0.0, m * GRAVITY])


@pytest.mark.parametrize('m', [5.0, 15.0, 30.0])
def test_numeric_boundary_of_the_two_cable_model_matches_eq45(m):
    """Highest y where t_12 <= 2 t_max and t_3 <= t_max, by bisection, against min(y_12, y_3)."""
    t_max, l_b, l_p, h_b = 220.0, 0.5, 0.1, 2.0
    d = 0.5 * (l_b - l_p)
    for x in np.linspace(-0.95 * d, 0.95 * d, 15):
        def ok(y):
            t12, t3 = _two_cable_tensions(l_b, l_p, h_b, m, x, y)
            return t12 <= 2 * t_max and t3 <= t_max

        y12, y3 = ws.upper_boundaries(t_max, l_b, l_p, h_b, m, x)
        lo, hi = h_b - 50.0, h_b - 1e-9
        if np.isnan(y12) or np.isnan(y3):
            # outside a validity domain (eqs. 48-51): no height holds the load at this x
            assert not any(ok(y) for y in np.linspace(lo, hi, 200))
            continue
        assert ok(lo) and not ok(hi)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        assert abs(lo - min(y12, y3)) < 1e-3


def test_validity_domains_are_where_zeta_is_real():
    t_max, l_b, l_p, m = 220.0, 0.5, 0.1, 60.0
    (lb12, ub12), (lb3, ub3) = ws.validity_domains(t_max, l_b, l_p, m)
    for lo, hi, idx in ((lb12, ub12, 0), (lb3, ub3, 1)):
        z_in = ws.zeta(t_max, l_b, l_p, m, [lo + 1e-9, hi - 1e-9])[idx]
        z_out = ws.zeta(t_max, l_b, l_p, m, [lo - 1e-6, hi + 1e-6])[idx]
        assert np.all(np.isfinite(z_in)) and np.all(np.isnan(z_out))


def test_minima_satisfy_eq52(paper_crane):
    f = ws.two_cable_frame(paper_crane)
    (x12, y12), (x3, y3) = ws.boundary_minima(220.0, f.l_b, f.l_p, f.h_b, 20.0)
    for x, y, idx in ((x12, y12, 0), (x3, y3, 1)):
        h = 1e-6
        yp = ws.upper_boundaries(220.0, f.l_b, f.l_p, f.h_b, 20.0, x + h)[idx]
        ym = ws.upper_boundaries(220.0, f.l_b, f.l_p, f.h_b, 20.0, x - h)[idx]
        assert abs((yp - ym) / (2 * h)) < 1e-6          # dy/dx = 0
        xs = np.linspace(-0.2, 0.2, 2001)
        curve = ws.upper_boundaries(220.0, f.l_b, f.l_p, f.h_b, 20.0, xs)[idx]
        assert y <= np.nanmin(curve) + 1e-12


def test_required_height_grows_with_mass(paper_crane):
    h = [ws.required_height(paper_crane, m, 0.5) for m in (5.0, 10.0, 20.0)]
    assert h[0].ceiling_distance < h[1].ceiling_distance < h[2].ceiling_distance
    for r in h:
        assert r.building_height == pytest.approx(r.ceiling_distance + 0.5)   # eq. 53
    with pytest.raises(ValueError, match='does not span the frame'):
        ws.required_height(paper_crane, 60.0, 0.5)


def test_closed_form_h_c_by_hand(paper_crane):
    # symmetric middle x = 0 of C_3 for a light load: H = 2 mg (d^2) zeta_3(0), check eq. 45
    m, d = 5.0, 0.2
    z3 = 1 / math.sqrt(4 * 220.0**2 * 0.4**2 - (m * GRAVITY)**2 * 0.4**2)
    y3 = ws.upper_boundaries(220.0, 0.5, 0.1, 2.0, m, 0.0)[1]
    assert y3 == pytest.approx(2.0 - 2 * m * GRAVITY * d * d * z3)


def test_grid_matches_the_pointwise_solver(crane):
    x = np.linspace(-0.9, 0.9, 40)
    y = np.linspace(0.4, 2.95, 40)
    feasible, theta, _ = ws.workspace_grid(crane, 5.0, x, y)
    assert 0.2 < feasible.mean() < 0.95
    rng = np.random.default_rng(1)
    for _ in range(80):
        i, j = rng.integers(40), rng.integers(40)
        try:
            eq = stable_equilibrium(crane, (x[j], y[i]), 5.0)
            ok = tension_margin(crane, eq.tensions)[1]
            assert eq.theta == pytest.approx(theta[i, j], abs=1e-9)
        except ValueError:
            ok = False
        assert ok == feasible[i, j]


def test_boundary_curves_in_base_frame(crane):
    x, y12, y3 = ws.boundary_curves(crane, 13.0)
    # the ends of the frame: B_12 under A_12 and B_3 under A_3, cable vertical
    assert x[0] == pytest.approx(crane.a[0:2, 0].mean() - crane.b[0:2, 0].mean())
    assert x[-1] == pytest.approx(crane.a[2, 0] - crane.b[2, 0])
    assert np.all(y12[1:-1] < crane.a[0, 1]) and np.all(y3[1:-1] < crane.a[0, 1])
