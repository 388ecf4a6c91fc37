# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Messages <-> numpy: what a malformed JointState is told."""

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from cdpc_ros.ros.conversions import joint_command, joint_positions, WINCH_NAMES


def js(names, position, velocity=()):
    return JointState(name=list(names), position=list(position), velocity=list(velocity))


@pytest.mark.parametrize('msg, words', [
    (js(WINCH_NAMES, [1.0, 2.0]), 'has 3 names but 2 positions'),
    (js(['winch_1', 'winch_1', 'winch_3'], [1.0, 2.0, 3.0]), "names ['winch_1'] more than once"),
    (js(['a', 'winch_2', 'winch_3'], [1.0, 2.0, 3.0]), "lacks ['winch_1']"),
    (js(WINCH_NAMES, [1.0, math.inf, 3.0]), 'non-finite positions'),
    (js(WINCH_NAMES, [1.0, 2.0, 3.0], [0.0, math.nan, 0.0]), 'non-finite velocities'),
    (js(WINCH_NAMES, [1.0, 2.0, 3.0], [0.0]), 'has 3 names but 1 velocities'),
])
def test_malformed_joint_states_are_named(msg, words):
    with pytest.raises(ValueError, match=words.replace('[', r'\[').replace(']', r'\]')):
        joint_command(msg, WINCH_NAMES)


def test_joint_states_in_any_order():
    msg = js(['winch_3', 'winch_1', 'winch_2', 'other'], [3.0, 1.0, 2.0, 9.0],
             [0.3, 0.1, 0.2, 0.9])
    q, qd = joint_command(msg, WINCH_NAMES)
    assert np.all(q == [1.0, 2.0, 3.0]) and np.all(qd == [0.1, 0.2, 0.3])
    assert joint_command(js(WINCH_NAMES, [1.0, 2.0, 3.0]), WINCH_NAMES)[1] is None
    assert np.all(joint_positions(msg, WINCH_NAMES) == [1.0, 2.0, 3.0])


@pytest.mark.parametrize('seconds', [0.0, 1797400249.039531698, 12.999999999, 5.0000000004])
def test_stamps_round_trip_to_the_nanosecond(seconds):
    from cdpc_ros.ros.conversions import stamp_msg, stamp_seconds

    msg = stamp_msg(seconds)
    assert 0 <= msg.nanosec < 1_000_000_000
    assert msg.sec * 1_000_000_000 + msg.nanosec == round(seconds * 1e9)
    assert stamp_seconds(msg) == pytest.approx(seconds, abs=5e-7)     # a double at 1.8e9 s
