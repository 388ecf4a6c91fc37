# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Stamped samples placed on the receiver's clock by the smallest transport delay seen.

Pure logic (no ROS): times are seconds of the receiver's monotonic clock, stamps seconds of
the sender's clock (any epoch: the two clocks need not agree, only run at the same rate).
The motor bridge places motor commands on its clock with it (when the plan meant them), the
kinematics node places measured winch states on its clock (when the drives were sampled): a
message that arrives late, a starved receiver, a burst, keeps its place on the sender's
timeline.
"""

from __future__ import annotations

from collections import deque
import math

__all__ = ['StampClock']


class StampClock:
    """Place stamped messages at ``stamp + offset``, the offset the smallest delay seen.

    The delay of a message is ``arrival - stamp``; the smallest one seen is the transport's
    own (a message that met no queue). The offset falls at once to a smaller delay; it rises
    only to the smallest of the last ``window`` delays when that is more than ``shift`` s
    above it (the sender's clock stepped against the receiver's, or the transport got
    slower), checked every ``check`` messages, so that the timeline never moves while the
    transport is steady.

    Parameters
    ----------
    window : int
        Delays kept to see a lasting rise.
    shift : float
        Rise of the smallest delay (s) that is taken up.
    check : int
        Messages between two checks for a rise.
    """

    def __init__(self, window: int = 400, shift: float = 0.002, check: int = 50):
        if not (window >= 1 and check >= 1 and shift >= 0.0):
            raise ValueError('StampClock needs window >= 1, check >= 1 and shift >= 0')
        self.shift, self.check = float(shift), int(check)
        self.offset = None          # receiver clock - sender's stamp, the smallest seen (s)
        self.stamp = None           # the last stamp placed (s, sender's clock)
        self._delays = deque(maxlen=int(window))
        self._count = 0

    def reset(self) -> None:
        """Forget the stamps and the offset (a new sender, a new stream)."""
        self.offset = self.stamp = None
        self._delays.clear()
        self._count = 0

    def place(self, arrival: float, stamp: float | None) -> float | None:
        """Return when a message stamped ``stamp`` was meant, on the receiver's clock (s).

        None when the stamp cannot be placed (None, 0, not finite, or not after the last one):
        the caller falls back on the arrival, or on its own timeline.
        """
        if not stamp or not math.isfinite(stamp) or \
                (self.stamp is not None and stamp <= self.stamp):
            return None
        self.stamp = stamp
        delay = arrival - stamp
        delays = self._delays
        delays.append(delay)
        self._count += 1
        if self.offset is None or delay < self.offset:
            self.offset = delay
        if len(delays) == delays.maxlen and self._count % self.check == 0:
            low = min(delays)
            if low > self.offset + self.shift:
                self.offset = low
        return stamp + self.offset
