# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""StampClock: stamped messages placed on the receiver's clock by the smallest delay seen."""

import math

import numpy as np
import pytest

from cdpc_ros.timing.stamps import StampClock


def test_a_late_arrival_keeps_its_place_on_the_senders_timeline():
    """Receiver clock 400 s ahead; delays 2..40 ms, one burst 300 ms late, one message 1 ms."""
    rng = np.random.default_rng(7)
    c = StampClock()
    placed = []
    for k in range(300):
        stamp = 100.0 + 0.005 * k
        delay = 0.001 if k == 5 else 0.002 + rng.uniform(0.0, 0.038)
        if 100 <= k < 110:
            delay = 0.3 + 0.005 * (110 - k)          # held up, then handled in a burst
        placed.append(c.place(400.0 + stamp + delay, stamp))
    assert c.offset == pytest.approx(400.001)
    true = 400.001 + 100.0 + 0.005 * np.arange(300)
    assert np.abs(np.array(placed[5:]) - true[5:]).max() < 1e-9     # exact once the fastest came
    assert max(abs(p - t) for p, t in zip(placed[:5], true[:5])) < 0.04


def test_stamps_it_cannot_place_give_none_and_change_nothing():
    c = StampClock()
    assert c.place(10.0, 5.0) == pytest.approx(10.0)
    for bad in (None, 0.0, math.nan, math.inf, 5.0, 4.9):      # not after the last one
        assert c.place(11.0, bad) is None
    assert c.stamp == 5.0 and c.offset == pytest.approx(5.0)
    c.reset()
    assert c.offset is None and c.place(20.0, 1.0) == pytest.approx(20.0)


def test_a_lasting_rise_of_the_delay_is_taken_up_a_short_one_is_not():
    c = StampClock(window=100, shift=0.002, check=10)
    stamp = 0.0
    for k in range(300):                                # 1 ms transport
        stamp += 0.01
        c.place(stamp + 0.001, stamp)
    for k in range(50):                                 # 50 slow ones: fewer than the window
        stamp += 0.01
        c.place(stamp + 0.05, stamp)
    assert c.offset == pytest.approx(0.001)
    for k in range(150):                                # the network got slower for good
        stamp += 0.01
        c.place(stamp + 0.05, stamp)
    assert c.offset == pytest.approx(0.05)
    with pytest.raises(ValueError):
        StampClock(window=0)
