# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The command follower's view of the command stream: what it asked, when, and where it is now.

Pure logic (no ROS, no threads): times are seconds of the bridge's own monotonic clock, stamps
seconds of the sender's clock, angles rad. :class:`CommandStream` keeps the last accepted
commands, counts the commands the stream sent (lost ones included, by their DDS sequence
numbers), estimates the stream's period from their arrivals, places each command on the
bridge's clock (the *command clock*, ``tau``), and carries the last one on to a SYNC's time
(:meth:`CommandStream.aim`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
import math

from cdpc_ros.timing.stamps import StampClock
from cdpc_ros.bridge_core.follower_limits import FollowerLimits

__all__ = ['CommandStream']


class CommandStream:
    """The commands of one stream, placed on the bridge's clock.

    Parameters
    ----------
    limits : FollowerLimits
        ``extrapolation`` (how long a late command is carried on, s), ``cycle`` and
        ``max_velocity`` are used.

    Attributes
    ----------
    command : tuple or None
        ``(arrival time, q, qd or None)`` of the last accepted command.
    previous_q, previous_qd : list of float or None
        The accepted command before it, and its velocity field.
    period : float or None
        Mean time between the commands the stream sent (s), None before two arrived.
    tau : float
        The command clock of the last command (s, bridge clock).
    previous_tau : float or None
        The command clock of the command before it.
    sent : int
        Commands the stream sent (lost ones included).
    """

    #: Commands whose arrival times give the stream's period (their mean spacing).
    STREAM_SAMPLES = 64
    #: How fast the command clock follows the arrivals (per command), without stamps.
    CLOCK_GAIN = 0.02
    #: Commands whose delays (arrival - stamp) are kept to see a lasting rise of the delay.
    OFFSET_WINDOW = 400
    #: A rise of the smallest delay over the window by more than this (s) is taken up (the
    #: sender's clock stepped against the bridge's, or the network got slower); a smaller one
    #: is not, so that the timeline never moves while the transport is steady.
    OFFSET_SHIFT = 0.002
    #: Commands kept for the jitter buffer (``command_delay``): more than it holds at 500 Hz.
    BUFFER = 256

    def __init__(self, limits: FollowerLimits):
        self.limits = limits
        self.extrapolation = float(limits.extrapolation)
        self.command = None
        self.previous_q = None
        self.previous_qd = None
        self.period = None
        self.tau = 0.0
        self.previous_tau = None
        self.sent = 0
        self._clock = StampClock(self.OFFSET_WINDOW, self.OFFSET_SHIFT)
        self._buffer = deque(maxlen=self.BUFFER)    # (tau, q, qd) of the last commands
        self._by_stamp = False                      # the last command was placed by its stamp
        self._arrivals = deque(maxlen=self.STREAM_SAMPLES + 1)
        self._sent_at = deque(maxlen=self.STREAM_SAMPLES + 1)   # commands sent, at each arrival

    def arrival_gap(self) -> float:
        """Time between the last two arrivals (s); inf before two."""
        a = self._arrivals
        return a[-1] - a[-2] if len(a) >= 2 else math.inf

    def arrive(self, now: float, lost: int = 0, stamp: float | None = None) -> float:
        """Count a command that arrived at ``now`` and return its command clock (s).

        Parameters
        ----------
        now : float
            Arrival time (s, bridge clock).
        lost : int
            Commands the sender published since the last one that never arrived: each stands
            for one more stream period.
        stamp : float, optional
            The command's header stamp (s, the sender's clock); see :meth:`place`.
        """
        lost = max(int(lost), 0)
        self._arrivals.append(now)
        self.sent += 1 + lost
        if len(self._arrivals) >= 2:
            # the mean over the window: bunched arrivals cancel out (a median would not)
            a = self._arrivals
            self.period = (a[-1] - a[0]) / max(self.sent - self._sent_at[0], 1)
        self._sent_at.append(self.sent)
        self.previous_tau = self.tau if self.command is not None else None
        self.tau = self.place(now, lost, stamp)
        return self.tau

    def accept(self, now: float, q: Sequence[float], qd: Sequence[float] | None = None,
               lost: int = 0, stamp: float | None = None) -> None:
        """Take a command the follower accepted (``q`` rad, ``qd`` rad/s or None) at ``now``."""
        if self.command is not None:
            self.previous_q, self.previous_qd = self.command[1], self.command[2]
        self.arrive(now, lost, stamp)
        self.command = (now, list(q), None if qd is None else list(qd))
        if self.limits.command_delay > 0.0:     # the jitter buffer, stamped commands only
            buf = self._buffer
            if not self._by_stamp or (buf and self.tau <= buf[-1][0]):
                buf.clear()
            if self._by_stamp:
                buf.append((self.tau, self.command[1], self.command[2]))

    def place(self, now: float, lost: int, stamp: float | None = None) -> float:
        """Return when the stream meant this command, on the bridge's clock (the command clock).

        With increasing stamps: ``stamp + offset``, the offset the smallest ``now - stamp`` seen
        (:class:`~cdpc_ros.timing.stamps.StampClock`: it falls at once to a smaller one; it rises
        only to the smallest of the last OFFSET_WINDOW when that is more than OFFSET_SHIFT above
        it). ``command_delay`` later still (the jitter buffer, see :meth:`aim`). A command that
        arrives late (a busy executor, a delayed network) keeps its place on the plan's timeline,
        so the drives follow the plan's time exactly, however the arrivals jitter: a timeline that
        wobbles with the arrivals would move the payload unevenly and set it swinging.

        Without them (0, None, not finite or not increasing): one stream period after the last
        command's (more for lost ones), pulled a fiftieth of the way to the arrival, at most one
        period after it; restarted at the arrival after a pause longer than the extrapolation.
        """
        placed = self._clock.place(now, stamp)
        self._by_stamp = placed is not None
        if placed is not None:
            return placed + self.limits.command_delay
        period = self.period
        if self.command is None or period is None or \
                now - self.tau > self.extrapolation + 2.0 * period * (1 + lost):
            return now
        tau = self.tau + period * (1 + max(int(lost), 0))
        tau += self.CLOCK_GAIN * (now - tau)
        return min(tau, now + period)

    def aim(self, now: float) -> tuple[list[float], list[float]]:
        """Where the command is (rad) and how fast it moves (rad/s) at a SYNC at ``now``.

        The command carried from its time on the command clock to ``now`` at its velocity (and
        braking, to rest, if it was braking), for at most ``extrapolation`` s; beyond that, and
        without a velocity field, it is a point to stop on. With ``command_delay`` the last
        stamped command is still ahead of ``now`` while the stream is on time: the aim is then
        between the buffered commands around ``now`` (:meth:`_buffered`).
        """
        t, q, qd = self.command
        if self.tau > now and self.limits.command_delay > 0.0:
            buffered = self._buffered(now)
            if buffered is not None:
                return buffered
        period = max(self.period or 0.0, self.limits.cycle)
        age = now - self.tau          # since the stream meant it (the command clock)
        vf = self.feed_forward(now)
        if qd is None:                # no velocity field: no deceleration known, no extrapolation
            return q, (vf if now - t <= period else [0.0] * len(q))
        if age <= 0.0:
            return q, vf
        horizon = self.limits.extrapolation
        ahead = min(age, horizon)
        # a commander that was braking is carried on braking, to rest and never beyond: its
        # deceleration from the last two velocity fields
        prev = self.previous_qd
        # the time between the last two commands on the command clock (their stamps' spacing
        # where they have stamps): their arrivals' spacing jitters with the transport
        gap = max(self.tau - self.previous_tau, 1e-3) if self.previous_tau is not None \
            else period
        aim, vel = [], []
        for i, (qi, wi) in enumerate(zip(q, vf)):
            ai = (wi - prev[i]) / gap if prev is not None else 0.0
            if wi * ai < 0:
                tau = min(ahead, -wi / ai)
                aim.append(qi + wi * tau + 0.5 * ai * tau * tau)
                vel.append(wi + ai * tau)
            else:
                aim.append(qi + wi * ahead)
                vel.append(wi)
        if age > horizon + period:
            vel = [0.0] * len(q)    # the stream paused: stop where it was going
        return aim, vel

    def _buffered(self, now):
        """Where the buffered commands are at ``now`` (rad, rad/s), or None (no command before).

        Between the last command placed at or before ``now`` and the next one: a cubic Hermite
        curve through both positions and velocity fields (a straight line where one has none);
        before the first buffered command, at rest on it. Commands a few periods apart (a
        sender that missed cycles and skipped ahead: its commands are still samples of one
        plan) are joined by the same curve. Two commands farther apart than the watchdog's
        ``command_timeout`` (and than ``extrapolation`` + one period), a pause of the stream or
        a stamp far ahead, are not: None, and :meth:`aim` goes on as without the buffer. Taking
        the later one at once there would run the drives ahead of the plan by up to
        ``command_delay``, into the winch limits.
        """
        buf = self._buffer
        if not buf or buf[-1][0] <= now:
            return None
        k = len(buf) - 1
        while k > 0 and buf[k - 1][0] > now:
            k -= 1
        if k == 0:
            return list(buf[0][1]), [0.0] * len(buf[0][1])
        (ta, qa, va), (tb, qb, vb) = buf[k - 1], buf[k]
        h = tb - ta
        lim = self.limits
        if h > max(lim.command_timeout, lim.extrapolation + max(self.period or 0.0, lim.cycle)):
            return None     # a pause of the stream (or a stamp far ahead): not one curve
        s = (now - ta) / h
        vmax = self.limits.max_velocity
        if va is None or vb is None:
            return ([a + s * (b - a) for a, b in zip(qa, qb)],
                    [min(max((b - a) / h, -vmax), vmax) for a, b in zip(qa, qb)])
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        pos = [h00 * a + h10 * h * wa + h01 * b + h11 * h * wb
               for a, wa, b, wb in zip(qa, va, qb, vb)]
        vel = [min(max((d00 * a + d01 * b) / h + d10 * wa + d11 * wb, -vmax), vmax)
               for a, wa, b, wb in zip(qa, va, qb, vb)]
        return pos, vel

    def feed_forward(self, now: float) -> list[float]:
        """Velocity at which the command moves (rad/s): the velocity field, or the stream's."""
        t, q, qd = self.command
        period = self.period
        n = len(q)
        if period is None:
            return [0.0] * n
        if qd is None:
            # from the positions: over the time between the two arrivals, or the stream's
            # period when they came closer (a burst)
            if self.previous_q is None:
                return [0.0] * n
            gap = max(self.arrival_gap(), period, 1e-3)
            qd = [(a - b) / gap for a, b in zip(q, self.previous_q)]
        v = self.limits.max_velocity
        return [min(max(w, -v), v) for w in qd]
