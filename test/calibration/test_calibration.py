# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Calibration against a true crane it was not told (cdpc_ros.sim.true_crane, fixed seeds).

The poses are measured on the MuJoCo plant of the true crane, commanded with the nominal model,
seen by a simulated tracker with 0.3 mm of noise (cdpc_ros.sim.calibration_rig); the judge is
the plant too: where the payload settles when the calibrated crane commands a target.
"""

import numpy as np
import pytest
import yaml

from cdpc_ros.calibration import output
from cdpc_ros.calibration.fit import calibrate, CalibrationError, Pose
from cdpc_ros.calibration.poses import condition, spread
from cdpc_ros.calibration.unknowns import pack
from cdpc_ros.model.params import load_yaml
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim import true_crane as tc
from cdpc_ros.sim.calibration_rig import measure, placement_errors, random_targets
from cdpc_ros.sim.observer import ObserverConfig
from cdpc_ros.sim.plant_model import PlantConfig

SEED = 0
MASSES = (0.0, 8.0)


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    nominal = default_crane()
    true = tc.true_crane(nominal, SEED)
    crane_yaml, _ = tc.write_pair(true, config_path('crane.yaml'),
                                  config_path('drives_sim.yaml'), tmp_path_factory.mktemp('t'))
    plant = PlantConfig.from_yaml(crane_yaml)
    observer = ObserverConfig()
    targets = spread(nominal, MASSES)
    poses = measure(nominal, true, plant, targets, observer, seed=SEED)
    cal = calibrate(nominal, poses, instrument=observer.pose, marker=observer.marker)
    return nominal, true, plant, observer, targets, poses, cal


def test_the_calibrated_crane_places_the_payload_within_half_a_millimetre(rig):
    nominal, true, plant, _, _, _, cal = rig
    targets = random_targets(nominal, 50, 99)
    before = placement_errors(nominal, np.zeros(3), true, plant, targets)
    after = placement_errors(cal.state.crane, cal.state.offsets, true, plant, targets)
    assert before.max() > 0.01                      # the model error this seed draws: 47 mm
    assert after.max() <= 0.5e-3, (after.max(), after.mean())
    # the residuals fell to the instrument's noise
    assert np.median(cal.residuals_before) > 5.0
    assert np.all(cal.residuals_after < 2.5), cal.residuals_after


def test_with_tensions_the_platform_mass_is_estimated_with_its_deviation(rig):
    _, true, _, _, _, _, cal = rig
    k = cal.names.index('m')
    assert 0.0 < cal.std[k] < 0.03                  # of a 10 % scale (0.3 kg)
    assert abs(cal.x[k] - true.crane.mass) < 4 * cal.std[k], (cal.x[k], true.crane.mass)
    assert 'm' not in [n for n, *_ in cal.held + cal.weak]


def test_without_tensions_the_platform_mass_is_reported_unidentifiable(rig):
    nominal, _, _, observer, _, poses, _ = rig
    blind = [Pose(p.angles, p.payload_mass, p.marker) for p in poses]
    cal = calibrate(nominal, blind, instrument=observer.pose, marker=observer.marker)
    weak = {n: t for n, t, _ in cal.weak}
    assert 'm' in weak, cal.weak
    assert 'torques' in dict((n, a) for n, _, a in cal.weak)['m']
    k = cal.names.index('m')
    assert cal.std[k] > 0.5 * 0.3                   # the data add little to the prior


def test_the_degeneracies_of_the_model_are_named_and_held(rig):
    *_, cal = rig
    held = {n: t for n, t, _ in cal.held}
    # the base frame's origin (the crane and the instrument together)
    assert {'Tx', 'Ty'} <= set(held), held
    # the marker's height on the hook against hoist_zero_length: the instrument sees the
    # marker and the platform, never the payload's reference point between them
    hook = [t for n, t in held.items() if n in ('h0', 'My')]
    assert len(hook) == 1 and ' h0' in hook[0] and ' My' in hook[0], held
    # the winch 1 - 2 offset difference turns the loop drum as hoist_zero_length does
    both = [t for t in list(held.values()) + [t for _, t, _ in cal.weak]
            if ' dq1' in t and ' dq2' in t]
    assert both, cal.held
    for name in held:
        assert np.isnan(cal.std[cal.names.index(name)])


def test_an_outlier_pose_is_rejected_and_named(rig):
    nominal, _, _, observer, _, poses, _ = rig
    bad = list(poses)
    bad[5] = Pose(bad[5].angles, bad[5].payload_mass, bad[5].marker + [0.02, 0.0],
                  bad[5].tensions)
    cal = calibrate(nominal, bad, instrument=observer.pose, marker=observer.marker)
    assert cal.rejected == [5], (cal.rejected, cal.residuals_after)


def test_the_set_reports_its_condition_number(rig):
    nominal, _, _, observer, targets, poses, cal = rig
    number, held, weak = condition(nominal, targets, observer.pose, observer.marker,
                                   platform=observer.platform,
                                   samples=[p.samples for p in poses])
    assert 10.0 < number < 1e7
    assert number == pytest.approx(cal.condition, rel=1e-6)
    assert [n for n, _ in held] == [n for n, *_ in cal.held]


@pytest.mark.parametrize('case', ['few', 'outside', 'alike', 'diverges'])
def test_bad_data_gets_a_clear_answer(rig, case):
    nominal, _, _, observer, _, poses, _ = rig
    kwargs = dict(instrument=observer.pose, marker=observer.marker)
    if case == 'few':
        data, words = poses[:5], 'at least 8 poses, got 5'
    elif case == 'outside':
        data = list(poses)
        data[3] = Pose(data[3].angles + [300.0, 300.0, 300.0], 0.0, data[3].marker)
        words = 'inside the static workspace'
    elif case == 'alike':
        data, words = [poses[0]] * 12, 'cannot separate'
    else:
        data, words = poses, 'did not converge'
        kwargs['max_nfev'] = 1
    with pytest.raises(CalibrationError, match=words):
        calibrate(nominal, data, **kwargs)


def test_the_calibrated_files_are_the_estimate_and_say_their_nominal(rig, tmp_path):
    nominal, _, _, observer, _, _, cal = rig
    x0 = pack(nominal, (0, 0, 0), observer.pose, observer.marker)
    paths = output.write(cal, x0, config_path('crane.yaml'), config_path('drives_sim.yaml'),
                         tmp_path)
    back = load_yaml(paths[0])
    for name, value in cal.state.crane.to_parameters().items():
        np.testing.assert_allclose(back.to_parameters()[name], value, atol=1e-8, err_msg=name)
    text = open(paths[0], encoding='utf-8').read()
    assert 'drum_radius: [' in text and '# nominal 0.05, sd [' in text
    assert 'platform_inertia: 0.06' in text             # the plant's section kept
    doc = yaml.safe_load(open(paths[1], encoding='utf-8'))
    from cdpc_ros.canopen_master.config import read_drives_yaml

    for old, new, d in zip(read_drives_yaml(config_path('drives_sim.yaml')),
                           read_drives_yaml(paths[1]), cal.state.offsets):
        assert new.to_rad(1000) - old.to_rad(1000) == pytest.approx(d, abs=1 / new.counts_per_rad)
    assert doc['/**']['ros__parameters']['can']
    report = open(paths[2], encoding='utf-8').read()
    assert 'condition number' in report and 'held at nominal' in report and 'Tx:' in report
    assert open(paths[3], 'rb').read(8) == b'\x89PNG\r\n\x1a\n'
