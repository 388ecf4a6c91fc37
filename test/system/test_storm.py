# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A storm of ros2 commands beside a moving crane: the CAN cycle keeps its time.

``ros2 launch cdpc_ros cdpc.launch.py simulate:=true`` in a domain of its own; three
pick-and-places in a row while a ``ros2`` command starts every second (``topic echo --once
/cdpc/winch_states``, ``node list``, ``service list``, round robin: each a new DDS participant,
a new reader on the winch states), once on an otherwise quiet machine and once with two busy
loops at normal priority beside it. Every goal must succeed, no drive may be quick-stopped
(no heartbeat lost), and no gap between two SYNC frames on the bus may exceed two periods, as a
sniffer process without rclpy sees them (the kernel's receive times of the frames), unless the
machine itself stalled then: the sniffer's witnesses, a process per CPU above every thread of the
crane, record when the host or the kernel held a CPU away from every process.
"""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy

from cdpc_ros.client.commander import CraneCommander
from cdpc_ros.client.sniffer import read_frames, read_stalls, sync_gaps, unexplained_gaps
from cdpc_ros.paths import simulation_rate
from helpers.ros2cli import needs_ros2, Workspace

pytestmark = needs_ros2

PERIOD = 1.0 / simulation_rate()
COMMANDS = ('ros2 topic echo --once /cdpc/winch_states', 'ros2 node list', 'ros2 service list')
STORM = 50
PICK, PLACE = (-0.5, 0.6), (0.45, 0.9)


def _tree(pid):
    """Process ids of ``pid`` and every descendant (from /proc)."""
    parents = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    parents[int(entry)] = int(f.read().rsplit(')', 1)[1].split()[1])
            except OSError:
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += [c for c, pp in parents.items() if pp == p]
    return out


def _threads(pid):
    """Names of the threads of a process."""
    names = []
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/comm') as f:
                names.append(f.read().strip())
        except OSError:
            pass
    return names


def _cmdline(pid):
    with open(f'/proc/{pid}/cmdline', 'rb') as f:
        return f.read().replace(b'\0', b' ').decode()


def _storm(ws, stop, started):
    """Start one ros2 command a second, round robin, STORM of them (or until stop)."""
    procs = []
    for k in range(STORM):
        if stop.is_set():
            break
        procs.append(subprocess.Popen(['bash', '-c', f'timeout 60 {COMMANDS[k % 3]}'],
                                      cwd=ws.path, env=ws.env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        started.append(time.monotonic())
        stop.wait(1.0)
    for p in procs:
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            p.kill()


@pytest.mark.parametrize('busy_loops', [0, 2], ids=['quiet', 'two-busy-loops'])
def test_a_storm_of_ros2_commands_changes_nothing_on_the_bus(tmp_path, busy_loops):
    ws = Workspace(tmp_path)
    channel = f'239.74.163.2:{43113 + ws.domain}'
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(busy_loops)]
    sniffer = ws.start(f'{sys.executable} -m cdpc_ros.client.sniffer --channel {channel} '
                       f'--out {tmp_path}/bus.txt --witness {tmp_path}/stalls.txt --priority 75',
                       'sniffer')
    launch = ws.start('ros2 launch cdpc_ros cdpc.launch.py simulate:=true', 'launch')
    rclpy.init(domain_id=ws.domain)
    crane = CraneCommander('storm_commander')
    stop, started, results = threading.Event(), [], []
    storm = threading.Thread(target=_storm, args=(ws, stop, started), daemon=True)
    try:
        assert crane.wait_until_ready(90.0), ws.output(launch)[-3000:]
        assert crane.wait_for_state(('idle',), 60.0), ws.output(launch)[-3000:]
        # no process of the crane has Fast DDS's shared-memory transport, and the CAN process
        # and the simulated drives have no DDS at all
        tree = {p: (_cmdline(p), _threads(p)) for p in _tree(launch.pid)[1:]}
        assert not [cmd for cmd, names in tree.values() if any('shm' in n for n in names)]
        for what in ('can_process', 'simulated_crane'):
            found = [names for cmd, names in tree.values() if what in cmd]
            assert len(found) == 1 and not [n for n in found[0] if n.startswith('dds.')], found
        t0 = time.time()
        storm.start()
        k = 0
        while k < 3 or storm.is_alive() and len(started) < STORM:   # all of the storm, 3 at least
            a, b = (PICK, PLACE) if k % 2 == 0 else (PLACE, PICK)
            assert crane.pick_and_place(a, b, payload_mass=5.0, timeout=60.0), \
                ws.output(launch)[-3000:]
            results.append(crane.wait_until_done(120.0))
            k += 1
        t1 = time.time()
        storm.join(90.0)
    finally:
        stop.set()
        crane.destroy_node()
        rclpy.try_shutdown()
        ws.stop(launch)
        ws.stop(sniffer)
        for h in hogs:
            h.kill()
        ws.close()
    log = ws.output(launch)
    print(f'{len(started)} ros2 commands started during {len(results)} pick-and-places')
    assert [r.status.value for r in results] == ['succeeded'] * len(results), \
        [(r.status, r.message) for r in results]
    assert len(started) == STORM and len(results) >= 3
    assert 'quick stop' not in log and 'heartbeat lost' not in log, log[-3000:]
    frames = [f for f in read_frames(f'{tmp_path}/bus.txt') if t0 <= f[0] <= t1]
    gaps = sync_gaps(frames)
    assert len(gaps) > 0.9 * (t1 - t0) / PERIOD, len(gaps)
    stalls = read_stalls(f'{tmp_path}/stalls.txt')
    stalls = stalls[(stalls[:, 1] >= t0) & (stalls[:, 0] <= t1)]
    longest = (stalls[:, 1] - stalls[:, 0]).max() * 1e3 if len(stalls) else 0.0
    print(f'SYNC gaps over {len(gaps)} periods: p50 {np.median(gaps) * 1e3:.2f} ms, p99 '
          f'{np.percentile(gaps, 99) * 1e3:.2f} ms, max {gaps.max() * 1e3:.2f} ms '
          f'(period {PERIOD * 1e3:.0f} ms); the machine stalled {len(stalls)} times '
          f'(witness processes above the crane), longest {longest:.1f} ms')
    # a gap over two periods only where the machine itself stalled (every process with it)
    assert unexplained_gaps(frames, stalls, 2.0 * PERIOD) == [], (
        unexplained_gaps(frames, stalls, 2.0 * PERIOD), stalls)
