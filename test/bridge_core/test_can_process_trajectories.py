# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Trajectories in the CAN process, frame by frame: played at every SYNC on the bridge's clock,
refused whole, stopped jerk-limited (cancel, halt, a silent planner, deactivate), quick-stopped.

What the drives were sent is read on the bus (a Sniffer on the virtual channel): the RPDO
targets of each SYNC period, against the trajectory's own samples on the SYNC grid.
"""

import struct
import time

import numpy as np
import pytest

from cdpc_ros.bridge_core.trajectory import WinchTrajectory
from cdpc_ros.canopen_master import cia402 as c
from test_can_process import Bridge

PERIOD = 0.005      # s: the default 200 Hz


@pytest.fixture
def bridge():
    b = Bridge()
    b.up()
    yield b
    b.close()


def motion(q0, duration=1.0, amplitude=(3.0, -2.0, 1.0), step=0.01):
    """A rest-to-rest (1 - cos) motion from q0: times, positions, velocities."""
    t = np.arange(0.0, duration + 1e-9, step)
    w = np.pi / duration
    a = np.asarray(amplitude)
    q = q0 + 0.5 * a * (1 - np.cos(w * t))[:, None]
    qd = 0.5 * a * w * np.sin(w * t)[:, None]
    qd[0] = qd[-1] = 0.0
    return t, q, qd


def play(bridge, t, q, qd, ident='goal', planner='planner', timeout=30.0):
    return bridge.side.handle('play', (ident, ['winch_1', 'winch_2', 'winch_3'], t, q, qd, 0.0,
                                       planner, timeout, 1e-3))


def ended(bridge, ident='goal'):
    """(success, message, seconds played) of the trajectory's end, or None."""
    return next((args[2:] for name, args in bridge.told
                 if name == 'trajectory' and args[0] == ident and args[1] == 'ended'), None)


def targets_per_sync(bridge, since, nid=1):
    """RPDO target (counts) of drive ``nid`` last sent before each SYNC, from frame ``since``."""
    return slotted_targets(bridge, since, nid)[1]


def slotted_targets(bridge, since, nid=1):
    """(slots, targets) of each SYNC from frame ``since``: the RPDO target (counts) of drive
    ``nid`` last sent before it, and its place on the SYNC grid (whole periods from the first
    SYNC of the loop; -1 for a SYNC the loop did not send). A SYNC the loop missed (it woke more
    than a period late) is a slot no SYNC has.
    """
    frames = bridge.frames()
    k = sum(1 for _, m in frames[:since] if m.arbitration_id == 0x80)    # SYNCs before it
    origin = min(bridge.scheduled.values(), default=0.0)
    slots, out, last = [], [], None
    for _, m in frames[since:]:
        if m.arbitration_id == 0x200 + nid:
            last = struct.unpack_from('<Hi', m.data)[1]
        elif m.arbitration_id == 0x80:
            if last is not None:
                due = bridge.scheduled.get(k)
                slots.append(-1 if due is None else int(round((due - origin) / PERIOD)))
                out.append(last)
            k += 1
    return np.array(slots), np.array(out)


def test_a_trajectory_is_played_at_every_sync_as_its_samples_on_the_grid(bridge):
    q0 = bridge.angles()
    t, q, qd = motion(q0)
    n0 = len(bridge.sniffer.frames)
    begun = play(bridge, t, q, qd)
    assert bridge.wait(lambda: ended(bridge) is not None, 3.0)
    assert ended(bridge) == (True, '', pytest.approx(1.0))
    assert begun > 0 and bridge.state['playing'] is False
    cfg = bridge.core.configs[0]
    traj = WinchTrajectory(t, q, qd)
    grid = np.arange(0.0, 1.0 + 1e-9, PERIOD)
    want = np.array([cfg.to_counts(traj.sample(x)[0][0]) for x in grid])
    assert bridge.wait(lambda: len(targets_per_sync(bridge, n0)) > len(want) + 40, 2.0)
    slots, sent = slotted_targets(bridge, n0)
    assert np.all(np.diff(slots) > 0)              # every SYNC from the loop, in order
    # aligned where the targets first leave the held position, the target of each SYNC is the
    # trajectory's sample at its place on the grid, to the end
    moved = int(np.argmax(sent != sent[0]))
    k = slots - slots[moved] + int(np.argmax(want != want[0]))
    assert k[0] <= 0 and k[-1] >= len(want) + 20
    playing = (k >= 0) & (k < len(want))
    assert np.max(np.abs(sent[playing] - want[k[playing]])) <= 1     # counts: to_counts' rounding
    assert np.all(np.abs(sent[k < 0] - want[0]) <= 1)
    assert np.all(sent[k >= len(want)] == want[-1])            # then it holds the last point
    assert np.allclose(bridge.angles(), q[-1], atol=2e-4)


def test_a_refused_trajectory_moves_nothing(bridge):
    q0 = bridge.angles()
    t, q, qd = motion(q0)
    n0 = len(bridge.sniffer.frames)
    with pytest.raises(ValueError, match='starts 0.5 rad from the drives'):
        play(bridge, t, q + 0.5, qd)
    step = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    with pytest.raises(ValueError, match='accelerates too hard'):     # 1200 rad/s^2 between
        play(bridge, np.array([0.0, 0.05, 0.1]), q0 + step, np.zeros((3, 3)))
    assert bridge.wait(lambda: len(targets_per_sync(bridge, n0)) > 20, 1.0)
    sent = targets_per_sync(bridge, n0)
    assert len(sent) > 0 and np.all(sent == sent[0])
    assert not bridge.state['playing']


@pytest.mark.parametrize('how', ['cancel', 'halt', 'silent planner'])
def test_a_stopped_trajectory_stops_jerk_limited_within_the_acceleration_limit(bridge, how):
    q0 = bridge.angles()
    t, q, qd = motion(q0, duration=2.0, amplitude=(20.0, -10.0, 5.0))
    n0 = len(bridge.sniffer.frames)
    play(bridge, t, q, qd, timeout=0.3 if how == 'silent planner' else 30.0)
    if how == 'silent planner':
        # nobody sends cdpc/planner_alive: stopped after planner_timeout, ended with why
        assert bridge.wait(lambda: ended(bridge) is not None, 3.0)
        assert 'silent' in ended(bridge)[1] and ended(bridge)[2] < 0.5
    else:
        assert bridge.wait(lambda: bridge.core.motion.playback is not None
                           and bridge.core.motion.playback.t > 0.6, 2.0)
        if how == 'cancel':
            assert bridge.side.handle('stop_trajectory', ('canceled', 'goal'))
        else:
            assert bridge.side.handle('halt', ('halt requested',))
            # motor_bridge/enable while the halted trajectory still stops: refused, saying so
            # (re-enabling would hold the drives where the stop is, a step of its velocity)
            ok, why = bridge.side.handle('resume', ())
            if ended(bridge) is None:
                assert not ok and 'still stopping' in why, why
        assert bridge.wait(lambda: ended(bridge) is not None, 2.0)
        success, message, played = ended(bridge)
        assert not success and ('canceled' in message or 'halted' in message)
        assert 0.6 < played < 2.0
        if how == 'halt':
            ok, why = bridge.side.handle('resume', ())
            assert ok, why
    lim = bridge.core.limits
    for nid in (1, 2, 3):
        cfg = bridge.core.configs[nid - 1]
        slots, x = slotted_targets(bridge, n0, nid)
        x = x / cfg.counts_per_rad
        # over three consecutive slots of the grid (a missed SYNC steps the drives two periods)
        steady = (np.diff(slots)[1:] == 1) & (np.diff(slots)[:-1] == 1)
        assert np.count_nonzero(steady) > 0.9 * (len(x) - 2)
        a = np.diff(x, 2)[steady] / PERIOD ** 2
        assert np.max(np.abs(a)) <= lim.max_acceleration * 1.02 + 2 / cfg.counts_per_rad / \
            PERIOD ** 2
    held = bridge.angles()
    bridge.command(held + 0.5)                  # not a stream that starts at the drives
    time.sleep(0.1)
    assert np.allclose(bridge.angles(), held, atol=2e-4)       # nothing moves afterwards


def test_an_estop_while_playing_quick_stops_and_ends_it(bridge):
    q0 = bridge.angles()
    t, q, qd = motion(q0, duration=2.0)
    play(bridge, t, q, qd)
    assert bridge.wait(lambda: bridge.core.motion.playback is not None
                       and bridge.core.motion.playback.t > 0.2, 2.0)
    bridge.estop(True)
    assert bridge.wait(lambda: ended(bridge) is not None, 1.0)
    assert 'quick stop: emergency stop' in ended(bridge)[1]
    assert bridge.core.mode == 'quick_stop'
    assert bridge.wait(lambda: all(bridge.core.sim[n].state == c.QUICK_STOP_ACTIVE
                                   for n in (1, 2, 3)), 1.0)


def test_deactivate_stops_the_trajectory_then_disables(bridge):
    q0 = bridge.angles()
    t, q, qd = motion(q0, duration=2.0)
    play(bridge, t, q, qd)
    assert bridge.wait(lambda: bridge.core.motion.playback is not None
                       and bridge.core.motion.playback.t > 0.3, 2.0)
    assert bridge.deactivate() == ''
    assert not ended(bridge)[0] and 'deactivated' in ended(bridge)[1]
    assert all(st.cia402_state == c.SWITCH_ON_DISABLED
               for st in bridge.core.drives.snapshot().values())
    assert bridge.activate() == ''
    assert bridge.core.motion.playback is None           # no trajectory survives it


def test_commands_and_a_second_trajectory_are_refused_while_one_plays(bridge):
    q0 = bridge.angles()
    t, q, qd = motion(q0, duration=1.0)
    play(bridge, t, q, qd)
    with pytest.raises(ValueError, match='another trajectory'):
        play(bridge, t, q, qd, ident='second')
    for _ in range(10):
        bridge.command(q0)                        # a stream beside it changes nothing
    assert bridge.wait(lambda: ended(bridge) is not None, 3.0)
    assert ended(bridge)[0] and np.allclose(bridge.angles(), q[-1], atol=2e-4)
