# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Still poses found in a recording: the crane at rest, averaged over whole swing periods.

A person can drive the crane through poses by hand (any commander) while a bag records it;
:func:`still_windows` finds where the winches stood still long enough, and :func:`average`
makes each such stretch a pose: the winch angles, the tensions, the instrument's view of the
marker and of the platform averaged over the last whole swing periods of the payload in it (a
payload that swings after the winches stop averages out over whole periods: nothing need still
it). Pure: the series come as arrays, their times in seconds on one clock.
"""

from dataclasses import dataclass
import math

import numpy as np

#: Winch angles that stay within this of a stretch's first sample are at rest (rad).
STILL = 2e-3
#: A winch turning faster than this is moving (rad/s): 0.1 mm/s of cable on a 5 cm drum.
STILL_VELOCITY = 2e-3
#: Time the platform needs after the winches stop before a pose is averaged (s): the cables'
#: own oscillation (tens of Hz) is gone by then, the payload's swing is averaged out.
SETTLE = 0.5


@dataclass(frozen=True)
class Series:
    """A recorded signal: sample times (s, shape (n,)) and values (shape (n, k))."""

    t: np.ndarray
    v: np.ndarray

    @classmethod
    def of(cls, t, v):
        """Build a Series from sequences, in time order, values as rows."""
        t = np.asarray(t, float)
        v = np.asarray(v, float).reshape(len(t), -1)
        order = np.argsort(t, kind='stable')
        return cls(t[order], v[order])

    def within(self, lo, hi):
        """Return the values sampled in (lo, hi] (shape (m, k)).

        Open at its start: samples of a periodic signal over whole periods cover each phase
        once, not its first twice.
        """
        return self.v[(self.t > lo) & (self.t <= hi)]


def still_windows(angles: Series, min_length: float, still: float = STILL,
                  velocities: Series | None = None) -> list:
    """Return the stretches (start s, end s) in which the winches stood still.

    A stretch begins at a sample and holds every later sample within ``still`` (rad, each
    winch) of it; where the drives' velocities were recorded (``velocities``, sampled with the
    angles), no sample of it has a winch faster than :data:`STILL_VELOCITY`: a motion's first
    and last samples, still within ``still`` of the rest, are left out. Those at least
    ``min_length`` long are returned, in time order.
    """
    n = len(angles.t)
    moving = np.zeros(n, bool) if velocities is None else \
        np.max(np.abs(velocities.v), axis=1) > STILL_VELOCITY
    out, i = [], 0
    while i < n:
        if moving[i]:
            i += 1
            continue
        j = _first_moved(angles.v, moving, i, still)
        if angles.t[j - 1] - angles.t[i] >= min_length:
            out.append((float(angles.t[i]), float(angles.t[j - 1])))
        i = max(j, i + 1)
    return out


def _first_moved(v, moving, i, still, chunk=256):
    """Index of the first sample after ``i`` that moved (len(v): none)."""
    for k in range(i + 1, len(v), chunk):
        moved = np.flatnonzero((np.max(np.abs(v[k:k + chunk] - v[i]), axis=1) > still)
                               | moving[k:k + chunk])
        if len(moved):
            return k + int(moved[0])
    return len(v)


def average_window(start: float, end: float, period: float, settle: float = SETTLE):
    """Return the part of a still stretch to average: its last whole swing periods, or None.

    ``period``: the payload's swing period there (s). None if, after ``settle``, not one whole
    period is left.
    """
    periods = math.floor((end - start - settle) / period) if period > 0 else 0
    if periods < 1:
        return None
    return end - periods * period, end


def average(window, angles: Series, marker: Series, efforts: Series | None = None,
            platform: Series | None = None):
    """Return the means over ``window`` of each series: (angles, marker, efforts, platform).

    ``efforts`` and ``platform`` are None where not recorded (or not sampled in the window).

    Raises
    ------
    ValueError
        If the winch angles or the marker have no sample in the window.
    """
    lo, hi = window
    q, seen = angles.within(lo, hi), marker.within(lo, hi)
    if not len(q):
        raise ValueError(f'no winch state between {lo:.2f} and {hi:.2f} s')
    if not len(seen):
        raise ValueError(f'the instrument saw nothing between {lo:.2f} and {hi:.2f} s')

    def mean(s):
        if s is None:
            return None
        v = s.within(lo, hi)
        return v.mean(axis=0) if len(v) else None

    return q.mean(axis=0), seen.mean(axis=0), mean(efforts), mean(platform)


def value_at(series: Series, when: float):
    """Return the last value of ``series`` at or before ``when`` (a latched topic), or None."""
    k = np.searchsorted(series.t, when, side='right') - 1
    return None if k < 0 else series.v[k]


__all__ = ['average', 'average_window', 'SETTLE', 'Series', 'STILL', 'STILL_VELOCITY',
           'still_windows',
           'value_at']
