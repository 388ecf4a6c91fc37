# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Whether the winches follow: measured winch angles judged for plausibility and tracking.

:class:`WinchWatch` flags samples no drive could produce; :class:`TrackingCheck` compares the
plausible ones with the trajectory by when they were measured.
"""

import numpy as np

from cdpc_ros.timing.stamps import StampClock


class WinchWatch:
    """Plausibility of measured winch angles: jumps beyond the drives' limits are flagged.

    A sample is implausible when it is not finite or moves from the last plausible one faster
    than ``max_velocity`` allows over the time between their stamps (the bridge's SYNC times,
    plus ``slack`` s), or when its stamp is not later than that one's, or when its stamp is more
    than ``max_ahead`` s ahead of or ``max_age`` s behind the bridge's clock as the stream shows
    it (a stamp in the far future would otherwise make every true sample after it look older;
    one long past is a sample delivered late).

    The bridge's clock is learned from the stream, never assumed to be the receiver's: the two
    hosts' clocks may be seconds apart. ``offset`` is the receiver's clock minus the stamp at
    the quickest delivery seen (a :class:`~cdpc_ros.timing.stamps.StampClock` of the plausible
    samples: it follows a quicker delivery at once, a lastingly slower one after a window). The
    first sample anchors it; a stream that disagrees with the anchor and runs on at the
    receiver's pace for :attr:`REANCHOR` s (the first sample was the odd one, or the bridge's
    clock was stepped) anchors it again, the samples before forgotten.
    """

    #: How old (s) a sample's stamp may be by the bridge's clock (the default max_age).
    MAX_AGE = 2.0
    #: Largest change between two samples (rad) of winches at rest: an encoder count or so;
    #: ``steady`` counts such samples in a row (a stop still decelerating is not at rest).
    STILL = 2e-4
    #: How long (s) a stream at odds with the offset must run before it is the bridge's clock.
    REANCHOR = 0.5

    def __init__(self, max_velocity, slack=0.005, max_ahead=0.5, max_age=MAX_AGE):
        self.max_velocity, self.slack = float(max_velocity), float(slack)
        self.max_ahead, self.max_age = float(max_ahead), float(max_age)
        self.latest = None          # (arrival time, q) of the last plausible sample
        self.stamp = None           # its stamp
        self.run = 0                # plausible samples in a row
        self.steady = 0             # of them, in a row, within STILL of the one before
        self.rejected = 0
        self.reason = ''            # why the last flagged sample was flagged
        self._clock = StampClock()  # the plausible samples' stamps on the receiver's clock
        self._misfit = None         # (clock, stamp) where a stream at odds with it began

    def add(self, stamp, q, now=None, clock=None):
        """Judge a sample stamped ``stamp`` (s), arrived at ``now``; '' if plausible.

        ``clock`` is the receiver's clock at the arrival (s, any epoch: its monotonic clock;
        None: the stamps' time is not checked).
        """
        now = stamp if now is None else now
        q = np.asarray(q, dtype=float)
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            return self._reject(f'winch state {q.tolist()} is not three finite angles')
        if clock is not None:
            why = self._judge_clock(stamp, clock)
            if why:
                return self._reject(why)
        if self.latest is not None:
            dt = stamp - self.stamp
            if dt <= 0:
                return self._reject(f'winch state stamped {dt * 1e3:.1f} ms after the last one')
            reach = self.max_velocity * (dt + self.slack)
            jump = float(np.max(np.abs(q - self.latest[1])))
            if jump > reach:
                # a real drive cannot move that far: flag it, do not solve for it; a run of
                # samples that agree with each other is accepted again
                self.run = self.steady = 0
                return self._reject(f'winch state jumps {jump:.4g} rad in {dt * 1e3:.0f} ms, '
                                    f'more than the winches can move ({reach:.4g} rad at '
                                    'winches.max_velocity)')
        moved = np.inf if self.latest is None else float(np.max(np.abs(q - self.latest[1])))
        self.steady = self.steady + 1 if moved <= self.STILL else 0
        self.latest, self.stamp = (now, q), stamp
        self.run += 1
        if clock is not None:
            self._clock.place(clock, stamp)
        return ''

    @property
    def offset(self):
        """The receiver's clock minus the stamp at the quickest delivery seen (s), or None."""
        return self._clock.offset

    def _judge_clock(self, stamp, clock):
        """Why ``stamp`` is off the bridge's clock as learned ('' if it is not)."""
        if self.offset is None:
            return ''
        off = (clock - stamp) - self.offset     # > 0: later than the quickest delivery
        if -self.max_ahead <= off <= self.max_age:
            self._misfit = None
            return ''
        start = self._misfit
        if start is None or abs((clock - start[0]) - (stamp - start[1])) > self.max_ahead:
            self._misfit = (clock, stamp)       # a stream at odds with the offset begins here
        elif clock - start[0] >= self.REANCHOR:
            self.reset()                        # it is the bridge's clock now
            return ''
        return (f'winch state stamped {-off:+.4g} s from the bridge\'s clock as its stream '
                f'showed it (expected within -{self.max_age:g}..+{self.max_ahead:g} s)')

    def reset(self):
        """Forget the samples and the bridge's clock (a bridge restarted, or refused for long)."""
        self.latest, self.stamp, self.run, self.steady = None, None, 0, 0
        self._clock.reset()
        self._misfit = None

    def _reject(self, reason):
        self.rejected += 1
        self.reason = reason
        return reason


class TrackingCheck:
    """Whether the measured winch angles follow the trajectory (times in s, angles in rad).

    A sample measured at ``at`` is compared with the trajectory's samples over the ``window``
    before it (the drives reach a target through their own following, and trail it by up to
    that long); it is off when every one of them is farther than ``tolerance`` (largest winch).
    Samples off for ``timeout`` of measured time end the motion.

    Parameters
    ----------
    period : float
        The time between two samples of the trajectory.
    tolerance, timeout, window : float
    """

    def __init__(self, period, tolerance=2.0, timeout=0.5, window=0.3):
        self.period = float(period)
        self.tolerance, self.timeout = float(tolerance), float(timeout)
        self.window = window
        self._off_since = None

    @property
    def window(self):
        """How far back (s) from its measurement a sample is compared with the trajectory."""
        return self._window

    @window.setter
    def window(self, seconds):
        seconds = float(seconds)
        if not seconds > 0.0:
            raise ValueError(f'tracking_window must be > 0 s, got {seconds}')
        self._window = seconds

    def rest(self):
        """No motion to judge: the next one starts on time."""
        self._off_since = None

    def judge(self, at, q, reference):
        """Judge a sample q measured at ``at`` against ``reference``; why it ends the motion.

        ``reference``: the trajectory's winch angles of the window before ``at``, shape (k, n).
        Returns '' while the winches follow (or the window holds no sample: measured before the
        motion), else the reason, once they have been off for ``timeout``.
        """
        if not len(reference):
            return ''
        off = float(np.abs(np.asarray(reference) - np.asarray(q, float)).max(axis=1).min())
        if off <= self.tolerance:
            self._off_since = None
            return ''
        if self._off_since is None:
            self._off_since = at
        elif at - self._off_since >= self.timeout:
            return (f'the winches do not follow the trajectory: {off:.3f} rad from every sample '
                    f'of the {self._window * 1e3:.0f} ms before each measurement, for '
                    f'{(at - self._off_since) * 1e3:.0f} ms of measurements (tracking_tolerance '
                    f'{self.tolerance} rad)')
        return ''


def moved_from(held_q, q, tolerance):
    """Return how far (rad) winch angles q are from a pose held, if farther than tolerance.

    0.0 when they are within it or nothing is held (``held_q`` None).
    """
    if held_q is None:
        return 0.0
    drift = float(np.max(np.abs(np.asarray(q, dtype=float) - np.asarray(held_q, dtype=float))))
    return drift if drift > tolerance else 0.0


def staleness(now, latest, limit, bridge_said=''):
    """Why the measured winch angles are stale at ``now`` (s, monotonic), or '' if fresh.

    ``latest``: (arrival time s, angles) of the last winch state, or None; ``limit``: the
    node's winch_state_timeout (s); ``bridge_said``: the bridge's reason while it takes no
    motion, added to the answer.
    """
    if latest is not None and now - latest[0] < limit:
        return ''
    age = 'none yet' if latest is None else f'the last {now - latest[0]:.2f} s old'
    said = f'; the motor bridge: {bridge_said}' if bridge_said else ''
    return f'no fresh winch state ({age}, winch_state_timeout {limit} s){said}'


class Staleness:
    """Judge, cycle by cycle, whether the measured winch angles are stale (:func:`staleness`).

    A cycle that comes long after the one before (``pause`` s: the node itself was stopped or
    starved) restarts the count from then: the states that arrived meanwhile wait in its queue,
    not yet read, and are not stale.
    """

    def __init__(self, pause=0.1):
        self.pause = float(pause)
        self._last = self._awake = None

    def judge(self, now, latest, limit, bridge_said=''):
        """Return :func:`staleness` at ``now`` (s, monotonic) for this cycle."""
        if self._last is None or now - self._last > self.pause:
            self._awake = now
        self._last = now
        if latest is not None:
            latest = (max(latest[0], self._awake), latest[1])
        elif now - self._awake < limit:
            return ''
        return staleness(now, latest, limit, bridge_said)
