# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The bridge's winch trajectory: its interpolation against finite differences and dense
sampling, and every rule of its validation refused with the reason."""

import time

import numpy as np
import pytest

from cdpc_ros.bridge_core.trajectory import grid_time, TrajectoryLimits, validate
from cdpc_ros.bridge_core.trajectory import WinchTrajectory

LIMITS = TrajectoryLimits(min_angle=-400.0, max_angle=400.0, max_velocity=40.0,
                          max_acceleration=400.0, cycle=0.01)
NAMES = ['winch_1', 'winch_2', 'winch_3']


def smooth(duration=2.0, step=0.01, amplitude=(3.0, -2.0, 1.0), start=(0.0, 0.0, 0.0)):
    """A rest-to-rest motion (1 - cos) sampled every step: times, positions, velocities."""
    t = np.arange(0.0, duration + 1e-12, step)
    w = np.pi / duration
    a = np.asarray(amplitude)
    q = np.asarray(start) + 0.5 * a * (1 - np.cos(w * t))[:, None]
    qd = 0.5 * a * w * np.sin(w * t)[:, None]
    return t, q, qd


def test_the_interpolation_passes_the_points_and_its_velocity_is_its_derivative():
    t, q, qd = smooth(step=0.05)
    traj = WinchTrajectory(t, q, qd)
    for k in (0, 7, 20, len(t) - 1):
        pos, vel = traj.sample(t[k])
        assert np.allclose(pos, q[k], atol=1e-12) and np.allclose(vel, qd[k], atol=1e-12)
    h = 1e-6
    for tt in np.linspace(0.013, 1.97, 23):
        fd = (traj.sample(tt + h)[0] - traj.sample(tt - h)[0]) / (2 * h)
        assert np.allclose(traj.sample(tt)[1], fd, atol=1e-5)
    # between the points it is the motion within the cubic's error (h^4)
    tt = 0.6123
    exact = 0.5 * np.array([3.0, -2.0, 1.0]) * (1 - np.cos(np.pi / 2.0 * tt))
    assert np.allclose(traj.sample(tt)[0], exact, atol=1e-5)


def test_the_extremes_in_closed_form_are_those_of_dense_sampling():
    rng = np.random.default_rng(4)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.05, 40)])
    q = rng.normal(0.0, 1.0, (41, 3))
    qd = rng.normal(0.0, 30.0, (41, 3))
    traj = WinchTrajectory(t, q, qd)
    low, high, vel, acc = traj.extremes()
    for k in range(40):
        ts = np.linspace(t[k], t[k + 1], 4001)
        pos = np.array([traj.sample(x)[0] for x in ts])
        v = np.array([traj.sample(x)[1] for x in ts])
        a = np.gradient(v, ts, axis=0)
        assert np.allclose(low[k], np.minimum(pos.min(axis=0), np.minimum(q[k], q[k + 1])),
                           atol=1e-6)
        assert np.allclose(high[k], np.maximum(pos.max(axis=0), np.maximum(q[k], q[k + 1])),
                           atol=1e-6)
        assert np.allclose(vel[k], np.abs(v).max(axis=0), rtol=1e-4, atol=1e-4)
        assert np.allclose(acc[k], np.abs(a[2:-2]).max(axis=0), rtol=2e-3)


def test_a_good_trajectory_is_accepted_in_winch_order():
    t, q, qd = smooth()
    traj = validate(['winch_3', 'winch_1', 'winch_2'], t, q[:, [2, 0, 1]], qd[:, [2, 0, 1]],
                    LIMITS, q[0])
    assert np.allclose(traj.q, q) and traj.duration == pytest.approx(2.0)


def _bad(**change):
    t, q, qd = smooth()
    args = dict(names=NAMES, t=t, q=q, qd=qd, limits=LIMITS, present=q[0])
    args.update(change)
    with pytest.raises(ValueError) as err:
        validate(**args)
    return str(err.value)


def test_every_rule_is_refused_with_the_reason():
    t, q, qd = smooth()
    assert 'joint names' in _bad(names=['winch_1', 'winch_2', 'winch_9'])
    assert 'joint names' in _bad(names=['winch_1', 'winch_1', 'winch_3'])
    nan = q.copy()
    nan[5, 1] = np.nan
    assert 'point 5: a position is not finite' in _bad(q=nan)
    assert 'at least 2 points' in _bad(t=t[:1], q=q[:1], qd=qd[:1])
    late = t + 0.1
    assert 'first point must be at time 0' in _bad(t=late)
    back = t.copy()
    back[10] = back[9]
    assert 'times must increase strictly: point 10' in _bad(t=back)
    assert 'starts 0.01 rad from the drives' in _bad(present=q[0] + [0.0, 0.01, 0.0])
    moving = qd.copy()
    moving[-1, 0] = 10.0
    assert 'the last point moves at 10 rad/s' in _bad(qd=moving)
    far = TrajectoryLimits(**{**LIMITS.__dict__, 'max_angle': 2.0})
    assert 'winch 1 leaves the winch range' in _bad(limits=far)
    slow = TrajectoryLimits(**{**LIMITS.__dict__, 'max_velocity': 2.0})
    assert 'winch 1 is too fast' in _bad(limits=slow)
    soft = TrajectoryLimits(**{**LIMITS.__dict__, 'max_acceleration': 3.0})
    assert 'winch 1 accelerates too hard' in _bad(limits=soft)


def test_points_within_the_limits_whose_interpolation_is_not_are_refused():
    """Two points 1 rad apart at rest, 10 ms apart: the points' velocities are 0, the curve
    between them moves at 1.5 x 1 rad / 10 ms = 150 rad/s."""
    t = np.array([0.0, 0.01, 0.02])
    q = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    qd = np.zeros((3, 3))
    assert np.all(np.abs(qd) <= LIMITS.max_velocity) and np.all(np.abs(q) <= LIMITS.max_angle)
    text = _bad(t=t, q=q, qd=qd, present=q[0])
    assert 'winch 1 is too fast between points 0 and 1' in text and '150 rad/s' in text


def test_the_grid_time_counts_whole_cycles():
    assert grid_time(10.0 + 0.0300004, 10.0, 0.01) == pytest.approx(0.03, abs=1e-12)
    assert grid_time(9.9, 10.0, 0.01) == 0.0


def test_a_trajectory_starts_on_a_sync_of_the_grid_and_plays_its_points_whole():
    from cdpc_ros.bridge_core.follower_limits import FollowerLimits
    from cdpc_ros.bridge_core.motion import Motion

    cycle = 0.01
    lim = FollowerLimits(cycle=cycle, max_velocity=40.0, max_acceleration=400.0,
                         min_angle=-400.0, max_angle=400.0)
    events = []
    m = Motion(lim, [0.0, 0.0, 0.0], lambda *a: events.append(a), lambda *a: None)
    grid0 = time.monotonic() - 0.0437          # the SYNCs' grid: a phase of its own
    m.targets(grid0, grid0)
    t = np.arange(0.0, 0.5 + 1e-9, 0.05)
    q = np.outer(0.5 * (1 - np.cos(np.pi * t / 0.5)), [1.0, -0.5, 0.2])
    qd = np.gradient(q, t, axis=0)
    qd[0] = qd[-1] = 0.0
    before = time.monotonic()
    begun = m.play('g', ['winch_1', 'winch_2', 'winch_3'], t, q, qd, 0.0, 'p', 10.0)
    start = m.playback.start
    k = (start - grid0) / cycle
    assert abs(k - round(k)) < 1e-6                     # a whole number of cycles from the grid
    # the first SYNC of the grid a cycle after the request or later
    assert before + cycle - 1e-9 <= start <= before + 2 * cycle + 0.005
    assert events[0][:2] == ('g', 'started') and abs(events[0][2] - begun) < 1e-9
    # each SYNC of the grid plays the trajectory at a whole number of cycles: the points exactly
    traj = WinchTrajectory(t, q, qd)
    for n in range(51):
        got, _ = m.playback.targets(start + n * cycle + 0.0004)      # a SYNC woken late
        np.testing.assert_allclose(got, traj.sample(n * cycle)[0], atol=1e-12)
        if n % 5 == 0:
            np.testing.assert_allclose(got, q[n // 5], atol=1e-12)   # the points themselves
