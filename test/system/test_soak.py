# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""60 s of random hostile traffic on every subscribed topic during pick-and-place (bench/soak.py).

The winches are measured on the CAN bus (the drives' position actual), the plan is what the
kinematics node planned (its trajectories whole and its command stream); the envelope check is
first tested on samples made by hand.
"""

import json
import os
import subprocess
import sys

import numpy as np

from bench import soak

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_envelope_check_measures_what_lies_outside_the_plan():
    # a plan that ramps winch 0 from 0 to 1 rad over t = 10..11 s and then holds
    t = np.linspace(10.0, 11.0, 11)
    q = np.zeros((11, 3))
    q[:, 0] = np.linspace(0.0, 1.0, 11)
    samples = [
        (9.0, 0, 0.3),      # before any command (window 0.5 s): stays where first measured
        (9.0, 1, 0.0),
        (9.2, 0, 0.45),     # moved 0.15 rad with no plan: 0.15 out
        (10.5, 0, 0.5),     # on the ramp: inside
        (10.5, 0, 1.2),     # window 10.0..11.0 spans 0..1 rad: 0.2 above
        (20.0, 0, 1.0),     # long after: the held command
        (20.0, 0, 0.7),     # 0.3 below the held command
        (20.0, 1, -0.05),   # winch 1 never commanded away from 0
        (10.2, 2, 0.0),     # winch 2: commanded 0 -> 1 rad as well, but halted at 0.4 rad
        (10.6, 2, 0.4),
        (15.0, 2, 0.4),     # stays where it stopped: no motion nobody asked for
        (16.0, 2, 0.3),     # drifts away from the plan and from where it stopped: 0.1 out
    ]
    q[:, 2] = q[:, 0]
    out = soak.envelope_excursion(t, q, samples, window=0.5)
    np.testing.assert_allclose(out, [0.0, 0.0, 0.15, 0.0, 0.2, 0.0, 0.3, 0.05, 0.0, 0.0, 0.0, 0.1],
                               atol=1e-12)


def test_a_planned_trajectory_covers_the_gaps_of_a_late_command_stream():
    """The bridge plays a trajectory whole: a command stream that falls silent does not stop it."""
    from builtin_interfaces.msg import Time

    from cdpc_ros.ros.conversions import joint_trajectory, WINCH_NAMES

    tf = np.linspace(0.0, 2.0, 201)
    q = np.zeros((201, 3))
    q[:, 1] = 3.0 * tf                               # winch 1: 6 rad in 2 s
    msg = joint_trajectory(Time(sec=100, nanosec=250_000_000), WINCH_NAMES, tf, q, q * 0.0)
    rows = soak.trajectory_points(msg)
    assert rows.shape == (201, 4)
    np.testing.assert_allclose(rows[:, 0], 100.25 + tf, atol=1e-9)
    np.testing.assert_allclose(rows[:, 2], 3.0 * tf)
    # the stream: the held pose before, then silent (a busy node) until after the end
    stream = np.array([(100.0, 0.0, 0.0, 0.0), (100.24, 0.0, 0.0, 0.0),
                       (102.4, 0.0, 6.0, 0.0)])
    # at rest before the start, on the plan, 0.1 rad beyond its window (t + 0.5 s: 4.5 rad)
    samples = [(100.1, 1, 0.0), (101.25, 1, 3.0), (101.25, 1, 4.6)]
    alone = soak.envelope_excursion(stream[:, 0], stream[:, 1:], samples, window=0.5)
    assert alone[1] > 2.0                             # the stream alone misjudges the plan
    plan = np.concatenate([stream, rows])
    plan = plan[np.argsort(plan[:, 0], kind='stable')]
    out = soak.envelope_excursion(plan[:, 0], plan[:, 1:], samples, window=0.5)
    np.testing.assert_allclose(out, [0.0, 0.0, 4.6 - 3.0 * 1.5], atol=1e-9)


def test_only_impostor_commands_that_start_at_the_drives_count_as_asked():
    from sensor_msgs.msg import JointState

    from cdpc_ros.ros.conversions import WINCH_NAMES

    measured = np.array([1.0, 2.0, 3.0])

    def msg(q, names=WINCH_NAMES):
        return JointState(name=list(names), position=[float(x) for x in q])

    assert soak.followable(msg(measured + 0.05), measured)
    assert not soak.followable(msg(measured + [0.0, 0.0, 5.0]), measured)      # a jump
    assert not soak.followable(msg([1.0, np.nan, 3.0]), measured)
    assert not soak.followable(msg(measured[:2]), measured)
    assert not soak.followable(msg(measured, ('winch_1', 'winch_1', 'winch_3')), measured)
    assert not soak.followable(msg(measured), np.full(3, np.nan))    # nothing measured yet


def test_the_tap_times_a_position_by_its_frame_not_by_when_it_was_read():
    """A starved harness reads TPDOs late: the sample keeps the socket's receive time."""
    import struct

    import can

    from cdpc_ros.canopen_master.master import DriveConfig

    tap = soak.WinchTap.__new__(soak.WinchTap)      # no bus: the decoding alone
    cfg = DriveConfig(2, 4096, 10.0, 1, 0, 1.0)
    tap.by_cob, tap.samples, tap.last = {0x182: (1, cfg)}, [], np.full(3, np.nan)
    counts = 40960                                    # one winch revolution
    tap.on_message_received(can.Message(arbitration_id=0x182, is_extended_id=False,
                                        timestamp=1234.5,
                                        data=struct.pack('<Hi', 0x0637, counts)))
    assert tap.samples == [(1234.5, 1, cfg.to_rad(counts))]
    assert abs(tap.samples[0][2] - 2 * np.pi) < 1e-9


def test_the_verdicts_name_each_failure():
    good = {'errors': [], 'alive': {'a': True}, 'exit_codes': {'a': 0}, 'tracebacks': [],
            'winch_samples': 10, 'plan_samples': 10, 'trajectories': 2,
            'followable_commands': 0,
            'max_excursion_rad': 0.01,
            'sent': {t: 5 for t in soak.TOPICS}, 'clean_cycle': 'succeeded'}
    assert soak.check(good) == []
    for key, value, words in (('alive', {'a': False}, 'died'),
                              ('exit_codes', {'a': -9}, 'unclean'),
                              ('tracebacks', ['a'], 'traceback'),
                              ('trajectories', 0, 'no planned trajectory'),
                              ('max_excursion_rad', 2.5, 'unplanned motion'),
                              ('max_excursion_rad', float('nan'), 'unplanned motion'),
                              ('sent', dict(good['sent'], **{'cdpc/estop': 0}), 'no hostile'),
                              ('clean_cycle', 'aborted', 'clean pick-and-place')):
        failures = soak.check(dict(good, **{key: value}))
        assert len(failures) == 1 and words in failures[0], (key, failures)


def test_soak_60_s_of_hostile_traffic(tmp_path):
    report_path = tmp_path / 'soak.json'
    res = subprocess.run([sys.executable, '-m', 'bench.soak', '--duration', '60', '--seed', '3',
                          '--out', str(tmp_path / 'logs'), '--json', str(report_path)],
                         cwd=ROOT, capture_output=True, text=True, timeout=420)
    print(res.stdout)
    with open(report_path, encoding='utf-8') as f:
        report = json.load(f)
    assert res.returncode == 0 and not report['failures'], res.stdout[-3000:] + res.stderr[-2000:]
    # the traffic was there, on every topic, of every kind on both JointState topics
    assert min(report['sent'].values()) >= 20, report['sent']
    kinds = {k.split(':')[1] for k in report['kinds']}
    assert kinds == set(soak.JOINT_KINDS), kinds
    # the crane moved (pick-and-place cycles ran) and no winch left the plan's envelope
    assert len(report['cycles']) >= 3
    assert max(report['winch_travel_rad']) > 1.0
    assert report['max_excursion_rad'] <= soak.TRACKING_BOUND
