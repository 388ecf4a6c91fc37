# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The benchmarks' jitter metrics and the empty witness loop, on stamps made by hand."""

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np

from bench import ros_bench, witness_loop

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _stamps(rate, n, gaps=()):
    """n stamps at rate Hz (s), shifted later from each (index, seconds) of gaps on."""
    t = np.arange(n) / rate + 1000.0
    for i, extra in gaps:
        t[i:] += extra
    return t


def test_missed_cycles_counts_the_periods_lost_in_each_gap():
    rate = 500.0
    assert ros_bench.missed_cycles(_stamps(rate, 100), rate) == 0
    # a 6 ms period holds two lost cycles, a 3.1 ms one (1.55 periods) rounds to one, a 2.9 ms
    # one (1.45) to none
    stamps = _stamps(rate, 100, [(10, 0.004), (40, 0.0011), (70, 0.0009)])
    assert ros_bench.missed_cycles(stamps, rate) == 3


def test_late_periods_and_their_overlap_with_the_witness():
    rate = 500.0
    node = _stamps(rate, 100, [(10, 0.004), (40, 0.0011), (70, 0.0009)])
    late = ros_bench.late_periods(node, rate)
    assert late.shape == (2, 2)                       # 2.9 ms < 1.5 x 2 ms is not late
    assert np.allclose(late[:, 1] - late[:, 0], [0.006, 0.0031])
    assert np.isclose(late[0, 0], node[9]) and np.isclose(late[1, 1], node[40])
    # a witness late during the first gap only; then one late nowhere near the node's
    witness = np.array([[node[9] + 0.001, node[9] + 0.005], [node[90], node[90] + 0.004]])
    assert ros_bench.shared_late(late, witness) == 1
    assert ros_bench.shared_late(late, witness[1:]) == 0
    assert ros_bench.shared_late(late, np.empty((0, 2))) == 0
    # touching end to start is not an overlap
    assert ros_bench.shared_late(late, [[node[10], node[11]]]) == 0


def test_witness_loop_runs_at_its_rate_and_prints_its_cycles():
    starts = np.array(witness_loop.run(200.0, 0.5))
    assert 80 <= len(starts) <= 102
    assert abs(np.median(np.diff(starts)) - 0.005) < 0.0005
    out = subprocess.run([sys.executable, '-m', 'bench.witness_loop', '100', '0.3'], cwd=ROOT,
                         capture_output=True, text=True, timeout=30, check=True).stdout
    printed = json.loads(out)
    assert printed['rate'] == 100.0
    assert 20 <= len(printed['starts']) <= 32
    assert np.all(np.diff(printed['starts']) > 0)


def test_stall_probe_sees_a_thread_that_holds_the_core_and_tells_it_from_run_time():
    def hog():                                  # pure Python: keeps the GIL for a switch interval
        t_end = time.perf_counter() + 0.3
        while time.perf_counter() < t_end:
            pass

    old = sys.getswitchinterval()
    sys.setswitchinterval(0.005)
    other = threading.Thread(target=hog)
    try:
        other.start()
        count, longest, total, charged = ros_bench._stalls(0.25, 1e-3)
    finally:
        other.join()
        sys.setswitchinterval(old)
    # waiting for the GIL is time the probe's thread did not run, and not its CPU time
    assert count - charged >= 3
    assert 3.0 <= longest <= 250.0 and total >= 3 * 1.0


def test_handler_time_is_read_from_the_statics_diagnostics():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    def status(served, p50, p99):
        return DiagnosticArray(status=[DiagnosticStatus(name='statics: services', values=[
            KeyValue(key='served', value=str(served)), KeyValue(key='handler_ms_p50', value=p50),
            KeyValue(key='handler_ms_p99', value=p99)])])

    other = DiagnosticArray(status=[DiagnosticStatus(name='kinematics: motion', values=[
        KeyValue(key='state', value='idle')])])
    assert ros_bench._handler_ms([]) is None
    assert ros_bench._handler_ms([other, status(0, 'n/a', 'n/a')]) is None
    # the newest status with requests served counts
    msgs = [status(10, '0.200', '0.500'), status(20, '0.091', '0.233'), other]
    assert ros_bench._handler_ms(msgs) == (0.091, 0.233)
