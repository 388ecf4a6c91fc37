# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Which SYNC a synchronous TPDO answered, from the frame's own receive time.

A drive answers a SYNC with its TPDOs within the SYNC period (CiA 301, transmission type 1), so
on the wire a TPDO answers the last SYNC before it. The master's receive thread may handle the
frame later than that (a busy machine, the GIL): labelled with "the last SYNC sent" when it is
handled, a TPDO that waited past the next SYNC is taken for that SYNC's answer, and a state
published from it mixes two cycles. python-can stamps every received frame with the wall clock
of its arrival (the kernel's receive time on socketcan and udp_multicast, the send time on
virtual); :class:`SyncHistory` keeps the recent SYNCs' send times and labels a frame with the
last one sent before it arrived.

Times are wall clock (``time.time()``), s.
"""

from __future__ import annotations

import bisect
import collections
import math

#: Frames stamped more than this before the handling time, or after it, are not trusted (s):
#: an interface whose stamps are not the wall clock (a device's own counter) falls back to the
#: last SYNC sent.
TRUSTED_AGE = 1.0


class SyncHistory:
    """The send times of the last ``keep`` SYNC frames, to label the TPDOs that answer them.

    Not thread-safe: the master calls it under its state lock.
    """

    def __init__(self, keep: int = 64):
        self._stamps = collections.deque(maxlen=int(keep))

    @property
    def last(self) -> float:
        """Send time of the last SYNC (s, wall clock), 0.0 before the first."""
        return self._stamps[-1] if self._stamps else 0.0

    def sent(self, stamp: float) -> None:
        """Record a SYNC about to go out at ``stamp`` (taken before the frame is sent)."""
        if self._stamps and stamp <= self._stamps[-1]:
            stamp = self._stamps[-1] + 1e-9     # a clock step back keeps the order
        self._stamps.append(stamp)

    def unsent(self) -> None:
        """Forget the last SYNC recorded: the bus refused the frame."""
        if self._stamps:
            self._stamps.pop()

    def unanswered(self, answered: float, due: float = math.inf) -> int:
        """Return how many SYNCs kept were sent after ``answered`` and by ``due`` (s, wall).

        All of those sent by ``due`` for ``answered`` 0.0. ``due``: SYNCs sent after it are not
        counted (their answers may still be on the way).
        """
        stamps = self._stamps
        return max(0, bisect.bisect_right(stamps, due) - bisect.bisect_right(stamps, answered))

    def label(self, received: float | None, now: float) -> tuple[float, float]:
        """Return (the SYNC a frame received at ``received`` answers, the SYNC before it).

        Parameters
        ----------
        received : float or None
            The frame's receive stamp (s, wall clock); None or 0 when the interface gives none.
        now : float
            The wall clock when the frame is handled (s).

        Returns
        -------
        (float, float)
            Send times (s); 0.0 for "none": a frame received before every SYNC kept (or before
            the first) answers none, and the first SYNC kept has no known predecessor. An
            untrusted stamp (see TRUSTED_AGE) labels the frame with the last SYNC sent.
        """
        stamps = self._stamps
        if not stamps:
            return 0.0, 0.0
        if not received or not 0.0 <= now - received < TRUSTED_AGE:
            i = len(stamps)
        else:
            i = bisect.bisect_right(stamps, received)
        if i == 0:
            return 0.0, 0.0
        return stamps[i - 1], stamps[i - 2] if i >= 2 else 0.0


__all__ = ['SyncHistory', 'TRUSTED_AGE']
