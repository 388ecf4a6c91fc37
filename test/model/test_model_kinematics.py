# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Compensated inverse kinematics and the forward geometrico-static model."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from cdpc_ros.model import geometry as geo
from cdpc_ros.model import forward as fwd
from cdpc_ros.model import kinematics as kin
from cdpc_ros.model.inclination import inclination


@settings(max_examples=40, deadline=None)
@given(ex=st.floats(-0.6, 0.6), ey=st.floats(0.3, 1.5), py=st.floats(1.8, 2.7),
       ml=st.floats(0.0, 10.0), elastic=st.booleans())
def test_round_trip_ik_then_fk(crane, ex, ey, py, ml, elastic):
    ik = kin.inverse_kinematics(crane, (ex, ey), ml, py, 'exact', elastic=elastic)
    fk = fwd.forward_kinematics(crane, ik.motor_angles, ml, elastic=elastic)
    assert np.linalg.norm(fk.end_effector - [ex, ey]) < 1e-9
    assert fk.theta == pytest.approx(ik.theta, abs=1e-9)
    np.testing.assert_allclose(fk.tensions, ik.tensions, rtol=1e-6)
    assert fk.residual < 1e-9


def test_ik_outputs_are_consistent(crane):
    ik = kin.inverse_kinematics(crane, (0.2, 1.0), 5.0, 2.2)
    # P and the hoist put the payload on target (eq. 72)
    np.testing.assert_allclose(geo.end_effector(crane, ik.p, ik.theta, ik.hoist_length),
                               [0.2, 1.0], atol=1e-14)
    # the inclination is the exact model's loaded one at that P
    assert inclination(crane, ik.p, 5.0, ik.hoist_length).theta_loaded == pytest.approx(ik.theta)
    # motor angles pay out the unstretched lengths, drum angle from the hoist length
    np.testing.assert_allclose(ik.motor_angles * crane.winch_radius, ik.unstretched)
    assert geo.hoist_length_from_drum_angle(crane, ik.drum_angle) == pytest.approx(ik.hoist_length)
    stretch = geo.effective_lengths(crane, ik.lengths, ik.drum_angle) - ik.unstretched
    np.testing.assert_allclose(stretch * crane.k, ik.tensions)


def test_forward_warm_start_agrees_with_cold(crane):
    ik = kin.inverse_kinematics(crane, (-0.3, 0.8), 3.0, 2.4)
    cold = fwd.forward_kinematics(crane, ik.motor_angles, 3.0)
    warm = fwd.forward_kinematics(crane, ik.motor_angles + 0.01, 3.0,
                                  guess=[*cold.p, cold.theta, cold.drum_angle])
    again = fwd.forward_kinematics(crane, ik.motor_angles + 0.01, 3.0)
    np.testing.assert_allclose(warm.end_effector, again.end_effector, atol=1e-10)


@pytest.mark.parametrize('target, py', [((0.35, 1.0), 2.2), ((-0.5, 0.5), 2.5), ((0.6, 1.2), 2.0),
                                        ((-0.2, 1.2), 2.6)])
def test_compensation_modes_rank(crane, target, py):
    """none leaves the natural and parasitic inclination; icr most of it removed; exact all.

    (Where the platform hangs level, as near P = (0.08, 2.2) for 5 kg, none is already exact to a
    micrometre; these targets tilt it by 0.1 to 0.3 rad.)
    """
    err = {}
    for mode in kin.MODES:
        ik = kin.inverse_kinematics(crane, target, 5.0, py, mode)
        fk = fwd.forward_kinematics(crane, ik.motor_angles, 5.0)
        err[mode] = np.linalg.norm(fk.end_effector - target)
    assert err['exact'] < 1e-9
    assert err['exact'] < err['icr'] < err['none']
    assert err['none'] > 1e-4


def test_rigid_ik_commands_geometric_lengths(crane):
    ik = kin.inverse_kinematics(crane, (0.0, 1.0), 2.0, 2.0, elastic=False)
    np.testing.assert_allclose(ik.unstretched,
                               geo.effective_lengths(crane, ik.lengths, ik.drum_angle))


@pytest.mark.parametrize('args, words', [
    (((math.nan, 1.0), 1.0, 2.0), 'target x must be finite'),
    (((0.0, 1.0), -1.0, 2.0), 'payload mass must be >= 0'),
    (((0.0, 2.5), 1.0, 2.0), 'above the hoist point'),
    (((0.0, 1.0), 1.0, 3.5), 'outside the frame'),
    (((5.0, 1.0), 1.0, 2.0), 'outside the frame'),
])
def test_ik_bad_input(crane, args, words):
    with pytest.raises(ValueError, match=words):
        kin.inverse_kinematics(crane, *args)


def test_ik_unknown_mode(crane):
    with pytest.raises(ValueError, match='unknown compensation mode'):
        kin.inverse_kinematics(crane, (0.0, 1.0), 1.0, 2.0, 'guess')


def test_fk_bad_input(crane):
    with pytest.raises(ValueError, match='three finite numbers'):
        fwd.forward_kinematics(crane, [1.0, math.inf, 2.0], 1.0)
    with pytest.raises(ValueError):
        fwd.forward_kinematics(crane, [0.0, 0.0, 0.0], 1.0)


def test_forward_from_a_bad_guess_still_finds_the_stable_equilibrium(crane):
    ik = kin.inverse_kinematics(crane, (0.3, 1.0), 5.0, 2.4)
    far = fwd.forward_kinematics(crane, kin.inverse_kinematics(crane, (-0.6, 1.0), 5.0,
                                                               2.4).motor_angles, 5.0)
    for guess in ([*far.p, far.theta, far.drum_angle], [0.3, 2.4, 1.2, 0.0],
                  [0.3, 2.4, -1.2, 0.0]):
        fk = fwd.forward_kinematics(crane, ik.motor_angles, 5.0, guess=guess)
        assert np.linalg.norm(fk.end_effector - [0.3, 1.0]) < 1e-9
        assert fwd.is_stable(crane, fk.p, fk.theta, fk.tensions, 5.0)


# -- the model's edges: judged by the equilibrium residual of eq. 10 and the payload point of
# -- eq. 72 evaluated here, and by the total stiffness, not by the solver's own convergence

def _payload(crane, p, theta, hoist_length):
    """E = P + R(theta) h - [0, h_l] (eq. 72), by hand."""
    c, s = math.cos(theta), math.sin(theta)
    hx, hy = crane.h
    return np.array([p[0] + c * hx - s * hy, p[1] + s * hx + c * hy - hoist_length])


def _assert_the_cranes_pose(crane, ik, target, mass):
    from cdpc_ros.model.statics import equilibrium_residual
    from cdpc_ros.model.stiffness import positive_definite, total_stiffness

    res = equilibrium_residual(crane, ik.p, ik.theta, ik.tensions, mass)
    assert np.max(np.abs(res)) < 1e-8, res
    assert np.all(ik.tensions > 0)
    assert positive_definite(total_stiffness(crane, ik.p, ik.theta, ik.tensions, mass))
    np.testing.assert_allclose(_payload(crane, ik.p, ik.theta, ik.hoist_length), target,
                               atol=1e-12)


def test_the_cold_ik_finds_the_equilibrium_where_theta_0_has_none(crane):
    """The issue's target: at theta = 0's platform point no stable taut equilibrium exists."""
    from cdpc_ros.model.statics import stable_equilibrium

    target, mass, py = (0.8224, 1.9959), 6.838, 2.2064
    with pytest.raises(ValueError):
        stable_equilibrium(crane, (target[0] - crane.h[0], py), mass)
    ik = kin.inverse_kinematics(crane, target, mass, py, 'exact')
    _assert_the_cranes_pose(crane, ik, target, mass)
    assert ik.theta == pytest.approx(0.50208, abs=1e-4)


def test_the_cold_ik_solves_what_some_start_solves(crane):
    """Seeded targets: wherever a start in [-1.2, 1.2] reaches the crane's pose, so does the
    cold IK, with an inclination no larger in magnitude."""
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(150):
        target = (rng.uniform(-0.95, 0.95), rng.uniform(0.2, 2.6))
        mass, py = rng.uniform(0.0, crane.max_payload), rng.uniform(1.6, 2.95)
        found = []
        for guess in np.linspace(-1.2, 1.2, 9):
            try:
                ik = kin.inverse_kinematics(crane, target, mass, py, 'exact', theta_guess=guess)
                _assert_the_cranes_pose(crane, ik, target, mass)
                found.append(ik.theta)
            except (ValueError, AssertionError):
                pass
        if not found:
            continue
        solved += 1
        cold = kin.inverse_kinematics(crane, target, mass, py, 'exact')
        _assert_the_cranes_pose(crane, cold, target, mass)
        assert abs(cold.theta) <= min(abs(t) for t in found) + 1e-9
    assert solved > 60


@pytest.mark.parametrize('guess', [-1.5, -1.2, -0.6, 0.9, 1.5])
def test_a_far_theta_guess_gives_the_equilibrium_or_an_error(crane, guess):
    """Never the secant's clamp at -pi/2 (the issue's case: 13.7 N m of moment left)."""
    target, mass, py = (0.5353, 0.7218), 3.1676, 1.2774
    cold = kin.inverse_kinematics(crane, target, mass, py, 'exact')
    _assert_the_cranes_pose(crane, cold, target, mass)
    try:
        ik = kin.inverse_kinematics(crane, target, mass, py, 'exact', theta_guess=guess)
    except ValueError:
        return
    _assert_the_cranes_pose(crane, ik, target, mass)
    assert ik.theta == pytest.approx(cold.theta, abs=1e-9)


def test_the_cold_fk_converges_near_the_ceiling(crane):
    """The issue's case: the unstretched cables cannot reach the pose, only stretched."""
    ik = kin.inverse_kinematics(crane, (0.0, 1.0), 0.0, 2.915, 'exact')
    fk = fwd.forward_kinematics(crane, ik.motor_angles, 0.0)
    np.testing.assert_allclose(fk.end_effector, (0.0, 1.0), atol=1e-9)
    np.testing.assert_allclose(fk.tensions, ik.tensions, rtol=1e-6)


@pytest.mark.parametrize('target', [(0.5,), (0.5, 1.0, 3.0), 0.5, [[0.1, 0.2]], 'ab', None])
def test_a_target_that_is_not_a_point_is_refused(crane, target):
    with pytest.raises(ValueError, match='target must be a point'):
        kin.inverse_kinematics(crane, target, 1.0, 2.4)


def test_a_seeded_sweep_round_trips_ik_then_cold_fk(crane):
    """2000 random targets over the workspace, platform heights up to the ceiling: every IK
    pose (judged by its residual) is found again by the cold FK, the payload within 1e-9 m."""
    rng = np.random.default_rng(2026)
    done = refused = 0
    while done < 2000:
        target = (rng.uniform(-0.9, 0.9), rng.uniform(0.2, 2.7))
        mass, py = rng.uniform(0.0, crane.max_payload), rng.uniform(1.5, 2.95)
        try:
            ik = kin.inverse_kinematics(crane, target, mass, py, 'exact')
        except ValueError:
            refused += 1
            continue
        _assert_the_cranes_pose(crane, ik, target, mass)
        fk = fwd.forward_kinematics(crane, ik.motor_angles, mass)
        assert np.max(np.abs(fk.end_effector - target)) < 1e-9, (target, mass, py)
        done += 1
    assert refused < done        # most of the box is workspace
