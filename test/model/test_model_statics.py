# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Geometrico-static model (eqs. 1-13): hand-evaluated values and equilibrium residuals."""

import collections
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from cdpc_ros.model import GRAVITY
from cdpc_ros.model import geometry as geo
from cdpc_ros.model import certified, consistency, statics, wrench
from cdpc_ros.model import roots as rootfind


def test_cable_vectors_by_hand(crane):
    # theta = 0, P = (0, 2): l_1 = A_1 - P - b_1 = (-1.025 + 0.225, 3 - 2) = (-0.8, 1)
    l_vec, length, u, _ = geo.cable_vectors(crane, (0.0, 2.0), 0.0)
    np.testing.assert_allclose(l_vec[0], [-0.8, 1.0])
    assert length[0] == pytest.approx(math.hypot(0.8, 1.0))
    # theta = pi/2 turns b_3 = (0.2, 0) into (0, 0.2): l_3 = (1 - 0, 3 - 2 - 0.2)
    l_vec, _, _, rb = geo.cable_vectors(crane, (0.0, 2.0), math.pi / 2)
    np.testing.assert_allclose(rb[2], [0.0, 0.2], atol=1e-15)
    np.testing.assert_allclose(l_vec[2], [1.0, 0.8], atol=1e-15)


def test_wrench_matrix_by_hand(crane):
    w = wrench.wrench_matrix(crane, (0.0, 2.0), 0.0)
    n1 = math.hypot(0.8, 1.0)
    np.testing.assert_allclose(w[:2, 0], [-0.8 / n1, 1.0 / n1])
    # moment of u_1 at b_1 = (-0.225, 0) about P: b_x u_y - b_y u_x
    assert w[2, 0] == pytest.approx(-0.225 / n1)
    np.testing.assert_allclose(w[3], [-crane.r_p, crane.r_p, 0.0])


def test_symmetric_pose_by_hand(crane):
    # P = (0, 2) without payload is mirror-symmetric (B_12 = -0.2, B_3 = 0.2, C on the axis):
    # theta = 0, t1 = t2 and t1 + t2 = t3 = m g / (2 u_3y)
    eq = statics.stable_equilibrium(crane, (0.0, 2.0), 0.0)
    assert eq.theta == pytest.approx(0.0, abs=1e-12)
    t3 = crane.mass * GRAVITY / (2 * (1.0 / math.hypot(0.8, 1.0)))
    np.testing.assert_allclose(eq.tensions, [t3 / 2, t3 / 2, t3], rtol=1e-12)


def test_hoisting_torque_sets_delta_t(crane):
    # eq. 8: r_p delta_t = m_l g r_h / ratio
    eq = statics.stable_equilibrium(crane, (0.2, 2.0), 7.0)
    assert eq.delta_t == pytest.approx(7.0 * GRAVITY * crane.r_h / crane.gear_ratio / crane.r_p)
    nat = statics.stable_equilibrium(crane, (0.2, 2.0), 7.0, loaded=False)
    assert nat.delta_t == pytest.approx(0.0, abs=1e-12)


def _independent_residual(crane, p, theta, t, ml, loaded=True):
    """Force and moment sums written from the free-body diagram, not from W."""
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    force = np.zeros(2)
    moment = 0.0
    for i in range(3):
        b = np.asarray(p) + rot @ crane.b[i]
        d = crane.a[i] - b
        f = t[i] * d / np.linalg.norm(d)
        r = b - np.asarray(p)
        force += f
        moment += r[0] * f[1] - r[1] * f[0]
    for mass, point in ((crane.mass, crane.c), (ml, crane.h)):
        r = rot @ point
        force += [0.0, -mass * GRAVITY]
        moment += r[0] * (-mass * GRAVITY)
    hoisting = ml * GRAVITY * crane.r_h / crane.gear_ratio if loaded else 0.0
    drum = crane.r_p * (t[1] - t[0]) - hoisting
    return np.array([force[0], force[1], moment, drum])


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-0.75, 0.75), y=st.floats(0.8, 2.8), ml=st.floats(0.0, 10.0),
       loaded=st.booleans())
def test_every_equilibrium_has_zero_residual(crane, x, y, ml, loaded):
    for eq in statics.equilibria(crane, (x, y), ml, loaded):
        res = _independent_residual(crane, (x, y), eq.theta, eq.tensions, ml, loaded)
        assert np.max(np.abs(res)) <= 1e-9
        assert eq.residual <= 1e-9


@pytest.mark.parametrize('seed', range(6))
def test_no_root_missed_by_a_fine_scan(crane, seed):
    rng = np.random.default_rng(seed)
    x, y, ml = rng.uniform(-0.75, 0.75), rng.uniform(0.5, 2.9), rng.uniform(0, 10)
    k = consistency._Kernel(crane, ml, True)
    grid = np.arange(-math.pi / 2 + 1e-9, math.pi / 2, 1e-4)
    g = consistency._consistency(k, x, y, grid, np)
    scan_roots = grid[:-1][np.sign(g[:-1]) != np.sign(g[1:])]
    found = [e.theta for e in statics.equilibria(crane, (x, y), ml)]
    assert len(found) >= len(scan_roots)
    for r in scan_roots:
        assert min(abs(np.array(found) - r)) < 2e-4


def test_tension_margin(crane):
    margin, ok = statics.tension_margin(crane, [10.0, 215.0, 100.0])
    assert margin == pytest.approx(5.0) and ok
    margin, ok = statics.tension_margin(crane, [1.0, 100.0, 100.0])
    assert margin == pytest.approx(1.0 - crane.t_min) and not ok


@pytest.mark.parametrize('p, ml, words', [
    ((math.nan, 2.0), 1.0, 'platform x must be finite'),
    ((0.0, math.inf), 1.0, 'platform y must be finite'),
    ((0.0, 2.0), -1.0, 'payload mass must be >= 0'),
    ((0.0, 3.5), 1.0, 'outside the frame'),
    ((2.0, 2.0), 1.0, 'outside the frame'),
])
def test_bad_input_raises_clear_error(crane, p, ml, words):
    with pytest.raises(ValueError, match=words):
        statics.equilibria(crane, p, ml)


@pytest.mark.parametrize('p, ml', [((0.3, 2.0), 4.0), ((-0.6, 1.2), 9.0), ((0.7, 2.7), 0.0)])
def test_local_solve_agrees_with_the_search(crane, p, ml):
    full = statics.stable_equilibrium(crane, p, ml)
    near = statics.equilibrium_near(crane, p, ml, theta_guess=0.0)
    assert near.theta == pytest.approx(full.theta, abs=1e-12)
    np.testing.assert_allclose(near.tensions, full.tensions, rtol=1e-10)
    assert near.stable and near.residual < 1e-9
    res = _independent_residual(crane, p, near.theta, near.tensions, ml)
    assert np.max(np.abs(res)) < 1e-9


def test_scan_is_the_consistency_function(crane):
    """The cable-vectorised scan samples the same function as the scalar kernel."""
    k = consistency._Kernel(crane, 6.5, True)
    grid, values = consistency._scan(crane, k, -0.3, 1.7)
    np.testing.assert_allclose(values, [consistency._consistency(k, -0.3, 1.7, t) for t in grid],
                               rtol=1e-12, atol=1e-9)
    assert grid[0] > -math.pi / 2 and grid[-1] < math.pi / 2
    assert len(grid) == consistency.SCAN_SAMPLES


def test_find_roots_sees_a_close_pair_between_samples():
    grid = np.linspace(-1.0, 1.0, 21)   # 0.1 apart: both roots lie between two samples
    f = lambda t: (t - 0.0301) * (t - 0.0302)  # noqa: E731
    np.testing.assert_allclose(rootfind.find_roots(f, grid, f(grid)), [0.0301, 0.0302],
                               atol=1e-13)


@pytest.mark.parametrize('path', ['certified', 'grid search'])
def test_lazy_selection_agrees_with_every_equilibrium(crane, path, monkeypatch):
    """stable_equilibrium visits roots outwards from 0; it must pick what the full list picks,
    by its certified Newton root and by the grid search that it falls back on."""
    if path == 'grid search':
        monkeypatch.setattr(statics, '_certified_root', lambda *args: None)
    rng = np.random.default_rng(7)
    for _ in range(300):
        p, ml = (rng.uniform(-0.8, 0.8), rng.uniform(0.3, 2.95)), rng.uniform(0, 10)
        loaded = bool(rng.integers(2))
        try:
            want = statics.select_equilibrium(statics.equilibria(crane, p, ml, loaded))
        except ValueError as err:
            with pytest.raises(ValueError) as got:
                statics.stable_equilibrium(crane, p, ml, loaded)
            assert str(got.value).split()[:2] == str(err).split()[:2]
            continue
        got = statics.stable_equilibrium(crane, p, ml, loaded)
        # both refine the same root from samples of two kernels (floats, numpy): equal to
        # the solver's tolerance, not bit for bit
        assert got.theta == pytest.approx(want.theta, abs=1e-13)
        np.testing.assert_allclose(got.tensions, want.tensions, rtol=1e-10)
        np.testing.assert_allclose(got.stiffness, want.stiffness, rtol=1e-10, atol=1e-6)


def _synthetic_samples(grid, seed):
    """Values on the scan grid with close pairs, exact zeros and sign changes at seeded places."""
    rng = np.random.default_rng(seed)
    g = np.array(grid)
    roots = rng.uniform(-1.5, 1.5, 4)
    close = rng.uniform(-1.4, 1.4)
    values = np.prod(g[:, None] - roots, 1) * ((g - close) * (g - close - 3e-3) + 1e-7)
    for j in rng.integers(0, len(g), 2):
        values[j] = 0.0
    return values


def test_outward_sampling_reveals_the_intervals_of_the_scan(crane):
    """Sampled outwards from theta = 0 (stable_equilibrium), the same root intervals appear as in
    the vectorised scan (equilibria); with a limit, every interval closer to 0 than it appears."""
    table = certified._sample_table(crane)
    grid = table[0]
    kernel = consistency._Kernel(crane, 0.0, True)   # not used: every sample is given
    kinds = collections.Counter()
    for seed in range(60):
        want = _synthetic_samples(grid, seed)
        expected = rootfind._root_intervals(np.array(grid), want)
        kinds.update(iv[3] for iv in expected)
        values = want.tolist()   # samples already taken are kept
        got = list(certified._outward_intervals(kernel, 0.0, 0.0, table, values, [math.inf]))
        assert sorted((iv[2], iv[3]) for iv in got) == sorted((iv[2], iv[3]) for iv in expected)
        lim = 0.4
        near = list(certified._outward_intervals(kernel, 0.0, 0.0, table, values, [lim]))
        inside = {(iv[2], iv[3]) for iv in expected
                  if (0.0 if iv[0] <= 0 <= iv[1] else min(abs(iv[0]), abs(iv[1]))) < lim}
        assert inside <= {(iv[2], iv[3]) for iv in near}
        assert len(near) < len(got) or not seed % 7   # and it stopped early
    assert min(kinds['pair'], kinds['zero'], kinds['sign']) >= 10, kinds   # every kind exercised


def _grid_theta():
    return np.linspace(-math.pi / 2 + consistency._EDGE, math.pi / 2 - consistency._EDGE, 20001)


def _bound_looseness(crane, seed, poses, th, values, bound):
    """Check ``bound(crane, k, x, y)`` against the steepest secant of ``values(k, x, y, th)`` at
    random poses, and that it is inf where a cable could shrink to nothing; return
    bound / steepest per pose."""
    rng = np.random.default_rng(seed)
    looseness = []
    for _ in range(poses):
        x, y, ml = rng.uniform(-0.8, 0.8), rng.uniform(0.3, 2.95), rng.uniform(0, 10)
        k = consistency._Kernel(crane, ml, bool(rng.integers(2)))
        steepest = np.max(np.abs(np.diff(values(k, x, y, th))) / np.diff(th))
        b = bound(crane, k, x, y)
        assert steepest <= b
        looseness.append(b / steepest)
    a1 = crane.a[0]
    k = consistency._Kernel(crane, 1.0, True)
    assert bound(crane, k, a1[0], a1[1] - 0.5 * np.hypot(*crane.b[0])) == math.inf
    return looseness


def test_slope_bound_holds_for_the_consistency_function(crane):
    """No secant of f on a 1.6e-4 rad grid is steeper than the bound, which is not loose by more
    than a small factor; a pose where a cable could shrink to nothing has no bound."""
    looseness = _bound_looseness(crane, 11, 200, _grid_theta(),
                                 lambda k, x, y, th: consistency._consistency(k, x, y, th, xp=np),
                                 certified._slope_bound)
    assert np.median(looseness) < 5.0, np.median(looseness)


def _polynomial_case(grid, seed):
    """A degree-4 f with 2 simple roots (one on a grid point if seed % 3 == 0) and a close pair
    within one step (seed even) or a dip that stays above zero (seed odd); its slope bound."""
    rng = np.random.default_rng(seed)
    g = np.array(grid)
    roots = list(rng.uniform(-1.5, 1.5, 2))
    if seed % 3 == 0:
        roots[0] = g[rng.integers(10, len(g) - 10)]
    c = rng.uniform(-1.4, 1.4)
    lift = 1e-7 if seed % 2 == 0 else 3e-6       # (t - c)(t - c - 3e-3) has minimum -2.25e-6

    def f(t):
        t = np.asarray(t, dtype=float)
        return np.prod(t[..., None] - np.array(roots), -1) * ((t - c) * (t - c - 3e-3) + lift)

    poly = np.polymul(np.poly(roots), np.polyadd(np.poly([c, c + 3e-3]), [lift]))
    slope = np.max(np.abs(np.polyval(np.polyder(poly), _grid_theta())))
    return (lambda t: float(f(t))), f(g), 1.05 * slope


def _sinusoid_case(grid, seed):
    """A sum of three sinusoids (a few well separated roots, a flat slope) and its slope bound."""
    rng = np.random.default_rng(seed)
    amp, freq, phase = rng.uniform(0.2, 1.0, 3), rng.uniform(0.5, 4.0, 3), rng.uniform(0, 6, 3)
    offset = rng.uniform(-0.5, 0.5)

    def f(t):
        t = np.asarray(t, dtype=float)
        return offset + np.sum(amp * np.sin(freq * t[..., None] + phase), -1)

    return (lambda t: float(f(t))), f(np.array(grid)), float(np.sum(amp * freq))


@pytest.mark.parametrize('case', [_polynomial_case, _sinusoid_case])
def test_outward_sampling_with_a_slope_bound_keeps_every_interval_with_a_root(crane, case,
                                                                              monkeypatch):
    """With a true slope bound, the search takes only some samples, each the function's, leaves
    out only intervals without a root (the scan's false close pairs) and yields every other
    interval of the scan (whose samples it took)."""
    table = certified._sample_table(crane)
    grid = table[0]
    kernel = consistency._Kernel(crane, 0.0, True)   # not used: the samples are f's
    theta_of = {row[:2]: th for row, th in zip(table[1], grid)}   # (cos, sin) -> theta
    kinds = collections.Counter()
    fraction = []
    for seed in range(60):
        f, want, lip = case(grid, seed)
        # the search's samples come from f: its kernel is replaced by f at the row's theta
        monkeypatch.setattr(certified, '_columns_row', lambda k, row, px, py: (theta_of[row[:2]],))
        monkeypatch.setattr(certified, '_det', f)
        values = [None] * len(grid)
        got = {(iv[2], iv[3]) for iv in certified._outward_intervals(
            kernel, 0.0, 0.0, table, values, [math.inf], lip)}
        monkeypatch.undo()
        taken = [j for j, v in enumerate(values) if v is not None]
        np.testing.assert_allclose([values[j] for j in taken], want[taken], rtol=1e-12,
                                   atol=1e-300)
        fraction.append(len(taken) / len(grid))
        expected = rootfind._root_intervals(np.array(grid), want)
        with_root = {(iv[2], iv[3]) for iv in expected
                     if rootfind._roots_in(f, grid, want, iv)}
        kinds.update(kind for _, kind in with_root)
        kinds['empty pair'] += sum(iv[3] == 'pair' for iv in expected) - sum(
            kind == 'pair' for _, kind in with_root)
        assert with_root <= got <= {(iv[2], iv[3]) for iv in expected}
        for i, kind in got:    # the samples that the refinement of each interval reads
            assert values[i] is not None and (kind == 'zero' or values[i + 1] is not None)
    if case is _polynomial_case:   # close pairs and zeros by construction
        assert min(kinds['pair'], kinds['zero'], kinds['sign'], kinds['empty pair']) >= 5, kinds
    else:
        assert kinds['sign'] >= 60, kinds
    assert np.median(fraction) < (0.9 if case is _polynomial_case else 0.5), np.median(fraction)


def test_outward_sampling_with_the_slope_bound_finds_the_roots_of_the_scan(crane):
    """On the crane's f, the roots refined from the bounded search's intervals are those of the
    vectorised scan (find_roots), from half the samples or fewer."""
    table = certified._sample_table(crane)
    grid = table[0]
    rng = np.random.default_rng(12)
    taken = []
    for _ in range(100):
        x, y, ml = rng.uniform(-0.8, 0.8), rng.uniform(0.3, 2.95), rng.uniform(0, 10)
        k = consistency._Kernel(crane, ml, bool(rng.integers(2)))

        def f(t):
            return consistency._consistency(k, x, y, t)

        g, v = consistency._scan(crane, k, x, y)
        want = rootfind.find_roots(f, g, v)
        values = [None] * len(grid)
        lip = certified._slope_bound(crane, k, x, y)
        got = sorted(r for iv in certified._outward_intervals(k, x, y, table, values,
                                                              [math.inf], lip)
                     for r in rootfind._roots_in(f, grid, values, iv))
        np.testing.assert_allclose(got, want, atol=1e-12)
        taken.append(sum(s is not None for s in values))
    assert np.median(taken) <= len(grid) / 2, np.median(taken)


def test_outward_samples_are_the_consistency_function(crane):
    """The written-out samples of stable_equilibrium's search equal the scalar kernel, and a
    limit stops the sampling about |limit| from theta = 0."""
    table = certified._sample_table(crane)
    grid = np.array(table[0])
    rng = np.random.default_rng(4)
    for _ in range(20):
        x, y, ml = rng.uniform(-0.7, 0.7), rng.uniform(0.6, 2.8), rng.uniform(0, 10)
        k = consistency._Kernel(crane, ml, bool(rng.integers(2)))
        values = [None] * len(grid)
        for _ in certified._outward_intervals(k, x, y, table, values, [0.3]):
            pass
        taken = np.array([v is not None for v in values])
        assert np.all(np.abs(grid[taken]) <= 0.3 + 2 * (grid[1] - grid[0]))
        assert np.all(np.abs(grid[~taken]) > 0.3)
        np.testing.assert_allclose(
            [values[j] for j in taken.nonzero()[0]],
            [consistency._consistency(k, x, y, t) for t in grid[taken]], rtol=1e-11, atol=1e-9)


def test_consistency_slope_is_the_derivative(crane):
    """_consistency_slope: f as the scalar kernel computes it, f' as a central difference."""
    rng = np.random.default_rng(21)
    for _ in range(300):
        x, y, ml = rng.uniform(-0.8, 0.8), rng.uniform(0.3, 2.95), rng.uniform(0, 10)
        k = consistency._Kernel(crane, ml, bool(rng.integers(2)))
        th, h = rng.uniform(-1.5, 1.5), 1e-6
        f, slope = consistency._consistency_slope(k, x, y, th)
        assert f == pytest.approx(consistency._consistency(k, x, y, th), rel=1e-12, abs=1e-12)
        diff = (consistency._consistency(k, x, y, th + h)
                - consistency._consistency(k, x, y, th - h)) / (2 * h)
        assert slope == pytest.approx(diff, rel=1e-6, abs=1e-6)


def test_curvature_bound_holds_for_the_consistency_function(crane):
    """No secant of f' (the analytic slope) on a 1.6e-3 rad grid is steeper than the bound, which
    is not loose by more than a small factor; a pose where a cable could vanish has no bound."""
    def slopes(k, x, y, th):
        return np.array([consistency._consistency_slope(k, x, y, t)[1] for t in th])

    looseness = _bound_looseness(crane, 13, 100, _grid_theta()[::10], slopes,
                                 certified._curvature_bound)
    assert np.median(looseness) < 10.0, np.median(looseness)


def test_certified_root_is_the_nearest_root_of_a_fine_scan(crane):
    """Where _certified_root answers, a 1.6e-4 rad scan of f finds no root closer to 0 and the
    same root; a bound too loose to prove anything gives None (the grid search then)."""
    grid = certified._sample_table(crane)[0]
    fine = _grid_theta()
    rng = np.random.default_rng(17)
    answered = 0
    for _ in range(300):
        x, y, ml = rng.uniform(-0.8, 0.8), rng.uniform(0.3, 2.95), rng.uniform(0, 10)
        k = consistency._Kernel(crane, ml, bool(rng.integers(2)))
        curv = certified._curvature_bound(crane, k, x, y)
        root = certified._certified_root(k, x, y, curv, grid)
        if root is None:
            continue
        answered += 1
        roots = rootfind.find_roots(lambda t: consistency._consistency(k, x, y, t), fine,
                                    consistency._consistency(k, x, y, fine, xp=np))
        nearest = min(roots, key=abs)
        assert root == pytest.approx(nearest, abs=1e-13)
        assert all(abs(r) > abs(root) or r == nearest for r in roots)
        assert certified._certified_root(k, x, y, 1e6 * curv, grid) is None
    assert answered >= 250, answered
    # the mirror-symmetric pose: f(0) = 0 exactly, a root on a grid point, is proven too
    k = consistency._Kernel(crane, 0.0, True)
    assert grid[len(grid) // 2] == 0.0
    curv = certified._curvature_bound(crane, k, 0.0, 2.0)
    assert certified._certified_root(k, 0.0, 2.0, curv, grid) == 0.0


@pytest.mark.parametrize('seed', range(3))
def test_newton_in_a_bracket_finds_the_root_brent_finds(seed, monkeypatch):
    """newton_in against scipy's brentq, on smooth functions and on a steep one whose Newton
    steps leave the bracket (the Brent fallback)."""
    from scipy.optimize import brentq

    rng = np.random.default_rng(seed)
    for _ in range(200):
        a, b, r = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-1, 1)

        def fs(t):
            return ((t - r) * (1.5 + math.sin(a * t)) + b * (t - r) ** 3,
                    1.5 + math.sin(a * t) + (t - r) * a * math.cos(a * t) + 3 * b * (t - r) ** 2)

        lo, hi = r - rng.uniform(0.01, 0.5), r + rng.uniform(0.01, 0.5)
        flo, fhi = fs(lo)[0], fs(hi)[0]
        if flo * fhi >= 0:
            continue
        want = brentq(lambda t: fs(t)[0], lo, hi, xtol=1e-14, rtol=rootfind._RTOL)
        assert rootfind.newton_in(fs, lo, hi, flo, fhi) == pytest.approx(want, abs=2e-14)

    def steep(t):   # Newton from the secant point overshoots out of [-1, 3]
        return math.atan(20 * (t - 0.3)), 20 / (1 + (20 * (t - 0.3)) ** 2)

    calls = []
    real_brent = rootfind.brent

    def spy(*args, **kwargs):
        calls.append(args)
        return real_brent(*args, **kwargs)

    monkeypatch.setattr(rootfind, 'brent', spy)
    got = rootfind.newton_in(steep, -1.0, 3.0, steep(-1.0)[0], steep(3.0)[0])
    assert calls and got == pytest.approx(0.3, abs=1e-13)


@pytest.mark.parametrize('seed', range(5))
def test_brent_finds_the_root_scipy_finds(seed):
    """rootfind.brent (Brent's method with known end values) against scipy.optimize.brentq."""
    from scipy.optimize import brentq

    rng = np.random.default_rng(seed)
    for _ in range(200):
        a, b, c = rng.uniform(-3, 3, 3)
        r = rng.uniform(-1, 1)

        def f(t):
            return (t - r) * (1.5 + math.sin(a * t)) + b * (t - r) ** 3 + c * (t - r) ** 2

        lo, hi = r - rng.uniform(0.01, 0.5), r + rng.uniform(0.01, 0.5)
        if f(lo) * f(hi) >= 0:
            continue
        want = brentq(f, lo, hi, xtol=1e-14, rtol=rootfind._RTOL)
        got = rootfind.brent(f, lo, hi, f(lo), f(hi), xtol=1e-14)
        assert got == pytest.approx(want, abs=2e-14)
        assert abs(f(got)) < 1e-12
    with pytest.raises(ValueError, match='different signs'):
        rootfind.brent(math.cos, 0.0, 1.0)
