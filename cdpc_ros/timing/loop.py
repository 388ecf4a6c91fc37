# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A fixed-rate loop in its own thread, for the control and SYNC cycles.

An rclpy timer shares the executor with every subscription and service of its node, so a long
request (a plan being checked) or a burst of messages delays it. The loop below runs beside the
executor: it sleeps to absolute deadlines (no drift), counts a cycle as missed when it starts more
than one period late, and skips ahead instead of bursting to catch up.

Long computations that another thread waits for (a plan check) are best given to the loop as an
:class:`IdleJob`: the loop advances it in the time left after each step, so that two busy Python
threads never contend for the GIL (a busy executor thread would delay the loop by milliseconds).
A computation that cannot be cut into short slices (one forward-model solve) goes to a
:class:`LatestWorker` instead: a thread that works on the newest item only.
"""

import collections
import ctypes
import os
import sys
import threading
import time

import numpy as np


def run_to_end(steps):
    """Run a sliced computation (a generator, as an IdleJob's) at once; return its value."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


class IdleJob:
    """A computation run in slices in a PeriodicLoop's idle time; another thread waits for it.

    ``steps`` is a generator: each ``next()`` is one slice, short against the loop period, and
    its return value (``StopIteration.value``) is the job's result.
    """

    def __init__(self, steps):
        self._steps = steps
        self._done = threading.Event()
        self.result = None
        self.error = None

    @property
    def done(self):
        """Whether the job has finished (with a result or an error)."""
        return self._done.is_set()

    def run_until(self, t_end):
        """Advance the job until ``time.monotonic()`` passes t_end; return whether it finished."""
        if self.done:
            return True
        try:
            while time.monotonic() < t_end:
                next(self._steps)
        except StopIteration as stop:
            self.result = stop.value
            self._done.set()
        except Exception as err:  # noqa: B902 - handed to the waiting thread
            self.error = err
            self._done.set()
        return self.done

    def cancel(self, err):
        """Finish the job with err (its waiter raises it)."""
        if not self.done:
            self.error = err
            self._done.set()

    def wait(self, timeout):
        """Return the result, raise the job's error, or TimeoutError after timeout seconds."""
        if not self._done.wait(timeout):
            raise TimeoutError(f'the job did not finish within {timeout} s')
        if self.error is not None:
            raise self.error
        return self.result


_claimed = False     # see claim_process


def claim_process(claimed=True):
    """Declare this process a node's own (or no longer); returns the previous setting.

    In a claimed process a loop granted SCHED_FIFO also raises the other threads of the process
    (to one below its own priority) and locks its memory (:func:`lock_memory`). A Python thread
    that waits for the GIL waits for the thread that holds it; if that thread is preempted by
    another process (a loaded machine), the loop waits with it: measured on two loaded cores,
    SYNC frames 56 ms apart with the loop thread alone at SCHED_FIFO, at most 7.2 ms with the
    whole process. cdpc_ros.ros.spin.run claims the process of a node; a loop in a test's or a
    user's process leaves their threads alone.
    """
    global _claimed
    previous, _claimed = _claimed, bool(claimed)
    return previous


#: mlockall(2) flags: the pages mapped now and later, locked as they are touched.
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4


def lock_memory():
    """Keep the pages this process touches in RAM (``mlockall``); return True if granted.

    A real-time thread that touches a page the kernel has evicted (a library's code, on a machine
    whose page cache is small or busy) waits for the disk inside its cycle: measured here, a
    motor bridge held 320 to 334 ms in ``rcl_publish`` when a ``ros2`` command started beside
    it. Locked on fault, a page is read once and stays; nothing is read ahead. Needs
    CAP_IPC_LOCK or a ``memlock`` limit (``/etc/security/limits.conf``, docs/hardware.md).
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0
    except (AttributeError, OSError):
        return False


def raise_threads(priority, skip=()):
    """Put every thread of this process but ``skip`` (native ids) at SCHED_FIFO priority.

    Threads started later inherit the policy of the thread that starts them. Returns how many
    were raised (0 where the kernel refuses or has no /proc).
    """
    raised = 0
    try:
        tids = [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return 0
    for tid in tids:
        if tid in skip:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(max(1, priority)))
            raised += 1
        except (AttributeError, OSError):
            pass
    return raised


def raise_process(priority):
    """Put every thread of a claimed process at SCHED_FIFO ``priority`` and lock its memory.

    Threads started later inherit the policy. Returns whether it was done (not in a process
    that :func:`claim_process` did not claim, not where the kernel refuses, not for 0).
    """
    if not _claimed or priority <= 0:
        return False
    raised = raise_threads(priority) > 0
    lock_memory()
    return raised


class PeriodicLoop:
    """Call ``step()`` every ``1 / rate`` seconds in a daemon thread until stop()."""

    #: Share of each period after its step that idle jobs may use (the rest absorbs wake-up
    #: latency).
    IDLE_SHARE = 0.6

    #: Share of a period that idle jobs get after every step even when the step left no idle
    #: time (an overloaded machine): a plan check then finishes late, never not at all. On two
    #: cores at a third of their speed the loop's steps ran past IDLE_SHARE every cycle and a
    #: pick-and-place check (0.4 s of work) did not finish within 30 s.
    MIN_JOB_SHARE = 0.1

    def __init__(self, rate, step, name='cdpc-loop', on_error=None, keep=20000, priority=0):
        if not rate > 0:
            raise ValueError(f'loop rate must be > 0 Hz, got {rate}')
        self.period = 1.0 / float(rate)
        self.step = step
        self.on_error = on_error
        self._jobs = collections.deque()
        self.priority = int(priority)
        self.name = name
        self.realtime = None        # after start: whether SCHED_FIFO was granted (None: not asked)
        self.raised_threads = 0     # other threads of the process raised with it (claim_process)
        self.memory_locked = None   # claimed process: whether mlockall was granted (lock_memory)
        self._started = threading.Event()
        self.missed = 0
        self.cycles = 0
        self.scheduled = None       # when the running step was due (s, monotonic)
        self._starts = np.zeros(keep)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    #: GIL switch interval while a loop runs (s). CPython's default, 5 ms, lets another busy
    #: thread (the executor) hold the GIL for up to 5 ms at each of the loop's blocking calls.
    SWITCH_INTERVAL = 0.0002

    def start(self):
        """Start the thread (returns self); shortens the interpreter's GIL switch interval."""
        sys.setswitchinterval(min(sys.getswitchinterval(), self.SWITCH_INTERVAL))
        self._thread.start()
        self._started.wait(1.0)
        return self

    def stop(self, timeout=2.0):
        """Stop after the running step; safe to call from the step itself.

        Jobs not finished are cancelled: their waiters get a RuntimeError.
        """
        self._stop.set()
        if threading.current_thread() is not self._thread and self._thread.is_alive():
            self._thread.join(timeout)
        while self._jobs:
            self._jobs.popleft().cancel(RuntimeError('the loop stopped'))

    def submit(self, job):
        """Queue an IdleJob (returns it); raises RuntimeError if the loop is not running."""
        if self._stop.is_set() or not self._thread.is_alive():
            raise RuntimeError('the loop is not running')
        self._jobs.append(job)
        return job

    def _set_priority(self):
        """Ask for SCHED_FIFO at self.priority for this thread (Linux, CAP_SYS_NICE or rtprio)."""
        if self.priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self.realtime = True
        except (AttributeError, OSError):
            self.realtime = False
            return
        if _claimed:
            self.raised_threads = raise_threads(self.priority - 1, {threading.get_native_id()})
            self.memory_locked = lock_memory()

    def _run(self):
        self._set_priority()
        self._started.set()
        deadline = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now - deadline > self.period:      # late by more than a period: skip ahead
                skipped = int((now - deadline) / self.period)
                self.missed += skipped
                deadline += skipped * self.period
            self._starts[self.cycles % len(self._starts)] = now
            self.cycles += 1
            self.scheduled = deadline
            try:
                self.step()
            except Exception as err:  # noqa: B902 - a failing step must be reported, not lost
                if self.on_error is None:
                    raise
                self.on_error(err)
            deadline += self.period
            if self._jobs:
                self._run_jobs(max(deadline - (1.0 - self.IDLE_SHARE) * self.period,
                                   time.monotonic() + self.MIN_JOB_SHARE * self.period))
            delay = deadline - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)

    def _run_jobs(self, t_end):
        while self._jobs and time.monotonic() < t_end:
            if self._jobs[0].run_until(t_end):
                self._jobs.popleft()

    def periods(self, last=None):
        """Measured start-to-start periods of the kept cycles (s); only the last ones if given."""
        n = min(self.cycles, len(self._starts))
        if last is not None:
            n = min(n, int(last) + 1)
        if n < 2:
            return np.array([])
        end = self.cycles % len(self._starts)
        idx = np.arange(end - n, end) % len(self._starts)
        return np.diff(self._starts[idx])


class LatestWorker:
    """Run ``work(item)`` in a thread of its own on the latest item handed to it.

    For a computation too long to be one slice of a loop's idle time and not worth queuing (the
    payload estimate of the latest winch sample: a forward-model solve of 1 to 6 ms). ``offer()``
    replaces an item not started yet, so the work always starts on the newest one and never
    piles up. Its thread waits between items; with the GIL switch interval of a running
    PeriodicLoop, a loop that wakes while ``work`` runs waits at most that interval for the GIL.
    An exception of ``work`` goes to ``on_error`` (the thread goes on).
    """

    def __init__(self, work, name='cdpc-worker', on_error=None):
        self.work = work
        self.on_error = on_error
        self._item = None
        self._wake = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def offer(self, item):
        """Hand over an item; it replaces the one waiting, if any (returns at once)."""
        with self._wake:
            self._item = item
            self._wake.notify()

    def busy(self):
        """Whether an item waits or is being worked on."""
        return self._item is not None or self._working

    _working = False

    def stop(self, timeout=2.0):
        """Stop after the item being worked on (an item waiting is dropped)."""
        with self._wake:
            self._stop = True
            self._item = None
            self._wake.notify()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _run(self):
        while True:
            with self._wake:
                while self._item is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                item, self._item = self._item, None
                self._working = True
            try:
                self.work(item)
            except Exception as err:  # noqa: B902 - reported, the worker goes on
                if self.on_error is None:
                    raise
                self.on_error(err)
            finally:
                self._working = False
