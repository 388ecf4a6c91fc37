# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Still poses in a recording (cdpc_ros.calibration.stills), on series built by hand."""

import math

import numpy as np
import pytest

from cdpc_ros.calibration import stills

RATE = 100.0


def ramp_and_rest(rests, travel=(1.0, -2.0, 0.5), move=1.5, noise=0.0, seed=0):
    """Winch angles at RATE: a move of ``move`` s, then each rest of ``rests`` s, in turn.

    Returns the Series and the (start, end) of each rest as built.
    """
    rng = np.random.default_rng(seed)
    t, q, built, now, at = [], [], [], 0.0, np.zeros(3)
    for rest in rests:
        for k in range(int(move * RATE)):
            t.append(now)
            q.append(at + np.asarray(travel) * (k + 1) / (move * RATE))
            now += 1 / RATE
        at = at + np.asarray(travel)
        start = now
        for _ in range(int(rest * RATE)):
            t.append(now)
            q.append(at + rng.normal(0.0, noise, 3))
            now += 1 / RATE
        built.append((start, now - 1 / RATE))
    return stills.Series.of(t, q), built


def test_the_rests_long_enough_are_found_where_they_were_built():
    angles, built = ramp_and_rest([3.0, 0.6, 4.0, 2.5], noise=2e-4)
    found = stills.still_windows(angles, min_length=2.0)
    want = [b for b in built if b[1] - b[0] >= 2.0]
    assert len(found) == len(want) == 3
    for (a, b), (c, d) in zip(found, want):
        # the first sample at rest is the last sample of the move (it is already there)
        assert c - 1.5 / RATE <= a <= c + 1e-9 and b == pytest.approx(d, abs=1e-9)


def test_a_creep_slower_than_the_tolerance_splits_nothing_a_faster_one_is_no_rest():
    t = np.arange(0.0, 10.0, 1 / RATE)
    slow = stills.Series.of(t, np.outer(t, [1e-4, 0.0, 0.0]))     # 1 mrad over 10 s
    assert stills.still_windows(slow, 5.0) == [(0.0, pytest.approx(t[-1]))]
    fast = stills.Series.of(t, np.outer(t, [1e-2, 0.0, 0.0]))     # 2e-3 rad every 0.2 s
    assert stills.still_windows(fast, 0.5) == []


def test_the_average_covers_the_last_whole_swing_periods_after_settling():
    assert stills.average_window(10.0, 17.0, 2.0, settle=0.5) == (11.0, 17.0)   # 3 periods
    assert stills.average_window(10.0, 12.4, 2.0, settle=0.5) is None           # 1.9 s left
    assert stills.average_window(10.0, 12.5, 2.0, settle=0.5) == (10.5, 12.5)


def test_a_swing_averages_out_over_whole_periods_not_over_a_part():
    period, center = 2.2, np.array([0.41, -1.3])
    t = np.arange(0.0, 12.0, 1 / 50.0)
    phase = 2 * math.pi * t / period
    swing = 0.004 * np.exp(-t / 300.0)[:, None] * np.c_[np.sin(phase), 0.02 * np.cos(phase)]
    marker = stills.Series.of(t, center + swing)
    angles = stills.Series.of(t, np.zeros((len(t), 3)))
    window = stills.average_window(0.0, t[-1], period)
    q, seen, efforts, platform = stills.average(window, angles, marker)
    # over whole periods a 4 mm swing leaves what its slow decay (300 s) does, a few micrometres
    assert np.abs(seen - center).max() < 5e-6, seen - center
    assert efforts is None and platform is None and np.all(q == 0.0)
    part = (window[0], window[0] + 0.5 * period)
    _, seen_part, _, _ = stills.average(part, angles, marker)
    assert abs(seen_part[0] - center[0]) > 1e-3        # half a period: the swing's mean


def test_an_instrument_silent_over_the_window_is_an_error_that_says_so():
    t = np.arange(0.0, 5.0, 0.01)
    angles = stills.Series.of(t, np.zeros((len(t), 3)))
    marker = stills.Series.of([9.0, 9.1], [[0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match='instrument saw nothing between 1.00 and 4.00 s'):
        stills.average((1.0, 4.0), angles, marker)


def test_a_latched_value_is_the_last_one_published_before():
    mass = stills.Series.of([5.0, 1.0, 9.0], [[2.0], [0.0], [8.0]])     # out of order
    assert stills.value_at(mass, 0.5) is None
    assert stills.value_at(mass, 1.0)[0] == 0.0
    assert stills.value_at(mass, 8.99)[0] == 2.0
    assert stills.value_at(mass, 100.0)[0] == 8.0


def test_recorded_velocities_keep_a_motions_slow_first_samples_out_of_the_rest():
    """A motion that starts slowly stays within the angle tolerance for its first samples; the
    drives' velocities say it moved: the rest ends where the velocity rose."""
    t = np.arange(0.0, 6.0, 1 / RATE)
    go = 4.0
    q = np.where(t[:, None] < go, 0.0, 0.05 * (t[:, None] - go) ** 2 * np.array([1, 1, 1]))
    qd = np.where(t[:, None] < go, 0.0, 0.1 * (t[:, None] - go) * np.array([1, 1, 1]))
    angles, velocities = stills.Series.of(t, q), stills.Series.of(t, qd)
    # by the angles alone the rest runs 0.2 s into the motion (0.05 (t - 4)^2 < 2e-3)
    (_, end), = stills.still_windows(angles, 1.0)
    assert end == pytest.approx(go + 0.19, abs=0.011)
    (_, end), = stills.still_windows(angles, 1.0, velocities=velocities)
    assert end == pytest.approx(go, abs=0.011)      # 0.1 (t - 4) < 2e-3 rad/s: 20 ms
