# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The calibration procedure (cdpc_ros.client.calibrate): on the crane, on recorded poses, and
what it does when the instrument is silent."""

import json

import numpy as np

from cdpc_ros.client import calibrate as procedure
from cdpc_ros.client.commander import GoalResult, GoalStatus
from cdpc_ros.model.params import load_yaml
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim import true_crane as tc
from cdpc_ros.sim.calibration_rig import measure
from cdpc_ros.sim.observer import ObserverConfig
from cdpc_ros.sim.plant_model import PlantConfig
from cdpc_ros.calibration.poses import spread


class _SilentCrane:
    """A crane whose goals succeed and whose topics never publish."""

    def __init__(self):
        self.goals = []

    def create_subscription(self, *args):
        return None

    def move_to(self, *args):
        self.goals.append(args)
        return True

    def wait_until_done(self, timeout):
        return GoalResult(GoalStatus.SUCCEEDED, 'placed')

    def spin_for(self, seconds):
        pass

    def status(self):
        return None


def test_an_instrument_that_never_publishes_stops_it_in_one_line_and_writes_nothing(
        tmp_path, capsys):
    args = procedure.parse(['--out', str(tmp_path / 'cal'), '--no-prompt'])
    crane = _SilentCrane()
    assert procedure.run(args, crane) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cdpc/payload_observed' in err[0], err
    assert len(crane.goals) == 1                   # it stopped at the first pose
    assert not (tmp_path / 'cal' / 'calibrated_crane.yaml').exists()


def test_recorded_poses_are_fitted_again_without_the_crane(tmp_path, capsys):
    nominal = default_crane()
    true = tc.true_crane(nominal, 4)
    crane_yaml, _ = tc.write_pair(true, config_path('crane.yaml'),
                                  config_path('drives_sim.yaml'), tmp_path / 'true')
    observer = ObserverConfig()
    poses = measure(nominal, true, PlantConfig.from_yaml(crane_yaml),
                    spread(nominal, (0.0, 8.0), columns=3), observer, seed=4)
    path = tmp_path / 'poses.json'
    procedure._save(poses, path)
    back = procedure.load_poses(path)
    assert len(back) == len(poses)
    np.testing.assert_array_equal(back[7].angles, poses[7].angles)
    np.testing.assert_array_equal(back[7].tensions, poses[7].tensions)
    out = tmp_path / 'cal'
    assert procedure.main(['--poses', str(path), '--out', str(out), '--drives',
                           config_path('drives_sim.yaml')]) == 0
    calibrated = load_yaml(out / 'calibrated_crane.yaml')
    # the drum radii moved toward the true crane's
    assert np.abs(calibrated.winch_radius - true.crane.winch_radius).max() \
        < np.abs(nominal.winch_radius - true.crane.winch_radius).max()
    report = (out / 'report.txt').read_text()
    assert 'condition number' in report
    # too few poses: one line, no crane file
    json.dump(json.load(open(path))[:4], open(tmp_path / 'few.json', 'w'))
    bad = tmp_path / 'bad'
    assert procedure.main(['--poses', str(tmp_path / 'few.json'), '--out', str(bad)]) == 1
    assert 'at least 8 poses' in capsys.readouterr().err
    assert not (bad / 'calibrated_crane.yaml').exists()


def test_the_procedure_on_the_simulated_true_crane_measures_fits_and_writes(tmp_path):
    """A short pose set on the whole simulated crane: the files, and residuals that fell."""
    import rclpy

    from bench import soak
    from helpers.drives_process import udp_channel
    from cdpc_ros.client.commander import CraneCommander

    true = tc.true_crane(default_crane(), 0)
    crane_yaml, drives_yaml = tc.write_pair(true, config_path('crane.yaml'),
                                            config_path('drives_sim.yaml'), tmp_path / 'true')
    procs = soak.start_crane(str(tmp_path), udp_channel(),
                             ['--crane', crane_yaml, '--drives', drives_yaml])
    rclpy.init()
    crane = CraneCommander('cdpc_calibrate_test')
    try:
        soak.bring_up(crane, procs)
        args = procedure.parse(['--out', str(tmp_path / 'cal'), '--no-prompt', '--masses', '0',
                                '--columns', '3', '--drives', config_path('drives_sim.yaml')])
        assert procedure.run(args, crane) == 0
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()
        for p in reversed(procs):
            p.stop()
    out = tmp_path / 'cal'
    poses = procedure.load_poses(out / 'poses.json')
    assert len(poses) >= 8 and all(p.tensions is not None for p in poses)
    # the winch angles the bridge reported are the nominal model's for each target
    from cdpc_ros.model.kinematics import inverse_kinematics

    x, y, py, ml = spread(default_crane(), (0.0,), columns=3)[0]
    q = inverse_kinematics(default_crane(), (x, y), ml, py, 'exact').motor_angles
    np.testing.assert_allclose(poses[0].angles, q, atol=2e-3)
    report = (out / 'report.txt').read_text().splitlines()
    rows = [r.split() for r in report if r[:4].strip().isdigit() and len(r.split()) >= 3]
    before, after = (np.array([float(r[k]) for r in rows]) for k in (1, 2))
    assert np.median(after) < 0.5 * np.median(before), (before, after)
    assert load_yaml(out / 'calibrated_crane.yaml').winch_radius.shape == (3,)
