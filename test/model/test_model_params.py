# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Loading and validation of crane parameters."""

import math

import numpy as np
import pytest

from cdpc_ros.model import load_yaml
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.params import CraneParams, PARAMETERS


def test_default_file_loads_every_parameter(crane):
    params = crane.to_parameters()
    assert set(params) == set(PARAMETERS)
    # eq. 71: h = c + [r_h, -(r_g1 + r_g2)] with r_h = 0.03, r_g = 0.02 + 0.04
    np.testing.assert_allclose(crane.h, [0.0 + 0.03, -0.15 - 0.06])
    assert CraneParams.from_parameters(params) .to_parameters() == params


def test_paper_file_has_fig4_values(paper_crane):
    assert paper_crane.t_max == 220.0
    l_b = paper_crane.a[2, 0] - 0.5 * (paper_crane.a[0, 0] + paper_crane.a[1, 0])
    assert l_b == pytest.approx(0.5)
    assert paper_crane.c[1] == pytest.approx(-0.25)   # h_p / 2 below the top edge


@pytest.mark.parametrize('name, value, words', [
    ('geometry.loop_drum_radius', -0.01, 'loop_drum_radius'),
    ('geometry.hoist_drum_radius', 0.0, 'hoist_drum_radius'),
    ('cables.t_min', 300.0, 't_min'),
    ('geometry.exit_points', [0.0, 3.0, 0.0, 3.0, 1.0, 3.0], 'coincide'),
    ('geometry.exit_points', [0.0, 3.0, 1.0], '6 values'),
    ('cables.stiffness', [1.0, 2.0], '3 values'),
    ('cables.stiffness', [1.0, -2.0, 1.0], 'stiffness'),
    ('platform.mass', math.nan, 'finite'),
    ('platform.mass', 'heavy', 'numeric'),
    ('geometry.anchor_points', [-0.2, 0.0, -0.1, 0.0, 0.2, 0.0], 'loop strands'),
])
def test_non_physical_values_name_the_parameter(crane, name, value, words):
    params = crane.to_parameters()
    params[name] = value
    with pytest.raises(ValueError, match=words) as err:
        CraneParams.from_parameters(params)
    assert name.split('.')[-1] in str(err.value) or 'exit_points' in str(err.value) \
        or 'anchor_points' in str(err.value)


@pytest.mark.parametrize('name, value, words', [
    ('geometry.exit_points', [1.0, 3.0, -0.975, 3.0, -1.025, 3.0], 'ordered in x'),   # A_1, A_3
    ('geometry.exit_points', [-1.025, 3.0, -0.975, 3.0, -1.0, 3.0], 'ordered in x'),  # A_3 inside
    ('geometry.exit_points', [-1.025, -1.0, -0.975, -1.0, 1.0, -1.0], 'above the floor'),
    ('geometry.exit_points', [-1.1, 3.0, -0.975, 3.0, 1.0, 3.0], '2 r_p = 0.05 m apart'),
    ('geometry.anchor_points', [-0.225, 0.0, -0.175, 0.0, 2.5, 0.0], 'narrower than the frame'),
    ('geometry.anchor_points', [-0.225, 0.0, -0.175, 0.0, -0.3, 0.0], 'B_3 must be right'),
    ('geometry.center_of_mass', [0.0, -5.0], 'closer to P than the exit points'),
    ('geometry.center_of_mass', [0.0, 0.1], 'below P'),
    ('geometry.center_of_mass', [0.5, -0.15], 'between B_1 and B_3'),
    ('geometry.hoist_zero_length', -5.0, 'is a length'),
    ('geometry.hoist_point', [0.03, 0.1], 'below P'),
    ('geometry.hoist_point', [0.03], '2 values'),
    ('winches.drum_radius', [0.05, 0.05], '3 values'),
    ('winches.drum_radius', [0.05, -0.05, 0.05], 'must be > 0'),
])
def test_a_crane_the_model_cannot_be_is_refused_naming_the_rule(crane, name, value, words):
    params = crane.to_parameters()
    params[name] = value
    with pytest.raises(ValueError, match=words) as err:
        CraneParams.from_parameters(params)
    assert name in str(err.value)


def test_one_winch_drum_radius_is_every_winch_s_and_three_are_one_per_winch(crane):
    params = crane.to_parameters()
    params['winches.drum_radius'] = 0.06
    np.testing.assert_array_equal(CraneParams.from_parameters(params).winch_radius, [0.06] * 3)
    params['winches.drum_radius'] = [0.05, 0.051, 0.049]
    own = CraneParams.from_parameters(params)
    assert own.to_parameters()['winches.drum_radius'] == [0.05, 0.051, 0.049]
    # q_i = L0_i / r_wi, each winch by its own drum
    ik = inverse_kinematics(own, (0.2, 1.0), 2.0, 2.4, 'exact')
    np.testing.assert_allclose(ik.motor_angles, ik.unstretched / np.array([0.05, 0.051, 0.049]))
    fk = forward_kinematics(own, ik.motor_angles, 2.0)
    np.testing.assert_allclose(fk.end_effector, (0.2, 1.0), atol=1e-9)


def test_a_hoist_point_of_its_own_replaces_eq_71_and_moves_the_payload(crane):
    assert crane.to_parameters()['geometry.hoist_point'] == []      # eq. 71's construction
    moved = crane.replace(geometry__hoist_point=[0.035, -0.205])
    np.testing.assert_array_equal(moved.h, [0.035, -0.205])
    assert moved.to_parameters()['geometry.hoist_point'] == [0.035, -0.205]
    # eq. 71 no longer places H: the centre of mass moves, H stays
    np.testing.assert_array_equal(moved.replace(geometry__center_of_mass=[0.01, -0.15]).h,
                                  [0.035, -0.205])
    # the same pay-outs hang the payload elsewhere: E = P + R(theta) h + [0, -h_l]
    ik = inverse_kinematics(crane, (0.2, 1.0), 2.0, 2.4, 'exact')
    fk = forward_kinematics(moved, ik.motor_angles, 2.0)
    c, s = np.cos(fk.theta), np.sin(fk.theta)
    e = fk.p + np.array([c * 0.035 + s * 0.205, s * 0.035 - c * 0.205]) - [0.0, fk.hoist_length]
    np.testing.assert_allclose(fk.end_effector, e, atol=1e-9)
    assert 1e-3 < np.hypot(*(fk.end_effector - np.array([0.2, 1.0]))) < 2e-2


def test_the_loop_strands_may_lean_as_long_as_they_are_2_r_p_apart(crane):
    """A_2 = A_1 + R(0.1 rad)[2 r_p, 0]: the strands parallel at a tilted platform."""
    a = crane.a.copy()
    a[1] = a[0] + 2 * crane.r_p * np.array([math.cos(0.1), math.sin(0.1)])
    assert crane.replace(geometry__exit_points=a.ravel().tolist()).a[1, 1] > 3.0
    a[1] = a[0] + 2.6 * crane.r_p * np.array([1.0, 0.0])       # 30 % too far apart
    with pytest.raises(ValueError, match='loop strands'):
        crane.replace(geometry__exit_points=a.ravel().tolist())


def test_a_rated_payload_no_pose_can_hold_is_refused(crane, paper_crane):
    from cdpc_ros.model.workspace import check_max_payload
    from cdpc_ros.model.statics import stable_equilibrium, tension_margin

    check_max_payload(crane)            # the shipped cranes hold their ratings
    check_max_payload(paper_crane)
    # the default crane at its home pose holds 10 kg, by the statics alone
    eq = stable_equilibrium(crane, (0.0, 1.4), crane.max_payload)
    assert tension_margin(crane, eq.tensions)[0] >= 0.0
    heavy = crane.replace(payload__max_mass=1000.0)   # t_max 220 N x 3 < 1003 kg x g
    with pytest.raises(ValueError, match=r"'payload.max_mass' \(1000 kg\) cannot be held"):
        check_max_payload(heavy)


def test_missing_parameter_is_named(crane):
    params = crane.to_parameters()
    del params['winches.drum_radius']
    with pytest.raises(ValueError, match="missing crane parameter 'winches.drum_radius'"):
        CraneParams.from_parameters(params)


def test_node_section_overrides_the_wildcard(tmp_path, crane):
    f = tmp_path / 'c.yaml'
    f.write_text('/**:\n  ros__parameters:\n' + ''.join(
        f'    {k}: {v!r}\n'.replace("'", '') for k, v in crane.to_parameters().items())
        + 'statics:\n  ros__parameters:\n    platform.mass: 4.5\n')
    assert load_yaml(f).mass == crane.mass
    assert load_yaml(f, 'statics').mass == 4.5


def test_the_model_package_exports_its_curated_api():
    """cdpc_ros.model's __all__ names what a script needs, each importable and documented."""
    import cdpc_ros.model as model

    assert len(model.__all__) == len(set(model.__all__))
    for name in model.__all__:
        obj = getattr(model, name)
        assert obj is model.GRAVITY or (obj.__doc__ and obj.__doc__.strip()), name
    # the submodules keep their names (a function of the same name must not shadow one)
    import types
    for sub in ('geometry', 'inclination', 'kinematics', 'params', 'statics', 'stiffness',
                'workspace'):
        assert isinstance(getattr(model, sub), types.ModuleType), sub
    assert sorted(n for n in dir(model) if not n.startswith('_') and n not in model.__all__
                  and not isinstance(getattr(model, n), type(model))) == []
