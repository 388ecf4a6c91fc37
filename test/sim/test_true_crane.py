# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A true crane drawn around the nominal one (cdpc_ros.sim.true_crane), and its files.

Expected values come from the draw's own definition (uniform within each spread), from the
model's inverse kinematics of the true parameters at the homing pose, and from reading the
written files back with the readers the plant and the drives use.
"""

import numpy as np
import pytest

from cdpc_ros.canopen_master.config import read_drives_yaml
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.params import load_yaml
from cdpc_ros.paths import config_path
from cdpc_ros.sim import true_crane as tc
from cdpc_ros.sim.plant_model import PlantConfig


def test_each_parameter_is_drawn_within_its_spread_and_the_rest_is_nominal(crane):
    drawn = [tc.draw(crane, seed) for seed in range(40)]
    da = np.array([t.a - crane.a for t in drawn])
    assert np.abs(da).max() <= 0.005 and np.abs(da).max() > 0.004     # uniform over +-5 mm
    dh = np.array([t.h - crane.h for t in drawn])
    assert np.abs(dh).max() <= 0.005 and np.abs(dh).max() > 0.004
    dc = np.array([t.c - crane.c for t in drawn])
    assert np.abs(dc).max() <= 0.005 and np.abs(dc).max() > 0.004
    rw = np.array([t.winch_radius / crane.winch_radius - 1 for t in drawn])
    assert np.abs(rw).max() <= 0.005 and len(np.unique(rw[0])) == 3      # one per winch
    rh = np.array([t.r_h / crane.r_h - 1 for t in drawn])
    assert np.abs(rh).max() <= 0.01 and np.abs(rh).max() > 0.008
    m = np.array([t.mass / crane.mass - 1 for t in drawn])
    assert np.abs(m).max() <= 0.1 and np.abs(m).max() > 0.08
    # H is given: the moved centre of mass does not carry it (eq. 71 would)
    assert all(t.hoist_point is not None for t in drawn)
    for t in drawn:
        np.testing.assert_array_equal(t.b, crane.b)
        assert (t.k == crane.k).all() and t.gear_ratio == crane.gear_ratio
    # a seed is a crane
    np.testing.assert_array_equal(tc.draw(crane, 3).a, tc.draw(crane, 3).a)
    assert not np.array_equal(tc.draw(crane, 3).a, tc.draw(crane, 4).a)


def test_homed_winches_pay_out_the_true_cables_at_the_homing_pose(crane):
    """At the homing pose, the nominal model's angles plus the offsets wind the true crane's
    cables (its own inverse kinematics) except for the homing error; elsewhere they do not."""
    none = dict(tc.SPREADS, winch_offset=0.0)
    true = tc.true_crane(crane, 5, none)
    x, y, py = tc.HOMING_POSE
    q_nominal = inverse_kinematics(crane, (x, y), 0.0, py, 'exact').motor_angles
    wanted = inverse_kinematics(true.crane, (x, y), 0.0, py, 'exact').unstretched
    np.testing.assert_allclose(true.payouts(q_nominal), wanted, atol=1e-12)
    away = inverse_kinematics(crane, (0.4, 0.8), 0.0, 2.2, 'exact').motor_angles
    there = inverse_kinematics(true.crane, (0.4, 0.8), 0.0, 2.2, 'exact').unstretched
    assert np.abs(true.payouts(away) - there).max() > 1e-3
    # the homing error: +-0.02 rad per winch on top
    erred = tc.true_crane(crane, 5)
    d = erred.offsets - true.offsets
    assert np.all(np.abs(d) <= 0.02) and np.abs(d).max() > 0.0


def test_the_written_pair_is_the_true_crane_for_the_plant_and_the_drives(crane, tmp_path):
    true = tc.true_crane(crane, 11)
    crane_yaml, drives_yaml = tc.write_pair(true, config_path('crane.yaml'),
                                            config_path('drives_sim.yaml'), tmp_path)
    back = load_yaml(crane_yaml)
    for name, value in true.crane.to_parameters().items():
        np.testing.assert_allclose(back.to_parameters()[name], value, err_msg=name)
    plant = PlantConfig.from_yaml(crane_yaml)
    np.testing.assert_allclose(plant.hoist_point, true.crane.h)
    np.testing.assert_allclose(plant.winch_radius, true.crane.winch_radius)
    assert plant.platform_mass == pytest.approx(true.crane.mass)
    assert plant.platform_inertia == PlantConfig.from_yaml(config_path('crane.yaml')) \
        .platform_inertia      # the dynamics section kept
    # the same counts read by the nominal drives file and by the true one differ by the offsets
    nominal = read_drives_yaml(config_path('drives_sim.yaml'))
    moved = read_drives_yaml(drives_yaml)
    for n, m, d in zip(nominal, moved, true.offsets):
        counts = 123456
        assert m.to_rad(counts) - n.to_rad(counts) == pytest.approx(d, abs=1.0 / m.counts_per_rad)


def test_the_command_line_writes_a_pair_and_refuses_a_crane_it_cannot_read(tmp_path, capsys):
    assert tc.main(['--seed', '2', '--out', str(tmp_path / 'pair')]) == 0
    out = capsys.readouterr().out.split()
    assert [p.rsplit('/', 1)[1] for p in out] == ['true_crane.yaml', 'true_drives.yaml']
    assert load_yaml(out[0]).mass != load_yaml(config_path('crane.yaml')).mass
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    platform: {mass: -1.0}\n')
    assert tc.main(['--seed', '2', '--out', str(tmp_path / 'x'), '--crane', str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('true_crane: ') and len(err.strip().splitlines()) == 1
