# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The test session's clean-up of dead Fast DDS participants' shared memory."""

import fcntl
import os

from dds_shm import clean


def _touch(directory, *names):
    for name in names:
        (directory / name).write_bytes(b'')


def test_dead_participant_segments_go_live_ones_stay(tmp_path):
    _touch(tmp_path, 'fastrtps_aa', 'fastrtps_aa_el', 'fastrtps_bb', 'fastrtps_bb_el',
           'fastrtps_port7001', 'fastrtps_port7001_el', 'sem.fastrtps_port7001_mutex')
    fd = os.open(tmp_path / 'fastrtps_bb_el', os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)          # bb is alive
        removed = clean(str(tmp_path))
        assert sorted(removed) == ['fastrtps_aa', 'fastrtps_aa_el']
        # a live participant may write to any port: the ports stay
        assert (tmp_path / 'fastrtps_port7001').exists()
    finally:
        os.close(fd)
    # nobody alive: the ports go with their mutexes, and bb's segment
    removed = clean(str(tmp_path))
    assert sorted(removed) == ['fastrtps_bb', 'fastrtps_bb_el', 'fastrtps_port7001',
                               'fastrtps_port7001_el', 'sem.fastrtps_port7001_mutex']
    assert os.listdir(tmp_path) == []
    _touch(tmp_path, 'other_file')
    assert clean(str(tmp_path)) == [] and os.listdir(tmp_path) == ['other_file']
