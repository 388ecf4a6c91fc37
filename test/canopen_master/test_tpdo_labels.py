# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Which SYNC each position TPDO of a drive answered, frame by frame, with the frames' own
receive stamps: a late answer is the SYNC's before, a second one in a period a second sender."""

import struct
import threading
import time
import types

import canopen
import pytest

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.drive_state import DriveState, tpdo_callback
from cdpc_ros.canopen_master.od import sim_dictionary
from cdpc_ros.canopen_master.pdo import PdoLayout
from cdpc_ros.canopen_master.sync_history import SyncHistory

PERIOD = 0.005


@pytest.fixture
def drive():
    """Drive 5, its TPDO mapping statusword and position, on a bus whose SYNC k is due at t0 + k
    periods (t0 0.1 s ago): ``sync(k, late)`` sends one, ``answer(at, position)`` receives the
    drive's TPDO ``at`` s after t0."""
    node = canopen.LocalNode(5, sim_dictionary(5))
    tpdo = node.tpdo[1]
    tpdo.clear()
    tpdo.cob_id = 0x185
    for index in (c.STATUSWORD, c.POSITION_ACTUAL):
        tpdo.add_variable(index)
    d = types.SimpleNamespace(state=DriveState(), syncs=SyncHistory(), t0=time.time() - 0.1)
    cb = tpdo_callback(d.state, PdoLayout(tpdo), threading.Lock(), d.syncs,
                       reach=lambda dt: 100 + 1e4 * dt)

    def sync(k, late=0.0):
        d.syncs.sent(d.t0 + k * PERIOD + late)
        return d.t0 + k * PERIOD + late

    def answer(at, position):
        cb(types.SimpleNamespace(data=struct.pack('<Hi', 0x1637, position), timestamp=d.t0 + at,
                                 cob_id=0x185))
    d.sync, d.answer = sync, answer
    return d


def test_each_answer_within_its_period_is_labelled_with_its_sync(drive):
    for k in range(4):
        due = drive.sync(k)
        drive.answer(k * PERIOD + 0.0004, 10 * k)
        assert drive.state.tpdo_sync == due and drive.state.position == 10 * k
        assert drive.state.tpdo_follows == (k > 0) and drive.state.twice == ''


def test_the_answer_to_a_late_sync_after_the_next_and_then_the_next_are_no_second_sender(
        drive):
    """SYNC 1 went out 4.8 ms late, SYNC 2 on time 0.2 ms after it: the drive's answer to 1
    arrives after 2 went out, then its answer to 2. Neither is a second sender."""
    state = drive.state
    drive.sync(0)
    drive.answer(0.0004, 0)
    drive.sync(1, late=0.0048)
    due = drive.sync(2)
    drive.answer(2 * PERIOD + 0.0003, 10)
    assert state.tpdo_sync == due and state.position == 10
    assert not state.tpdo_follows and state.tpdo_unsure    # not told: its SYNC is not sure
    drive.answer(2 * PERIOD + 0.0006, 20)
    assert state.tpdo_sync == due and state.position == 20
    assert state.twice == '' and state.fault_cause(0.0, 1.0) == ''
    drive.sync(3)
    drive.answer(3 * PERIOD + 0.0004, 30)
    assert state.tpdo_follows and not state.tpdo_unsure and state.position == 30


def test_the_first_answers_after_the_start_may_be_late_too(drive):
    """NMT started, the drive answers the first SYNC only after the second went out."""
    drive.sync(0)
    due = drive.sync(1)
    drive.answer(PERIOD + 0.003, 0)
    drive.answer(PERIOD + 0.004, 1)
    assert drive.state.twice == '' and drive.state.tpdo_sync == due
    assert drive.state.position == 1


def test_a_drive_that_missed_a_sync_answers_the_next_ones_on_their_own_syncs(drive):
    drive.sync(0)
    drive.answer(0.0004, 0)
    drive.sync(1)                          # unanswered (the drive was busy)
    for k in (2, 3):
        due = drive.sync(k)
        drive.answer(k * PERIOD + 0.0004, 10 * k)
        assert drive.state.tpdo_sync == due and drive.state.position == 10 * k
    assert drive.state.tpdo_follows and drive.state.twice == ''


def test_a_second_position_tpdo_in_one_sync_period_is_a_fault_and_not_stored(drive):
    state = drive.state
    for k in range(2):
        due = drive.sync(k)
        drive.answer(k * PERIOD + 0.0004, 10 * k)
    drive.answer(PERIOD + 0.002, 11)       # plausible, but the drive answered this SYNC already
    assert 'two position TPDOs in one SYNC period' in state.twice and '0x185' in state.twice
    assert state.position == 10 and state.tpdo_sync == due
    assert state.fault_cause(0.0, 1.0) == state.twice


def test_a_forged_tpdo_before_the_drives_own_answer_is_found_by_that_answer(drive):
    drive.sync(0)
    drive.answer(0.0004, 0)
    drive.sync(1)
    drive.answer(PERIOD + 0.0001, 5)       # the forged one, first
    drive.answer(PERIOD + 0.0004, 10)      # the drive's
    assert drive.state.twice != '' and drive.state.position == 5
