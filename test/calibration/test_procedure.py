# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The calibration procedure (cdpc_ros.client.calibrate): on the crane, on recorded poses, and
what it does when the instrument is silent."""

import json

import numpy as np
import pytest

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


def write_bag(path, poses, periods, rest=None, topics=None, rate=100.0, seen_rate=50.0):
    """Write a rosbag2 bag (MCAP, as the recorder does) of a crane driven through ``poses``.

    Per pose: a 1.5 s move of the winches from the last pose, then a rest of ``rest`` s
    (default: the settling time and 1.3 swing periods), during which the instrument sees the
    pose's marker and platform with a 3 mm swing of the payload's own ``periods`` and 0.3 mm of
    noise per observation; cdpc/payload_mass is published when the mass changes. ``topics``:
    those written (default: all). Returns the rests' (start, end).
    """
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from cdpc_ros.calibration.stills import SETTLE
    from cdpc_ros.client.recorder import typestore_for
    from cdpc_ros.ros.conversions import planar_pose, WINCH_NAMES

    types = {'/cdpc/winch_states': 'sensor_msgs/msg/JointState',
             '/cdpc/payload_observed': 'geometry_msgs/msg/PointStamped',
             '/cdpc/platform_observed': 'geometry_msgs/msg/PoseStamped',
             '/cdpc/payload_mass': 'std_msgs/msg/Float64'}
    topics = list(types) if topics is None else topics
    rng = np.random.default_rng(3)
    r_w = default_crane().winch_radius
    out, rests = [], []

    def stamp(t):
        from builtin_interfaces.msg import Time
        return Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)) % 1_000_000_000)

    now, q, mass = 100.0, poses[0].angles.copy(), None
    for pose, period in zip(poses, periods):
        if pose.payload_mass != mass:
            mass = pose.payload_mass
            out.append(('/cdpc/payload_mass', now, Float64(data=float(mass))))
        start_q, length = q, SETTLE + 1.3 * period if rest is None else rest
        for k in range(int(1.5 * rate) + int(length * rate)):
            t = now + k / rate
            moving = (k + 1) / (1.5 * rate) < 1.0
            q = start_q + (pose.angles - start_q) * min(1.0, (k + 1) / (1.5 * rate))
            qd = (pose.angles - start_q) / 1.5 if moving else np.zeros(3)
            msg = JointState(name=list(WINCH_NAMES), position=list(q), velocity=list(qd),
                             effort=list(pose.tensions * r_w))
            msg.header.stamp = stamp(t)
            out.append(('/cdpc/winch_states', t, msg))
        rests.append((now + 1.5, now + 1.5 + length))
        for k in range(int((1.5 + length) * seen_rate)):
            t = now + k / seen_rate
            swing = 0.003 * np.sin(2 * np.pi * (t - now) / period)
            m = PointStamped()
            m.header.stamp, m.header.frame_id = stamp(t), 'cdpc_tracker'
            m.point.x = pose.marker[0] + swing + rng.normal(0.0, 3e-4)
            m.point.y = pose.marker[1] + rng.normal(0.0, 3e-4)
            out.append(('/cdpc/payload_observed', t, m))
            p = pose.platform
            out.append(('/cdpc/platform_observed', t,
                        planar_pose(stamp(t), 'cdpc_tracker', p[:2] + rng.normal(0.0, 3e-4, 2),
                                    p[2] + rng.normal(0.0, 1.5e-3))))
        now += 1.5 + length + 0.01
    writer = Writer(str(path), version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {t: writer.add_connection(t, types[t], typestore=typestore_for([types[t]]))
             for t in topics}
    for topic, t, msg in sorted(out, key=lambda x: x[1]):
        if topic in conns:
            writer.write(conns[topic], int(t * 1e9), serialize_message(msg))
    writer.close()
    return rests


@pytest.fixture(scope='module')
def bag_rig(tmp_path_factory):
    from cdpc_ros.model.forward import forward_kinematics
    from cdpc_ros.planning.motion import swing_period

    tmp = tmp_path_factory.mktemp('bag')
    nominal = default_crane()
    true = tc.true_crane(nominal, 2)
    crane_yaml, _ = tc.write_pair(true, config_path('crane.yaml'),
                                  config_path('drives_sim.yaml'), tmp / 'true')
    poses = measure(nominal, true, PlantConfig.from_yaml(crane_yaml),
                    spread(nominal, (0.0, 8.0), columns=3), ObserverConfig(), seed=2)
    # the payload swings at the true crane's period, which the procedure does not know
    periods = []
    for p in poses:
        fk = forward_kinematics(true.crane, p.angles + true.offsets, p.payload_mass)
        periods.append(swing_period(true.crane, fk, p.payload_mass))
    return tmp, nominal, true, poses, periods


def test_the_still_poses_of_a_recorded_bag_are_found_averaged_and_fitted(bag_rig, capsys):
    tmp, nominal, true, poses, periods = bag_rig
    bag = tmp / 'driven'
    write_bag(bag, poses, periods)
    out = tmp / 'cal_bag'
    assert procedure.main(['--bag', str(bag), '--out', str(out), '--drives',
                           config_path('drives_sim.yaml')]) == 0, capsys.readouterr().err
    found = procedure.load_poses(out / 'poses.json')
    assert len(found) == len(poses)
    for got, want, period in zip(found, poses, periods):
        np.testing.assert_allclose(got.angles, want.angles, atol=1e-12)
        assert got.payload_mass == want.payload_mass
        # whole periods of the procedure's swing period (the nominal crane's, 0.1 % off the
        # true one) over 50 Hz observations: the 3 mm swing and the 0.3 mm noise average out
        assert got.samples >= int(period * 50) - 2, (got.samples, period)
        bound = 4 * 3e-4 / np.sqrt(got.samples) + 2e-5
        np.testing.assert_allclose(got.marker, want.marker, atol=bound)
        np.testing.assert_allclose(got.platform[:2], want.platform[:2], atol=bound)
        np.testing.assert_allclose(got.tensions, want.tensions, rtol=1e-9)
    calibrated = load_yaml(out / 'calibrated_crane.yaml')
    assert np.abs(calibrated.winch_radius - true.crane.winch_radius).max() \
        < 0.2 * np.abs(nominal.winch_radius - true.crane.winch_radius).max()


@pytest.mark.parametrize('case, words', [
    ('no instrument', 'has no /cdpc/payload_observed'),
    ('no mass', 'give the mass hung with --bag-mass'),
    ('no rest', 'no rest of the winches long enough'),
])
def test_a_bag_that_cannot_calibrate_stops_it_in_one_line_and_writes_nothing(
        bag_rig, capsys, case, words):
    tmp, _, _, poses, periods = bag_rig
    bag = tmp / case.replace(' ', '_')
    every = ['/cdpc/winch_states', '/cdpc/payload_observed', '/cdpc/platform_observed',
             '/cdpc/payload_mass']
    if case == 'no instrument':
        write_bag(bag, poses[:8], periods, topics=every[:1] + every[3:])
    elif case == 'no mass':
        write_bag(bag, poses[:8], periods, topics=every[:3])
    else:
        write_bag(bag, poses[:8], periods, rest=0.8)
    out = tmp / f'out_{bag.name}'
    assert procedure.main(['--bag', str(bag), '--out', str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (out / 'calibrated_crane.yaml').exists()
