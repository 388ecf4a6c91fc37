# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What moves the drives at each SYNC: a trajectory played whole, or the command follower.

Pure logic (no ROS, no bus): times are seconds of the bridge's monotonic clock, angles rad. A
:class:`Motion` owns the command follower (cdpc_ros.bridge_core.follower) and the trajectory
being played (cdpc_ros.bridge_core.player). A trajectory is validated whole before it is taken
(cdpc_ros.bridge_core.trajectory), only while the follower holds at rest and follows no
stream, and always starts at its targets; it ends at its last point (the follower then holds
there), or early with a jerk-limited stop by the follower from its last targets and velocity,
and ends when the winches are at rest. The drive core (cdpc_ros.bridge_core.core) calls it
under its lock.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import math
import time

from numpy.typing import ArrayLike

from cdpc_ros.bridge_core.follower import CommandFollower
from cdpc_ros.bridge_core.follower_limits import FollowerLimits
from cdpc_ros.bridge_core.player import Playback
from cdpc_ros.bridge_core.trajectory import TrajectoryLimits, validate


class Motion:
    """The follower and the trajectory of the drives (see the module docstring).

    Parameters
    ----------
    limits : FollowerLimits
    position : array_like, shape (n,)
        Where the drives hold (rad).
    on_trajectory : callable(ident, event, *args)
        ``started`` (start, s wall clock) or ``ended`` (success, message, seconds played).
    log : callable(level, text, every)
    """

    def __init__(self, limits: FollowerLimits, position: ArrayLike,
                 on_trajectory: Callable[..., None], log: Callable[[str, str, float], None]):
        self.limits = limits
        self.follower = CommandFollower(limits, position)
        self.playback = None        # the trajectory being played
        self.stopping = None        # (ident, message, seconds played, duration) being stopped
        self.grid = None            # the scheduled time of the latest SYNC (monotonic s)
        self._on_trajectory, self._log = on_trajectory, log

    @property
    def busy(self) -> bool:
        """Whether a trajectory plays or is being stopped."""
        return self.playback is not None or self.stopping is not None

    @property
    def why_busy(self) -> str:
        """Why a command stream cannot take over now ('' when no trajectory plays or stops)."""
        if self.playback is not None:
            return 'playing a trajectory: cancel it first'
        if self.stopping is not None:
            return 'a trajectory is still stopping (jerk-limited): enable once the drives hold'
        return ''

    def targets(self, now: float, scheduled: float) -> tuple[object, bool, bool]:
        """(targets, fresh, changed) for the SYNC going out at ``now``, due at ``scheduled``.

        ``fresh``: not sent yet (see CommandFollower.sync); ``changed``: what the bridge reports
        changed (a trajectory ended, the watchdog).
        """
        self.grid = scheduled
        pb = self.playback
        if pb is not None:
            silent = pb.silence(now)
            if silent:
                self.stop(silent)
            else:
                q, _ = pb.targets(scheduled)
                if not pb.finished:
                    return q, True, False
                self.playback = None
                self.follower.reset(q)
                self._on_trajectory(pb.ident, 'ended', True, '', pb.t)
                return q, True, True
        f = self.follower
        watchdog = f.watchdog
        targets, fresh = f.sync(now)
        changed = watchdog != f.watchdog or pb is not None
        if self.stopping is not None and f.stopped:
            ident, message, t, _ = self.stopping
            self.stopping = None
            self._on_trajectory(ident, 'ended', False, message, t)
            changed = True
        return targets, fresh, changed

    def command(self, now: float, q: ArrayLike, qd: ArrayLike | None, lost: int,
                stamp: float | None) -> tuple[str, bool, object] | None:
        """Judge a streamed motor command by the rules of the follower.

        Returns (the halt reason or '', whether what the bridge reports changed, the targets for
        the next SYNC), or None while a trajectory plays: a stream beside it is never followed.
        """
        if self.busy:
            return None
        f = self.follower
        seen = (f.captured, f.waiting, f.watchdog)
        reason = f.on_command(now, q, qd, lost, stamp)
        return reason, seen != (f.captured, f.waiting, f.watchdog), f.next_targets(now)

    def play(self, ident: str, names: Sequence[str], t: ArrayLike, q: ArrayLike,
             qd: ArrayLike, start: float, planner: str, planner_timeout: float,
             start_tolerance: float = 1e-3) -> float:
        """Validate a trajectory whole and take it; returns its start (s, wall clock).

        ``start``: 0 to start at the next SYNC, else a wall-clock time within 0.5 s of this
        one's; once a SYNC has gone out, the start is the first SYNC scheduled at or after it, so
        that every SYNC plays a whole number of cycles of the trajectory. Raises ValueError with
        the reason it is refused (nothing moves then).
        """
        f = self.follower
        if self.busy:
            raise ValueError('the bridge is playing (or stopping) another trajectory')
        if f.captured:
            raise ValueError('the bridge follows a command stream on cdpc/motor_commands')
        if not f.stopped:
            raise ValueError('the drives are still stopping')
        lim = self.limits
        traj = validate(names, t, q, qd, TrajectoryLimits(
            lim.min_angle, lim.max_angle, lim.max_velocity, lim.max_acceleration, lim.cycle,
            start_tolerance), f.targets)
        now, wall = time.monotonic(), time.time()
        if start and abs(start - wall) > 0.5:
            raise ValueError(f'the start time is {start - wall:+.3f} s from the bridge\'s clock '
                             '(more than 0.5 s: are the hosts\' clocks synchronised?)')
        at = now + lim.cycle if not start else now + (start - wall)
        if self.grid is not None:     # on a SYNC: its first point goes out whole
            at = self.grid + max(0, math.ceil((at - self.grid) / lim.cycle - 1e-6)) * lim.cycle
        self.playback = Playback(ident, traj, at, lim.cycle, planner, planner_timeout, now)
        begun = wall + (at - now)
        self._on_trajectory(ident, 'started', begun)
        return begun

    def stop(self, reason: str, ident: str | None = None) -> bool:
        """Bring the trajectory playing (``ident``, or any) to a jerk-limited stop.

        True if one was playing; it ends, not successful, with ``reason`` once the winches are
        at rest.
        """
        pb = self.playback
        if pb is None or (ident is not None and pb.ident != ident):
            return False
        self.playback = None
        self.follower.take_over(pb.q, pb.v, pb.v_before)
        self.stopping = (pb.ident, reason, pb.t, pb.duration)
        self._log('warning', f'trajectory {pb.ident} stopping: {reason}', 0.0)
        return True

    def alive(self, planner: str, now: float) -> None:
        """Take a heartbeat of the planner ``planner`` heard at ``now``."""
        if self.playback is not None:
            self.playback.alive(planner, now)

    def end(self, message: str) -> None:
        """End a trajectory at once, not successful (a quick stop, a new enable)."""
        pb, stopping = self.playback, self.stopping
        self.playback = self.stopping = None
        if pb is not None:
            self._on_trajectory(pb.ident, 'ended', False, message, pb.t)
        elif stopping is not None:
            self._on_trajectory(stopping[0], 'ended', False, f'{stopping[1]}; {message}',
                                stopping[2])


__all__ = ['Motion']
