# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Remove the shared-memory files that SIGKILLed Fast DDS participants leave in /dev/shm.

Tests kill processes (that is what some of them test); a killed participant leaves its segment
``fastrtps_<guid>`` and its ports ``fastrtps_port<N>`` behind. Later participants that meet such a
port wait on it inside ``rcl_publish``, which holds the GIL: a motor bridge stalled 330 ms that
way (quick stop) when a ``ros2`` command started next to it. This does what ``fastdds shm clean``
does, for machines without the fastdds tool: a file is in use while a process holds the flock
of its ``_el`` companion.
"""

import fcntl
import glob
import os

SHM = '/dev/shm'


def _held(path):
    """True if a live process holds the flock on path."""
    try:
        fd = os.open(path, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _remove(paths):
    removed = []
    for path in paths:
        try:
            os.unlink(path)
            removed.append(os.path.basename(path))
        except FileNotFoundError:
            pass
    return removed


def clean(directory=SHM):
    """Remove the Fast DDS files of dead participants in directory; return their names.

    Participant segments go when their lock is free. Port segments (shared by every participant
    on a port) go only when no participant at all is alive on this machine, since a live one may
    still hold a port open for writing.
    """
    locks = glob.glob(os.path.join(directory, 'fastrtps_*_el'))
    held = {lock for lock in locks if _held(lock)}
    removed = []
    for lock in locks:
        segment = lock[:-len('_el')]
        if lock not in held and not os.path.basename(segment).startswith('fastrtps_port'):
            removed += _remove([segment, lock])
    if not held:
        for port in glob.glob(os.path.join(directory, 'fastrtps_port*')):
            name = os.path.basename(port)
            if name.endswith('_el'):
                continue
            removed += _remove([port, port + '_el',
                                os.path.join(directory, f'sem.{name}_mutex')])
    return removed
