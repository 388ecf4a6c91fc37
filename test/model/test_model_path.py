# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The inverse kinematics of a whole path against the scalar solve of each sample, chained."""

import numpy as np
import pytest

from cdpc_ros.model.consistency import _consistency, _Kernel
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.path import inverse_kinematics_path


def serial(crane, ex, py, hl, masses, mode):
    """inverse_kinematics of each sample, warm-started from the one before (the plan check's)."""
    th, out = None, []
    for e, y, h, m in zip(ex, py, hl, masses):
        ik = inverse_kinematics(crane, (e, 0.0), m, y, mode, theta_guess=th, hoist_length=h)
        th = ik.theta if mode != 'none' else None
        out.append(ik)
    return out


def path(n=400, step=False):
    """A traverse at 2.4 m with a lowering, a payload taken up between 40 and 60 % of it (as
    the planner's pick hands the weight to the hoist), or at once with ``step``."""
    s = np.linspace(0.0, 1.0, n)
    ex = -0.5 + 0.95 * (3 * s ** 2 - 2 * s ** 3)
    py = 2.4 - 0.2 * np.sin(np.pi * s)
    hl = 1.2 + 0.4 * s
    masses = 5.0 * (s >= 0.5) if step else 5.0 * np.clip((s - 0.4) / 0.2, 0.0, 1.0)
    return ex, py, hl, masses


@pytest.mark.parametrize('mode', ['exact', 'none'])
def test_every_sample_is_the_chained_scalar_solve(crane, mode):
    ex, py, hl, masses = path()
    got = inverse_kinematics_path(crane, ex, py, hl, masses, mode)
    assert got is not None
    want = serial(crane, ex, py, hl, masses, mode)
    for name in ('theta', 'lengths', 'tensions', 'unstretched', 'motor_angles', 'p',
                 'drum_angle', 'hoist_length'):
        ref = np.array([getattr(w, name) for w in want])
        assert np.abs(getattr(got, name) - ref).max() < 1e-9, name


def test_the_inclinations_are_roots_of_the_consistency_function_and_balance_the_payload(crane):
    """Eqs. 10-13 evaluated sample by sample with the scalar kernel: det[c1 c3 c0] = 0 at each
    theta, and the payload point E = P + R h - [0, h_l] (eq. 72) on the task state's E_x."""
    ex, py, hl, masses = path(120)
    got = inverse_kinematics_path(crane, ex, py, hl, masses, 'exact')
    hx, hy = crane.h
    for k in range(len(ex)):
        th = got.theta[k]
        px = got.p[k, 0]
        assert abs(_consistency(_Kernel(crane, masses[k], True), px, py[k], th)) < 1e-9
        assert px + np.cos(th) * hx - np.sin(th) * hy == pytest.approx(ex[k], abs=1e-12)
    assert np.any(np.abs(got.theta[masses > 0]) > 1e-3)     # loaded: the parasitic inclination


def test_a_path_it_cannot_solve_whole_is_left_to_the_scalar_solve(crane):
    ex, py, hl, masses = path(50)
    outside = ex.copy()
    outside[30] = 50.0                          # one sample far outside the frame
    assert inverse_kinematics_path(crane, outside, py, hl, masses, 'exact') is None
    negative = hl.copy()
    negative[10] = -0.1                         # the payload above the hoist point
    assert inverse_kinematics_path(crane, ex, py, negative, masses, 'exact') is None
    assert inverse_kinematics_path(crane, ex, py, hl, masses, 'icr') is None
    # 5 kg at once tilts the platform by more than a warm start takes unchecked (WARM_STEP)
    assert inverse_kinematics_path(crane, *path(50, step=True), 'exact') is None
    with pytest.raises(ValueError, match='same length'):
        inverse_kinematics_path(crane, ex, py[:-1], hl, masses, 'exact')
