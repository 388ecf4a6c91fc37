# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The bridge believes the bus: a rogue sender on the drives' bus, as another tool would be.

A DriveBridge over simulated drives on a virtual bus (helpers.drive_rig); a second python-can bus
on the same channel sends raw frames: NMT commands, SYNC, heartbeats and TPDOs nobody planned.
Each must quick-stop the drives with a fault that names it; what the drives do afterwards is
measured at the simulated drives themselves.
"""

import struct
import time

import can
from helpers.drive_rig import Rig, wait
import numpy as np
import pytest

from cdpc_ros.canopen_master import cia402 as c

#: How far a drive may move after a stop until a recover and a new command (rad).
STILL = 0.05


@pytest.fixture
def rig():
    r = Rig()
    r.rogue = can.Bus(interface='virtual', channel=r.channel)
    r.core.enable('activated')
    yield r
    r.rogue.shutdown()
    r.close()


def send(rig, cob, data):
    rig.rogue.send(can.Message(arbitration_id=cob, data=bytes(data), is_extended_id=False))


def move(rig, n, speed=(2.0, -2.0, 1.0)):
    """Stream n commands of a ramp from where the follower is (rad/s per winch)."""
    q0 = np.array(rig.core.follower.targets)
    rig.stream(lambda k: q0 + np.array(speed) * 0.005 * k, n)


def stopped_by(rig, words, timeout=0.5):
    """Wait for the quick stop; check its fault names ``words``."""
    assert wait(lambda: rig.core.mode == 'quick_stop', timeout), rig.core.reason
    assert all(w in rig.core.reason for w in words), rig.core.reason
    assert any(lvl == 'error' and 'quick stop' in t for lvl, t in rig.logs)


def test_a_foreign_nmt_stop_then_start_all_moves_no_winch(rig):
    move(rig, 40)
    send(rig, 0x000, [0x02, 0x00])                       # NMT stop, all nodes
    t0 = time.monotonic()
    stopped_by(rig, ['an NMT command the master did not send', 'stop', 'all nodes'])
    took = time.monotonic() - t0
    assert took < 3 * rig.core.limits.cycle + 0.5, took   # 3 SYNCs + the consumer time
    held = rig.angles()
    drives = rig.core.sim.drives.values()
    # the drives no longer obey PDOs: NMT pre-operational, target and quick stop by SDO
    assert wait(lambda: all(d.node.nmt.state == 'PRE-OPERATIONAL'
                            and d.target == int(round(d.position))
                            and d.state == c.QUICK_STOP_ACTIVE for d in drives), 2.0), \
        [(d.node.nmt.state, d.target - d.position, d.state) for d in drives]
    send(rig, 0x000, [0x01, 0x00])                       # NMT start, all nodes
    time.sleep(0.5)
    assert np.abs(rig.angles() - held).max() <= STILL
    ok, why = rig.core.recover()
    assert ok, why
    time.sleep(0.2)
    assert np.abs(rig.angles() - held).max() <= STILL
    move(rig, 20)                                        # and a new command moves them again
    time.sleep(0.1)
    assert np.abs(rig.angles() - held).max() > 0.1


def test_drives_whose_heartbeats_say_stopped_are_a_fault(rig):
    """All drives STOPPED by themselves (no frame to see, none answers SYNC any more): their
    heartbeats tell."""
    move(rig, 20)
    drives = rig.core.sim.drives.values()
    for d in drives:
        d.node.nmt.state = 'STOPPED'
    stopped_by(rig, ['NMT state STOPPED (heartbeat 0x04)'])
    held = rig.angles()
    assert wait(lambda: all(d.node.nmt.state == 'PRE-OPERATIONAL'
                            and d.target == int(round(d.position)) for d in drives), 2.0)
    for d in drives:
        d.node.nmt.state = 'OPERATIONAL'
    time.sleep(0.3)
    assert np.abs(rig.angles() - held).max() <= STILL


def test_a_boot_up_stops_the_crane_even_a_forged_one(rig):
    nid = rig.configs[2].node_id
    send(rig, 0x700 + nid, [0x00])
    stopped_by(rig, [f'drive {nid}', 'sent a boot-up'])


@pytest.mark.parametrize('cob, data, words', [
    (0x080, [], ['a SYNC frame the master did not send']),
    (0x77F, [0x05], ["a heartbeat with the master's node id 127 (0x77F)"]),
    (0x000, [0x81, 0x02], ['an NMT command the master did not send', 'reset node', 'node 2']),
])
def test_frames_only_the_master_may_send_stop_the_drives(rig, cob, data, words):
    move(rig, 10)
    held = rig.angles()
    send(rig, cob, data)
    stopped_by(rig, words)
    time.sleep(0.2)
    assert np.abs(rig.angles() - held).max() <= STILL + 2.0 * 0.2   # quick stop from 2 rad/s


def test_a_forged_tpdo_is_never_told_and_stops_the_drives(rig):
    move(rig, 20)
    cfg = rig.configs[1]
    drive = rig.core.sim[cfg.node_id]
    before = len(rig.published)
    far = int(round(drive.position + 90.0 * cfg.counts_per_rad))
    send(rig, 0x180 + cfg.node_id, struct.pack('<Hi', 0x0637, far))
    stopped_by(rig, [f'drive {cfg.node_id}', 'a position no drive could reach'])
    time.sleep(0.1)
    told = np.array([s[1] for s in rig.published[before:]])
    assert len(told) and np.abs(told[:, 1] - rig.angles()[1]).max() < 1.0
    assert abs(rig.core.drives.snapshot()[cfg.node_id].position - far) > 80 * cfg.counts_per_rad


def test_a_plausible_tpdo_from_a_second_sender_stops_the_drives(rig):
    """A copy of a drive's own answer, sent again in the same SYNC period: a position it could
    have, which only its count in the period gives away."""
    move(rig, 20)
    cfg = rig.configs[0]
    drive = rig.core.sim[cfg.node_id]
    copy = []
    send_tpdos = drive._send_tpdos

    def answer_twice():
        send_tpdos()
        if not copy:
            copy.append(int(round(drive.position)))
            send(rig, 0x180 + cfg.node_id, struct.pack('<Hi', drive.statusword(), copy[0]))
    drive._send_tpdos = answer_twice
    stopped_by(rig, [f'drive {cfg.node_id}', 'two position TPDOs in one SYNC period'])


def test_a_drive_whose_tpdos_stop_while_the_others_answer_is_a_fault(rig):
    move(rig, 10)
    nid = rig.configs[1].node_id
    drive = rig.core.sim[nid]
    before = len(rig.published)
    drive._send_tpdos = lambda: None                   # heartbeat and SDO go on, no TPDO
    stopped_by(rig, [f'drive {nid}', 'no position TPDO for the last 3 SYNCs'])
    # nothing told since: no state mixes its old position with the others' new ones
    assert len(rig.published) - before <= 1


def _reset_drive(rig, nid):
    """NMT reset node from the rogue sender; wait for the boot-up and the stop it causes."""
    drive = rig.core.sim[nid]
    booted = len([e for e in drive.events if e[1] == c.SWITCH_ON_DISABLED])
    send(rig, 0x000, [0x81, nid])
    stopped_by(rig, ['an NMT command the master did not send', 'reset node', f'node {nid}'])
    assert wait(lambda: len([e for e in drive.events if e[1] == c.SWITCH_ON_DISABLED]) > booted,
                2.0)
    assert wait(lambda: nid in rig.core.drives.watch.reset_since_configured(), 2.0)


def test_recover_after_a_reset_configures_the_drive_again_and_moves_nothing(rig):
    nid = rig.configs[1].node_id
    drive = rig.core.sim[nid]
    held = rig.angles()
    period_ms = drive.od_value(0x1017)
    assert period_ms > 0 and drive.od_value(0x1016, 1)
    _reset_drive(rig, nid)
    # the drive lost what the master wrote: no heartbeat, no master watched, the EDS's mode
    assert drive.od_value(0x1017) == 0 and drive.od_value(0x1016, 1) == 0
    assert drive.od_value(c.MODES_OF_OPERATION) == 0
    before = time.monotonic()
    ok, why = rig.core.recover()
    assert ok, why
    assert rig.core.drives.watch.configured[nid] > before      # from scratch, as after power-on
    assert drive.od_value(0x1017) == period_ms and drive.od_value(0x1016, 1)
    assert drive.od_value(c.MODES_OF_OPERATION) == 8           # cyclic synchronous position
    assert rig.core.drives.watch.reset_since_configured() == []
    time.sleep(0.2)
    assert np.abs(rig.angles() - held).max() <= STILL
    move(rig, 20)
    time.sleep(0.1)
    assert np.abs(rig.angles() - held).max() > 0.1


def test_recover_refuses_a_drive_whose_position_jumped_in_its_reset(rig):
    cfg = rig.configs[1]
    drive = rig.core.sim[cfg.node_id]
    _reset_drive(rig, cfg.node_id)
    drive.position = drive.target = 0.0          # an incremental encoder counts from power-on
    held = rig.angles()
    ok, why = rig.core.recover()
    assert not ok
    assert f'drive {cfg.node_id} reset' in why and 're-home' in why
    assert rig.core.mode == 'quick_stop'
    time.sleep(0.2)
    assert np.abs(rig.angles() - held).max() <= STILL
