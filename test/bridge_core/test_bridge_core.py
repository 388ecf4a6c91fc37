# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The DriveBridge without ROS: simulated drives on a virtual bus, its own SYNC loop, time in.

What the node wires (test_motor_bridge.py checks it end to end) is decided here: enabling at the
present position, following a stream that starts there, the quick stop of an emergency stop and
its recovery, the goodbye. The drives' positions are read from the simulated drives themselves.
"""

import time

from helpers.drive_rig import Rig, wait as _wait
import numpy as np
import pytest

from cdpc_ros.canopen_master import cia402 as c


@pytest.fixture
def rig(request):
    r = Rig(getattr(request, 'param', 'virtual'))
    yield r
    r.close()


@pytest.mark.parametrize('rig', ['virtual', 'inline'], indirect=True)
def test_enable_follow_estop_recover_and_goodbye(rig):
    core = rig.core
    assert core.mode == 'unconfigured' and core.drives is not None
    core.set_mode('inactive', 'configured')
    core.enable('activated')
    assert core.mode == 'run' and not core.follower.captured
    q0 = rig.angles()
    assert np.allclose(core.follower.targets, q0, atol=1e-3)       # enabled where they are
    # a far command is not approached: the stream must start at the drives
    rig.stream(lambda k: q0 + 2.0, 20)
    assert not core.follower.captured and np.allclose(rig.angles(), q0, atol=1e-3)
    # a stream that starts there is followed: 0.3 rad at 3 rad/s
    rig.stream(lambda k: q0 + np.array([0.3, -0.2, 0.1]) * min(1.0, k / 100), 140)
    assert core.follower.captured
    time.sleep(0.1)
    np.testing.assert_allclose(rig.angles(), q0 + [0.3, -0.2, 0.1], atol=2e-3)
    assert rig.published and len(rig.published[-1][1]) == 3       # winch states went out
    # the emergency stop: quick stop; recover refused until it is released
    core.set_estop(True)
    assert core.mode == 'quick_stop' and 'emergency stop' in core.reason
    assert _wait(lambda: all(d.state == c.QUICK_STOP_ACTIVE for d in core.sim.drives.values()))
    assert core.recover() == (False, 'emergency stop is still active')
    core.set_estop(False)
    ok, why = core.recover()
    assert ok, why
    assert core.mode == 'run'
    assert _wait(lambda: all(d.state == c.OPERATION_ENABLED for d in core.sim.drives.values()))
    # halt, then resume
    assert core.halt('halt requested') and core.mode == 'halted'
    assert core.resume() == (True, 'following motor commands that start at the drives')
    # the goodbye: every drive pre-operational and disabled, no error logged
    core.goodbye()
    assert [t for lvl, t in rig.logs if lvl == 'error'] == ['halted: halt requested']
    assert _wait(lambda: all(d.state != c.OPERATION_ENABLED for d in core.sim.drives.values()))
    assert any('goodbye: drives quick-stopped' in text for _, text in rig.logs)
    assert rig.states > 5


def test_a_jump_halts_and_the_drives_stay(rig):
    core = rig.core
    core.enable('activated')
    q0 = rig.angles()
    rig.stream(lambda k: q0, 10)
    assert core.follower.captured
    core.on_command(time.monotonic(), q0 + 8.0, None, 0, None)
    assert core.mode == 'halted' and 'jump' in core.reason
    time.sleep(0.1)
    np.testing.assert_allclose(rig.angles(), q0, atol=1e-3)
    assert core.resume()[0] and core.mode == 'run'


def test_each_winch_state_is_one_syncs_positions_when_the_master_handles_tpdos_late(rig):
    """A receive thread delayed past the next SYNC mixes no two cycles into one state.

    The master's handling of drive 2's position TPDO sleeps 7 ms at random (the SYNC period of
    this rig is about 5 ms), so frames of every drive wait behind it. What the drives sent at
    each SYNC is recorded at the drives; every state published must be the positions of one and
    the same SYNC at all three, each SYNC told once and in order.
    """
    core = rig.core
    core.enable('activated')
    sent = {nid: [] for nid in core.sim.drives}         # counts each drive sent, SYNC by SYNC
    for nid, drive in core.sim.drives.items():
        original = drive._send_tpdos

        def record(original=original, drive=drive, nid=nid):
            sent[nid].append(int(round(drive.position)))
            original()
        drive._send_tpdos = record
    rng = np.random.default_rng(7)
    pdo_map = core.drives.nodes[rig.configs[1].node_id].tpdo[1]
    pdo_map.callbacks.insert(0, lambda m: time.sleep(0.007) if rng.random() < 0.3 else None)
    time.sleep(0.05)                 # states before the recording aside
    before = len(rig.published)
    q0 = rig.angles()
    # a ramp of 1.5 rad/s on every winch, then 1 s of SYNCs while it moves
    rig.stream(lambda k: q0 + np.array([1.5, -1.5, 0.75]) * 0.005 * k, 200)
    pdo_map.callbacks.pop(0)
    states = rig.published[before:]
    assert len(states) > 50
    stamps = [s[0] for s in states]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))          # each SYNC told once, in order
    ids = [cfg.node_id for cfg in rig.configs]
    angles = {nid: np.array([cfg.to_rad(n) for n in sent[nid]])
              for nid, cfg in zip(ids, rig.configs)}
    moving = 0
    for _, q, *_ in states:
        at = [set(np.flatnonzero(np.abs(angles[nid] - q[i]) < 1e-9)) for i, nid in enumerate(ids)]
        assert set.intersection(*at), f'a state mixes SYNCs: {q}'
        moving += len(at[0]) == 1
    assert moving > 50       # the check bit: most states matched one SYNC only


def test_the_reach_of_a_drive_allows_for_answers_as_late_as_tpdo_timeout_cycles():
    """Two position TPDOs labelled 11 ms apart by their SYNCs, sampled 60 ms apart by a drive
    running late (a simulated drive on a loaded machine): 2.4 rad at 40 rad/s. Drives that may
    answer 50 SYNCs late are believed; drives held to 3 are not."""
    from cdpc_ros.bridge_core.supervision import REACH_FACTOR, Supervision
    from cdpc_ros.canopen_master.master import DriveConfig

    cfg = DriveConfig(1, 4096, 10.0, 1, 0, 1.0)
    strict = Supervision(None, None, 40.0, 0.01, late_cycles=3).reach(cfg)
    lenient = Supervision(None, None, 40.0, 0.01, late_cycles=50).reach(cfg)
    moved = 40.0 * 0.060 * cfg.counts_per_rad
    assert strict(0.011) < moved < lenient(0.011)
    assert strict(0.011) == pytest.approx(cfg.counts_per_rad * 40.0 *
                                          (REACH_FACTOR * 0.011 + 3 * 0.01))
    assert Supervision(None, None, 40.0, 0.01).reach(cfg)(0.0) == pytest.approx(
        cfg.counts_per_rad * 40.0 * 2 * 0.01)            # at least REACH_SLACK periods
