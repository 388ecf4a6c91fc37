# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The held-back count of a played trajectory, from frames built here as CiA 402 drives see them:
the RPDO targets before each SYNC, the SYNCs late by their wake-up, some targets off the plan."""

import struct

import numpy as np
import pytest

from cdpc_ros.bridge_core.trajectory import WinchTrajectory
from cdpc_ros.canopen_master.config import DriveConfig
from cdpc_ros.client.sniffer import held_back, targets_per_sync

CYCLE = 0.01
CONFIGS = [DriveConfig(n, 4096, 10.0, s, o, 1.0)
           for n, s, o in ((1, 1, 0), (2, -1, 500), (3, 1, -70))]


def motion(duration=2.0):
    t = np.arange(0.0, duration + 1e-9, 0.05)
    w = np.pi / duration
    a = np.array([3.0, -2.0, 1.0])
    q = 10.0 + 0.5 * a * (1 - np.cos(w * t))[:, None]
    qd = 0.5 * a * w * np.sin(w * t)[:, None]
    return t, q, qd


def bus(t, q, qd, start, off=(), late=0.006, seed=1, very_late=()):
    """Frames of a bridge playing the trajectory: RPDO1 of each drive, then the SYNC.

    ``off``: SYNC numbers whose targets repeat the previous SYNC's (a held-back cycle);
    ``very_late``: SYNC numbers sent 0.9 cycle after they were due, with their own targets.
    """
    rng = np.random.default_rng(seed)
    traj = WinchTrajectory(t, q, qd)
    frames, prev = [], None
    for k in range(-20, int(round(t[-1] / CYCLE)) + 20):
        sample = traj.sample(min(max(k, 0) * CYCLE, t[-1]))[0]
        want = prev if k in off else sample
        ts = start + k * CYCLE + rng.uniform(0.0, late)      # late by the wake-up, never early
        if k in very_late:
            ts = start + (k + 0.9) * CYCLE
        for cfg, x in zip(CONFIGS, want):
            frames.append((ts - 2e-4, 0x200 + cfg.node_id,
                           struct.pack('<Hi', 0x0F, cfg.to_counts(x))))
        frames.append((ts, 0x80, b''))
        frames.append((ts + 1e-4, 0x181, b'\x37\x06\x00\x00\x00\x00\x00\x00'))   # a TPDO
        prev = sample
    return frames


def test_the_targets_of_each_sync_are_the_last_rpdo_before_it():
    frames = [(0.0, 0x80, b''), (0.1, 0x201, struct.pack('<Hi', 15, 7)),
              (0.2, 0x202, struct.pack('<Hi', 15, -8)), (0.3, 0x80, b''),
              (0.4, 0x201, struct.pack('<Hi', 15, 9)), (0.5, 0x80, b''), (0.6, 0x80, b'')]
    assert targets_per_sync(frames, [1, 2]) == [(0.3, {1: 7, 2: -8}), (0.5, {1: 9, 2: -8}),
                                                (0.6, {1: 9, 2: -8})]


def test_a_trajectory_played_as_planned_has_no_held_back_sync():
    t, q, qd = motion()
    start = 1797700000.125
    assert held_back(bus(t, q, qd, start), CONFIGS, t, q, qd, start, CYCLE) == (0, 201, 0)
    # 2 s at 10 ms: SYNCs 0 to 200


def test_each_sync_whose_targets_were_held_back_is_counted_once():
    t, q, qd = motion()
    start = 1797700000.125
    off = {3, 50, 51, 52, 120}
    assert held_back(bus(t, q, qd, start, off=off), CONFIGS, t, q, qd, start, CYCLE) == \
        (len(off), 201, 0)


def test_a_sync_sent_late_with_its_own_targets_is_late_not_held_back():
    t, q, qd = motion()
    start = 1797700000.125
    late = {10, 80, 81, 150}
    assert held_back(bus(t, q, qd, start, very_late=late), CONFIGS, t, q, qd, start,
                     CYCLE) == (0, 201, len(late))
    # late and repeating the sample before it (already played): held back
    frames = bus(t, q, qd, start, off={81}, very_late={81})
    assert held_back(frames, CONFIGS, t, q, qd, start, CYCLE) == (1, 201, 0)


def test_a_target_two_counts_off_counts_and_the_rounding_of_counts_does_not():
    t, q, qd = motion()
    start = 50.0
    frames = bus(t, q, qd, start, late=0.0)
    assert held_back(frames, CONFIGS, t, q, qd, start, CYCLE) == (0, 201, 0)
    shifted = [(ts, cob, struct.pack('<Hi', 15, struct.unpack('<Hi', d)[1] + 2))
               if cob == 0x201 and abs(ts - (start + 100 * CYCLE)) < 1e-3 else (ts, cob, d)
               for ts, cob, d in frames]
    # 2 counts of winch 1 (3.1e-4 rad) minus at most half a count of rounding: above 1e-4 rad
    assert held_back(shifted, CONFIGS, t, q, qd, start, CYCLE)[0] == 1


def syncs(times):
    return [(t, 0x80, b'') for t in times]


def test_a_sync_gap_is_explained_only_by_a_stall_that_covers_all_but_the_limit_of_it():
    from cdpc_ros.client.sniffer import unexplained_gaps

    times = [0.00, 0.01, 0.02, 0.135, 0.145, 0.16, 0.30]   # gaps 115 ms, 15 ms, 140 ms
    frames = syncs(times) + [(0.05, 0x181, b'')]             # other frames do not count
    limit = 0.02
    assert unexplained_gaps(frames, np.zeros((0, 2)), limit) == [
        (0.02, pytest.approx(0.115)), (0.16, pytest.approx(0.14))]
    covered = np.array([[0.025, 0.13], [0.165, 0.29]])       # 105 ms and 125 ms of them
    assert unexplained_gaps(frames, covered, limit) == []
    short = np.array([[0.03, 0.08], [0.10, 0.12]])           # 50 ms of the first: not enough
    assert unexplained_gaps(frames, short, limit) == [
        (0.02, pytest.approx(0.115)), (0.16, pytest.approx(0.14))]


def test_the_witness_records_a_stop_of_the_whole_process(tmp_path):
    """The sniffer and its witnesses stopped (SIGSTOP to the process group) for 0.2 s: each
    CPU's witness writes one stall of at least that long around the stop."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from helpers.drives_process import udp_channel

    from cdpc_ros.client.sniffer import read_stalls

    path = tmp_path / 'stalls.txt'
    proc = subprocess.Popen([sys.executable, '-m', 'cdpc_ros.client.sniffer', '--channel',
                             udp_channel(), '--out', str(tmp_path / 'bus.txt'), '--witness',
                             str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == 'ready', proc.stderr.read()
        time.sleep(0.3)
        stopped = time.time()
        os.killpg(proc.pid, signal.SIGSTOP)
        time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGCONT)
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0, proc.stderr.read()
    stalls = read_stalls(str(path))
    cpus = len(os.sched_getaffinity(0))
    long = stalls[stalls[:, 1] - stalls[:, 0] >= 0.19]
    assert len(long) == cpus, stalls
    assert np.all(long[:, 0] < stopped + 0.05) and np.all(long[:, 1] > stopped + 0.19)


def test_a_sniffer_stopped_for_a_second_records_every_frame_sent_meanwhile(tmp_path):
    """The sniffer process stopped (SIGSTOP) while 2000 frames are sent, over ten times what a
    default socket buffer holds: its file has every one, in order, and it says it lost none."""
    import os
    import signal
    import time

    import can
    from helpers.drives_process import udp_channel

    from cdpc_ros.canopen_master.backends import backend
    from cdpc_ros.client.sniffer import BusSniffer, read_frames

    channel = udp_channel()
    sniffer = BusSniffer(channel, str(tmp_path / 'bus.txt'), [1, 2, 3])
    tx = backend('udp_multicast').open(channel, 1_000_000)
    try:
        os.kill(sniffer.proc.pid, signal.SIGSTOP)
        for k in range(2000):
            tx.send(can.Message(arbitration_id=0x201 + k % 3, data=k.to_bytes(6, 'little'),
                                is_extended_id=False))
        time.sleep(0.2)
        os.kill(sniffer.proc.pid, signal.SIGCONT)
        time.sleep(0.5)
    finally:
        tx.shutdown()
        assert sniffer.stop() == 0, sniffer.output()
    frames = read_frames(str(tmp_path / 'bus.txt'))
    assert [int.from_bytes(d, 'little') for _, _, d in frames] == list(range(2000))
    assert [c for _, c, _ in frames] == [0x201 + k % 3 for k in range(2000)]
    assert sniffer.frames_lost() == 0, sniffer.output()
