# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's parameter rules, judged as a `ros2 param set` would be."""

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter

from cdpc_ros.kinematics import parameters as kp
from cdpc_ros.model import geometry as geo


def _set(crane, name, value, busy=False):
    return kp.check([Parameter(name, value=value)], busy, crane)


@pytest.mark.parametrize('radii', [(0.05, 0.05, 0.05), (0.045, 0.06, 0.05)])
def test_the_hoist_limit_is_what_the_strands_can_turn_the_drum(crane, radii):
    """Both loop winches at full speed against each other, the platform still: h_l's rate by
    finite difference of the model's own geometry is the limit, with winch drums of their own."""
    crane = crane.replace(winches__drum_radius=list(radii))
    v1, v2 = crane.winch_max_velocity * np.asarray(radii[:2])   # m/s of each loop strand
    dt = 1e-3
    phi = (v1 + v2) * dt / (2 * crane.r_p)                   # L_1 - L_2 grows by (v1 + v2) dt
    dh = geo.hoist_length_from_drum_angle(crane, 0.0) - geo.hoist_length_from_drum_angle(
        crane, phi)
    assert kp.hoist_limits(crane)['trajectory.max_velocity'] == pytest.approx(dh / dt)
    # the shipped limits are within it
    for name in ('trajectory.max_velocity', 'trajectory.max_acceleration'):
        default = dict((n, d) for n, d, *_ in kp.PARAMETERS)[name]
        assert _set(crane, name, default).successful


@pytest.mark.parametrize('name', ['trajectory.max_velocity', 'trajectory.max_acceleration'])
def test_a_hoist_limit_the_winches_cannot_reach_is_refused(crane, name):
    top = kp.hoist_limits(crane)[name]
    assert _set(crane, name, [0.5, 0.2, 0.99 * top]).successful
    res = _set(crane, name, [0.5, 0.2, 1e9])
    assert not res.successful and 'above what the winches allow' in res.reason
    assert f'{top:.4g}' in res.reason


@pytest.mark.parametrize('value, words', [
    (100.0, 'below the exit points (3 m)'), (-3.0, 'above the floor'), (3.0, 'below the exit'),
    (math.nan, 'finite'), (math.inf, 'finite'),
])
def test_a_travel_height_outside_the_frame_is_refused(crane, value, words):
    res = _set(crane, 'travel_height', value)
    assert not res.successful and words in res.reason, res.reason
    assert _set(crane, 'travel_height', float(np.mean([0.0, crane.a[:, 1].min()]))).successful


@pytest.mark.parametrize('name, value', [('trajectory.max_jerk', [5.0, math.nan, 1.0]),
                                         ('trajectory.max_velocity', [0.5, -0.2, 0.1]),
                                         ('trajectory.max_acceleration', [1.0, 0.5])])
def test_limits_that_are_not_three_positive_numbers_are_refused(crane, name, value):
    res = _set(crane, name, value)
    assert not res.successful and 'three positive numbers' in res.reason
