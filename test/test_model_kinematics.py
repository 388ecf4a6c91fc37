# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Compensated inverse kinematics and the forward geometrico-static model."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from cdpc_ros.model import geometry as geo
from cdpc_ros.model import kinematics as kin
from cdpc_ros.model.inclination import inclination


@settings(max_examples=40, deadline=None)
@given(ex=st.floats(-0.6, 0.6), ey=st.floats(0.3, 1.5), py=st.floats(1.8, 2.7),
       ml=st.floats(0.0, 10.0), elastic=st.booleans())
def test_round_trip_ik_then_fk(crane, ex, ey, py, ml, elastic):
    ik = kin.inverse_kinematics(crane, (ex, ey), ml, py, 'exact', elastic=elastic)
    fk = kin.forward_kinematics(crane, ik.motor_angles, ml, elastic=elastic)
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
    cold = kin.forward_kinematics(crane, ik.motor_angles, 3.0)
    warm = kin.forward_kinematics(crane, ik.motor_angles + 0.01, 3.0,
                                  guess=[*cold.p, cold.theta, cold.drum_angle])
    again = kin.forward_kinematics(crane, ik.motor_angles + 0.01, 3.0)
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
        fk = kin.forward_kinematics(crane, ik.motor_angles, 5.0)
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
        kin.forward_kinematics(crane, [1.0, math.inf, 2.0], 1.0)
    with pytest.raises(ValueError):
        kin.forward_kinematics(crane, [0.0, 0.0, 0.0], 1.0)


def test_forward_from_a_bad_guess_still_finds_the_stable_equilibrium(crane):
    ik = kin.inverse_kinematics(crane, (0.3, 1.0), 5.0, 2.4)
    far = kin.forward_kinematics(crane, kin.inverse_kinematics(crane, (-0.6, 1.0), 5.0,
                                                               2.4).motor_angles, 5.0)
    for guess in ([*far.p, far.theta, far.drum_angle], [0.3, 2.4, 1.2, 0.0],
                  [0.3, 2.4, -1.2, 0.0]):
        fk = kin.forward_kinematics(crane, ik.motor_angles, 5.0, guess=guess)
        assert np.linalg.norm(fk.end_effector - [0.3, 1.0]) < 1e-9
        assert kin.is_stable(crane, fk.p, fk.theta, fk.tensions, 5.0)
