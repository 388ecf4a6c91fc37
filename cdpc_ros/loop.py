# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A fixed-rate loop in its own thread, for the control and SYNC cycles.

An rclpy timer shares the executor with every subscription and service of its node, so a long
request (a plan being checked) or a burst of messages delays it. The loop below runs beside the
executor: it sleeps to absolute deadlines (no drift), counts a cycle as missed when it starts more
than one period late, and skips ahead instead of bursting to catch up.
"""

import sys
import threading
import time

import numpy as np


class PeriodicLoop:
    """Call ``step()`` every ``1 / rate`` seconds in a daemon thread until stop()."""

    def __init__(self, rate, step, name='cdpc-loop', on_error=None, keep=20000):
        if not rate > 0:
            raise ValueError(f'loop rate must be > 0 Hz, got {rate}')
        self.period = 1.0 / float(rate)
        self.step = step
        self.on_error = on_error
        self.missed = 0
        self.cycles = 0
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
        return self

    def stop(self, timeout=2.0):
        """Stop after the running step; safe to call from the step itself."""
        self._stop.set()
        if threading.current_thread() is not self._thread and self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self):
        deadline = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now - deadline > self.period:      # late by more than a period: skip ahead
                skipped = int((now - deadline) / self.period)
                self.missed += skipped
                deadline += skipped * self.period
            self._starts[self.cycles % len(self._starts)] = now
            self.cycles += 1
            try:
                self.step()
            except Exception as err:  # noqa: B902 - a failing step must be reported, not lost
                if self.on_error is None:
                    raise
                self.on_error(err)
            deadline += self.period
            delay = deadline - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)

    def periods(self):
        """Measured start-to-start periods of the kept cycles (s)."""
        n = min(self.cycles, len(self._starts))
        if n < 2:
            return np.array([])
        k = self.cycles % len(self._starts)
        starts = np.concatenate([self._starts[k:n], self._starts[:k]]) if n == len(
            self._starts) else self._starts[:n]
        return np.diff(starts)
