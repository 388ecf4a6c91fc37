# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""How late the simulated crane itself ran: its drives' SYNC handling and its plant's advances.

A run measured on the simulated crane is only as good as the simulation kept time. Two figures
say whether it did, in the simulation's own time base:

- a SYNC's *handling delay*: from the frame's arrival (its kernel receive stamp, in
  ``time.monotonic()``) to the moment this process handled it; past half a CSP cycle the drives
  latched their targets late;
- the plant's *advance gap*: the time between two real-time advances of the plant; past one CSP
  cycle the drives' motion reached the plant later than the next SYNC.
"""

from __future__ import annotations

import threading


class SimTiming:
    """Counts of late SYNC handling and late plant advances since the last :meth:`report`."""

    def __init__(self):
        self._lock = threading.Lock()
        self._zero()

    def _zero(self):
        self.syncs = 0              # SYNC frames handled
        self.syncs_late = 0         # ... more than half a CSP cycle after they arrived
        self.sync_delay_max = 0.0   # the longest handling delay (s)
        self.advances = 0           # real-time advances of the plant
        self.advances_late = 0      # ... more than one CSP cycle after the one before
        self.gap_max = 0.0          # the longest time between two advances (s)

    def sync(self, arrived: float, handled: float, cycle: float) -> None:
        """Count a SYNC that ``arrived`` and was ``handled`` (monotonic s); ``cycle`` (s)."""
        delay = max(handled - arrived, 0.0)
        with self._lock:
            self.syncs += 1
            self.sync_delay_max = max(self.sync_delay_max, delay)
            if delay > 0.5 * cycle:
                self.syncs_late += 1

    def advance(self, gap: float, cycle: float) -> None:
        """Count a plant advance ``gap`` s after the one before; ``cycle``: the CSP cycle (s)."""
        with self._lock:
            self.advances += 1
            self.gap_max = max(self.gap_max, gap)
            if gap > cycle:
                self.advances_late += 1

    def report(self, reset: bool = True) -> dict:
        """Return the counts (delays in ms) since the last reset; reset them if ``reset``."""
        with self._lock:
            out = {'syncs': self.syncs, 'syncs_late': self.syncs_late,
                   'sync_delay_max_ms': self.sync_delay_max * 1e3,
                   'advances': self.advances, 'advances_late': self.advances_late,
                   'advance_gap_max_ms': self.gap_max * 1e3}
            if reset:
                self._zero()
        return out


__all__ = ['SimTiming']
