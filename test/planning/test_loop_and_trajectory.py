# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The fixed-rate loop and the ruckig task-space plans with their limit checks."""

import time

import numpy as np
import pytest

from cdpc_ros.planning import trajectory as tj
from cdpc_ros.timing.loop import IdleJob, LatestWorker, PeriodicLoop
from cdpc_ros.model.kinematics import inverse_kinematics

LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


def test_loop_keeps_its_rate_and_counts_missed_cycles():
    calls = []
    loop = PeriodicLoop(200.0, lambda: calls.append(time.monotonic())).start()
    time.sleep(0.5)
    loop.stop()
    periods = loop.periods()
    assert 90 <= loop.cycles <= 102
    assert abs(np.median(periods) - 0.005) < 0.0005
    slow = PeriodicLoop(100.0, lambda: time.sleep(0.025)).start()   # each step 2.5 periods
    time.sleep(0.3)
    slow.stop()
    assert slow.missed >= 5


def test_loop_priority_is_what_the_kernel_granted():
    import os

    plain = PeriodicLoop(100.0, lambda: None).start()
    asked = PeriodicLoop(100.0, lambda: None, priority=10).start()
    try:
        assert plain.realtime is None
        assert os.sched_getscheduler(plain._thread.native_id) == os.SCHED_OTHER
        policy = os.sched_getscheduler(asked._thread.native_id)
        assert asked.realtime in (True, False)
        assert (policy == os.SCHED_FIFO) == asked.realtime   # the flag tells the truth
        if asked.realtime:
            assert os.sched_getparam(asked._thread.native_id).sched_priority == 10
    finally:
        plain.stop()
        asked.stop()


def test_loop_reports_step_errors():
    errors = []

    def step():
        raise RuntimeError('boom')

    loop = PeriodicLoop(100.0, step, on_error=errors.append).start()
    time.sleep(0.05)
    loop.stop()
    assert errors and str(errors[0]) == 'boom'


def test_idle_jobs_run_in_slices_between_the_loop_steps():
    import threading

    starts, slices = [], []

    def work(n):
        for i in range(n):
            slices.append((time.monotonic(), threading.current_thread().name))
            time.sleep(0.0005)   # one slice: a tenth of the period
            yield i
        return 'checked'

    loop = PeriodicLoop(200.0, lambda: starts.append(time.monotonic()), name='t-loop').start()
    try:
        job = loop.submit(IdleJob(work(200)))     # 0.1 s of work: more than one period
        assert job.wait(5.0) == 'checked'
        failing = loop.submit(IdleJob(iter_then_fail()))
        with pytest.raises(ValueError, match='limit'):
            failing.wait(5.0)
    finally:
        loop.stop()
    assert {name for _, name in slices} == {'t-loop'}
    # spread over many cycles, each slice after a step of the loop
    cycles = {int(np.searchsorted(starts, t)) for t, _ in slices}
    assert min(cycles) >= 1 and len(cycles) >= 10
    with pytest.raises(RuntimeError, match='not running'):
        loop.submit(IdleJob(work(1)))


def test_idle_jobs_advance_when_the_steps_leave_no_idle_time():
    # each step takes longer than the period (an overloaded machine): no cycle has idle time,
    # and a job still gets its minimum share after every step
    def work(n):
        for i in range(n):
            time.sleep(0.0002)
            yield i
        return 'checked'

    loop = PeriodicLoop(200.0, lambda: time.sleep(0.006)).start()
    try:
        job = loop.submit(IdleJob(work(50)))
        assert job.wait(10.0) == 'checked'
    finally:
        loop.stop()
    assert loop.missed > 0      # the steps did overrun: the job ran in no idle time


def test_latest_worker_works_on_the_newest_item_in_its_own_thread():
    import threading

    gate, seen, names, errors = threading.Event(), [], set(), []

    def work(item):
        names.add(threading.current_thread().name)
        if item == 'boom':
            raise ValueError('no equilibrium')
        gate.wait(2.0)
        seen.append(item)

    worker = LatestWorker(work, 'w-test', errors.append)

    def until(condition, timeout=2.0):
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            time.sleep(0.001)

    try:
        worker.offer(0)
        until(lambda: worker._working)
        for i in range(1, 6):           # while 0 is worked on: only the newest is kept
            worker.offer(i)
        assert worker.busy()
        gate.set()
        until(lambda: not worker.busy())
        assert seen == [0, 5] and not worker.busy()
        worker.offer('boom')            # an error is reported and the worker goes on
        until(lambda: errors)
        worker.offer(7)
        until(lambda: seen[-1] == 7)
        assert seen[-1] == 7 and names == {'w-test'}
        assert len(errors) == 1 and isinstance(errors[0], ValueError)
    finally:
        worker.stop()
    assert not worker._thread.is_alive()


def iter_then_fail():
    yield 0
    raise ValueError('a limit is violated')


def test_idle_job_is_cancelled_when_the_loop_stops():
    def forever():
        while True:
            time.sleep(0.001)
            yield

    loop = PeriodicLoop(100.0, lambda: None).start()
    job = loop.submit(IdleJob(forever()))
    time.sleep(0.05)
    assert not job.done
    loop.stop()
    with pytest.raises(RuntimeError, match='stopped'):
        job.wait(1.0)


def test_segment_is_jerk_limited_and_reaches_the_target():
    seg = tj.plan_segment('t', [0.0, 2.4, 1.0], [0.6, 2.4, 0.7], 0.0, LIMITS)
    t = np.linspace(0, seg.duration, 2001)
    pos = np.array([seg.sample(x)[0] for x in t])
    vel = np.array([seg.sample(x)[1] for x in t])
    np.testing.assert_allclose(pos[-1], [0.6, 2.4, 0.7], atol=1e-9)
    assert np.all(np.abs(vel) <= np.array(LIMITS.velocity) + 1e-9)
    acc = np.diff(vel, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(acc) <= np.array(LIMITS.acceleration) * 1.01 + 1e-6)
    jerk = np.diff(acc, axis=0) / np.diff(t)[1:, None]
    assert np.percentile(np.abs(jerk), 99) <= max(LIMITS.jerk) * 1.05


@pytest.mark.parametrize('arrays', [True, False], ids=['in-arrays', 'sample-by-sample'])
def test_sliced_plan_check_equals_the_whole_one(crane, monkeypatch, arrays):
    """Both ways of the check in slices: the arrays yield while they sample the plan (every
    path_check.CHUNK samples and once before the inverse kinematics), the sample-by-sample
    loop every ``chunk`` samples."""
    from cdpc_ros.planning import path_check

    start = inverse_kinematics(crane, (0.0, 1.4), 0.0, 2.4)
    end = inverse_kinematics(crane, (-0.3, 1.2), 2.0, 2.4)
    plan = tj.Plan([tj.plan_segment('move', [0.0, 2.4, start.hoist_length],
                                    [-0.3, 2.4, end.hoist_length], 2.0, LIMITS)])
    whole = tj.check_plan(crane, plan, 0.005, 'exact')
    if not arrays:
        def refuse(*args):
            return None
            yield
        monkeypatch.setattr(tj, 'check_arrays', refuse)
    steps = tj.iter_check_plan(crane, plan, 0.005, 'exact', chunk=7)
    yields = 0
    with pytest.raises(StopIteration) as stop:
        while True:
            next(steps)
            yields += 1
    got = stop.value.value
    assert got.samples == whole.samples
    for name in ('max_winch_velocity', 'min_margin', 'max_tension', 'max_abs_theta'):
        assert getattr(got, name) == pytest.approx(getattr(whole, name), rel=1e-12), name
    assert np.abs(got.plan_samples.q - whole.plan_samples.q).max() < 1e-9
    assert yields == ((whole.samples - 1) // path_check.CHUNK + 1 if arrays
                      else (whole.samples - 1) // 7)


def test_plan_check_passes_and_reports(crane):
    start = inverse_kinematics(crane, (0.0, 1.4), 0.0, 2.4)
    end = inverse_kinematics(crane, (0.4, 1.0), 0.0, 2.4)
    plan = tj.Plan([tj.plan_segment('move', [0.0, 2.4, start.hoist_length],
                                    [0.4, 2.4, end.hoist_length], 0.0, LIMITS)])
    check = tj.check_plan(crane, plan, 0.005, 'exact')
    assert 0 < check.max_winch_velocity < crane.winch_max_velocity
    assert check.min_margin > 0 and check.samples > plan.duration / 0.005


@pytest.mark.parametrize('acceleration, words', [
    (2.0, 'winches.max_velocity'), (20.0, 'winches.max_acceleration'),
])
def test_plan_check_refuses_a_too_fast_plan(crane, acceleration, words):
    """Hoisting at 2 m/s^2 turns the loop strands' winches at 333 rad/s^2 (under 400) up to the
    40 rad/s limit at 0.24 m/s; at 20 m/s^2 they would need 3333 rad/s^2."""
    fast = tj.Limits((5.0, 2.0, 3.0), (acceleration,) * 3, (200.0, 100.0, 200.0))
    start = inverse_kinematics(crane, (0.0, 1.4), 0.0, 2.4)
    plan = tj.Plan([tj.plan_segment('hoist', [0.0, 2.4, start.hoist_length],
                                    [0.0, 2.4, start.hoist_length - 0.6], 0.0, fast)])
    with pytest.raises(ValueError, match=words):
        tj.check_plan(crane, plan, 0.005, 'exact')


def test_plan_check_refuses_leaving_the_workspace(crane):
    start = inverse_kinematics(crane, (0.0, 1.4), 0.0, 2.4)
    plan = tj.Plan([tj.plan_segment('out', [0.0, 2.4, start.hoist_length],
                                    [0.0, 3.2, start.hoist_length], 0.0, LIMITS)])
    with pytest.raises(ValueError, match='out at t ='):
        tj.check_plan(crane, plan, 0.005, 'exact')


def test_bad_limits():
    with pytest.raises(ValueError, match='max_velocity'):
        tj.Limits((0.5, -1.0, 0.1), (1, 1, 1), (1, 1, 1))


def test_limits_too_small_for_ruckig_are_a_clear_error():
    """max_velocity 1e-9: ruckig's result -101, which its Python binding does not name; the
    planner says what the code means and what to check."""
    limits = tj.Limits((1e-9, 1e-9, 1e-9), (1, 1, 1), (1, 1, 1))
    with pytest.raises(ValueError) as err:
        tj.plan_segment('traverse', [0.0, 2.4, 1.0], [0.5, 2.4, 1.0], 0.0, limits)
    text = str(err.value)
    assert text.startswith('cannot plan the traverse segment: the trajectory duration exceeds')
    assert 'ruckig result -101' in text and 'check the trajectory limits' in text


_SHARED = r'''
import os, threading, time
from cdpc_ros.timing import loop as lp
lp.claim_process()
other = threading.Thread(target=time.sleep, args=(2.0,), daemon=True)
other.start()
asked = lp.PeriodicLoop(100.0, lambda: None, priority=10).start()
time.sleep(0.05)
pol = lambda tid: (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
print(repr((asked.realtime, asked.raised_threads, pol(asked._thread.native_id),
            pol(other.native_id), pol(threading.get_native_id()))))
asked.stop()
'''


def test_a_loop_of_a_nodes_own_process_raises_its_other_threads():
    """claim_process (cdpc_ros.ros.spin.run): the other threads one below the loop, its own
    at its."""
    import ast
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, '-c', _SHARED], capture_output=True, text=True,
                         timeout=30, env=dict(os.environ, PYTHONPATH=os.getcwd()))
    assert out.returncode == 0, out.stderr
    realtime, raised, own, other, main = ast.literal_eval(out.stdout.strip())
    if not realtime:
        pytest.skip('SCHED_FIFO not granted here (no CAP_SYS_NICE or rtprio)')
    assert own == (os.SCHED_FIFO, 10)
    assert other == main == (os.SCHED_FIFO, 9)
    assert raised >= 2
