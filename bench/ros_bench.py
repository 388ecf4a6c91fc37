# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Nodes over DDS: a distribute_tensions call against an empty Trigger call; control-loop jitter.

``python -m bench.ros_bench [--quick]``. The statics node, the kinematics node and the Trigger
servers (on rclpy's SingleThreadedExecutor, the baseline, and on its EventsExecutor, the statics
node's) run as separate processes (rmw_fastrtps_cpp); calls are driven by spin_once
(cdpc_ros.client.calls).
The jitter is measured on the kinematics node's motor commands while it moves the payload back and
forth, from their header stamps (taken at the start of each cycle), next to an empty loop of the
same class at the same rate in its own process (bench/witness_loop.py): the machine's floor.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

from cdpc_interfaces.srv import DistributeTensions, MoveTo
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
import numpy as np
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from cdpc_ros.client.launching import NodeProcess, stop_process
from cdpc_ros.client.calls import call, spin_until
from cdpc_ros.paths import config_path as default_config_path


def _calls(node, client, make, n):
    times = np.empty(n)
    for i in range(n):
        req = make(i)
        t0 = time.perf_counter()
        call(node, client, req)
        times[i] = time.perf_counter() - t0
    return times * 1e3


def service_ratio(node, n, log_dir):
    """Time four calls (ms), interleaved in blocks so that drift hits all of them.

    An empty Trigger call (the baseline: rclpy's SingleThreadedExecutor, as ``rclpy.spin``), an
    empty Trigger call to a server on rclpy's EventsExecutor (the statics node's executor), a
    DistributeTensions call to a server that does no work (bench/trigger_server.py --tensions:
    the larger messages alone) and the statics node's distribute_tensions at random poses. Also
    returns the statics node's own handler time (``handler_ms_p50``, ``handler_ms_p99`` of its
    /diagnostics: None if none came).
    """
    here = os.path.dirname(os.path.abspath(__file__))
    servers = [subprocess.Popen([sys.executable, os.path.join(here, 'trigger_server.py'), *flag],
                                stdout=subprocess.PIPE, text=True)
               for flag in ([], ['--events'], ['--tensions'])]
    statics = NodeProcess('statics_node', default_config_path(), [], log_dir=log_dir)
    status = []
    sub = node.create_subscription(DiagnosticArray, '/diagnostics', status.append, 10)
    try:
        for server in servers:
            server.stdout.readline()
        c_trig = node.create_client(Trigger, 'bench/trigger')
        c_trig_events = node.create_client(Trigger, 'bench/trigger_events')
        c_empty = node.create_client(DistributeTensions, 'bench/distribute_tensions')
        c_dt = node.create_client(DistributeTensions, 'cdpc/distribute_tensions')
        for c in (c_trig, c_trig_events, c_empty, c_dt):
            c.wait_for_service(timeout_sec=20)
        rng = np.random.default_rng(1)
        poses = [(rng.uniform(-0.6, 0.6), rng.uniform(1.0, 2.8), rng.uniform(0, 10))
                 for _ in range(n)]

        def request(i):
            return DistributeTensions.Request(x=poses[i][0], y=poses[i][1],
                                              payload_mass=poses[i][2])

        a, v, e, b = [], [], [], []
        k = n // 10
        for block in range(10):
            a.append(_calls(node, c_trig, lambda i: Trigger.Request(), k))
            v.append(_calls(node, c_trig_events, lambda i: Trigger.Request(), k))
            e.append(_calls(node, c_empty, request, k))
            b.append(_calls(node, c_dt, lambda i: request(block * k + i), k))
        del status[:]
        spin_until(node, lambda: _handler_ms(status), 5.0)
        return (np.concatenate(a), np.concatenate(v), np.concatenate(e), np.concatenate(b),
                _handler_ms(status))
    finally:
        node.destroy_subscription(sub)
        statics.stop()
        for server in servers:
            stop_process(server)


def _handler_ms(status):
    """(p50, p99) of the statics node's handler from its /diagnostics messages, or None."""
    for msg in reversed(status):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if 'handler_ms_p50' in values and values['served'] != '0':
                return float(values['handler_ms_p50']), float(values['handler_ms_p99'])
    return None


def machine_stalls(seconds, gap=1e-3, loaded=False):
    """Gaps of at least ``gap`` s in a busy loop that reads the clock (the machine's own stalls).

    A gap is time this process did not run: host steal, kernel work, or (``loaded``: a second
    busy process keeps the other core busy, as the nodes do during the jitter runs) a task that
    took its core. No thread of a node can be on time through one. A gap that the kernel
    counted as the thread's own CPU time (``time.thread_time``) is one where the guest kept the
    thread on its core and the host took the core away (steal the guest did not see).

    Returns
    -------
    count, longest_ms, total_ms, charged
        ``charged``: how many gaps were counted (>= 80 %) as the thread's CPU time.
    """
    other = None
    if loaded:
        other = subprocess.Popen([sys.executable, '-c', 'import time\nt = time.monotonic() + '
                                  f'{seconds + 1.0}\nwhile time.monotonic() < t: pass'])
    try:
        return _stalls(seconds, gap)
    finally:
        if other is not None:
            other.wait()


def _stalls(seconds, gap):
    clock, cpu = time.perf_counter, time.thread_time
    gaps = []
    t_end = clock() + seconds
    last, last_cpu = clock(), cpu()
    while last < t_end:
        now, now_cpu = clock(), cpu()
        if now - last >= gap:
            gaps.append((now - last, now_cpu - last_cpu))
        last, last_cpu = now, now_cpu
    walls = [w for w, _ in gaps]
    charged = sum(1 for w, c in gaps if c >= 0.8 * w)
    return len(gaps), 1e3 * max(walls, default=0.0), 1e3 * sum(walls), charged


def loop_jitter(node, rate, seconds, log_dir):
    """Periods of the kinematics node's commands at rate while it moves for seconds.

    An empty loop at the same rate (bench/witness_loop.py) runs in its own process over the same
    seconds. Returns the command stamps, the number of moves and the witness's cycle starts
    (wall-clock seconds both).
    """
    params = os.path.join(log_dir, f'rate_{int(rate)}.yaml')
    with open(params, 'w', encoding='utf-8') as f:
        f.write(f'kinematics:\n  ros__parameters:\n    control_rate: {rate}\n')
    proc = NodeProcess('kinematics_node', default_config_path(), ['--params-file', params],
                       log_dir=log_dir)
    stamps = []
    sub = node.create_subscription(
        JointState, 'cdpc/motor_commands_planned',
        lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
        QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    mover = node.create_client(MoveTo, 'cdpc/move_to')
    witness = None
    try:
        spin_until(node, lambda: len(stamps) > rate * 2.5, 30.0)   # started from home
        del stamps[:]
        witness = subprocess.Popen([sys.executable, '-m', 'bench.witness_loop', str(rate),
                                    str(seconds)], stdout=subprocess.PIPE, text=True,
                                   cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        t_end = time.monotonic() + seconds
        k = 0
        while time.monotonic() < t_end:
            target = Point(x=0.4 * (-1) ** k, y=1.0 + 0.2 * (k % 2))
            res = call(node, mover, MoveTo.Request(target=target, payload_mass=5.0,
                                                   platform_height=math.nan), timeout=30.0)
            spin_until(node, lambda: False, min(res.duration + 0.2, t_end - time.monotonic()))
            k += 1
        out, _ = witness.communicate(timeout=seconds + 30.0)
        starts = json.loads(out)['starts']
    finally:
        if witness is not None and witness.poll() is None:
            witness.kill()
            witness.wait()
        node.destroy_subscription(sub)
        node.destroy_client(mover)
        proc.stop()
    return np.array(stamps), k, np.array(starts)


def late_periods(stamps, rate):
    """Periods (s) of at least 1.5 nominal, as an array of (start, end) rows."""
    stamps = np.asarray(stamps, dtype=float)
    late = np.diff(stamps) >= 1.5 / rate
    return np.column_stack([stamps[:-1][late], stamps[1:][late]])


def shared_late(node_late, witness_late):
    """How many of the node's late periods overlap a late period of the witness."""
    w = np.asarray(witness_late).reshape(-1, 2)
    return sum(bool(np.any((w[:, 0] < b) & (w[:, 1] > a))) for a, b in node_late)


def missed_cycles(stamps, rate):
    """Cycles lost between the stamps: ``round(period / nominal) - 1`` summed."""
    periods = np.diff(np.asarray(stamps, dtype=float)) * rate
    return int(np.sum(np.maximum(np.round(periods) - 1, 0)))


def main(argv=None):
    """Run the ROS benchmarks and print the table."""
    p = argparse.ArgumentParser()
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    log_dir = os.path.abspath(os.path.join('out', 'bench'))
    os.makedirs(log_dir, exist_ok=True)
    rclpy.init()
    node = rclpy.create_node('cdpc_bench')
    try:
        trig, trig_events, empty, dt, handler = service_ratio(node, 200 if args.quick else 2000,
                                                              log_dir)
        seconds = 5.0 if args.quick else 30.0
        stalls = {loaded: machine_stalls(seconds / 2, loaded=loaded) for loaded in (False, True)}
        jitter = {rate: loop_jitter(node, rate, seconds, log_dir) for rate in (200.0, 500.0)}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print('\n== nodes over DDS (bench/ros_bench.py) ==')
    print(f'empty Trigger call:        p50 {np.median(trig):6.3f} ms  p99 '
          f'{np.percentile(trig, 99):6.3f} ms  (baseline: SingleThreadedExecutor, as rclpy.spin)')
    print(f'  ... on the EventsExecutor: p50 {np.median(trig_events):6.3f} ms  p99 '
          f'{np.percentile(trig_events, 99):6.3f} ms  -> ratio '
          f'{np.median(trig_events) / np.median(trig):4.2f} (the statics node\'s executor)')
    print(f'empty tensions server:     p50 {np.median(empty):6.3f} ms  p99 '
          f'{np.percentile(empty, 99):6.3f} ms  -> ratio '
          f'{np.median(empty) / np.median(trig):4.2f} (its messages, no work)')
    print(f'distribute_tensions call:  p50 {np.median(dt):6.3f} ms  p99 '
          f'{np.percentile(dt, 99):6.3f} ms  -> ratio {np.median(dt) / np.median(trig):4.2f} '
          f'(goal <= 1.5); {np.median(dt) / np.median(trig_events):4.2f} against the Trigger '
          'server on its executor')
    if handler is not None:
        print(f'  its handler inside the statics node (/diagnostics, last 1000 requests): p50 '
              f'{handler[0]:.3f} ms  p99 {handler[1]:.3f} ms')
    for rate, (stamps, moves, witness) in jitter.items():
        nominal = 1e3 / rate
        periods = np.diff(stamps) * 1e3
        dev = np.abs(periods - nominal)
        print(f'control loop {rate:4.0f} Hz, {len(stamps)} cycles, {moves} moves: period '
              f'p50 {np.median(periods):6.3f} ms, jitter p50 {np.median(dev):6.3f} ms p99 '
              f'{np.percentile(dev, 99):6.3f} ms, missed {missed_cycles(stamps, rate)}'
              + ('  (goal at 500 Hz: p99 <= 1 ms, none missed)' if rate == 500 else ''))
        wdev = np.abs(np.diff(witness) * 1e3 - nominal)
        node_late, witness_late = late_periods(stamps, rate), late_periods(witness, rate)
        print(f'  an empty loop beside it (baseline, bench/witness_loop.py): jitter p99 '
              f'{np.percentile(wdev, 99):6.3f} ms, missed {missed_cycles(witness, rate)}; '
              f'{shared_late(node_late, witness_late)} of the node\'s {len(node_late)} late '
              f'periods (>= 1.5 nominal) overlap one of the empty loop\'s {len(witness_late)}')
    for loaded, (count, longest, total, charged) in stalls.items():
        print(f'machine, a busy loop for {seconds / 2:.0f} s, '
              f'{"the other core busy too" if loaded else "the other core idle"}: {count} stalls '
              f'>= 1 ms, longest {longest:.1f} ms, {total:.0f} ms in all; {charged} of them '
              'counted as the loop\'s own CPU time (the host took the core)')


if __name__ == '__main__':
    main()
