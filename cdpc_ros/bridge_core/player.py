# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""One trajectory played by the motor bridge: its start on the SYNC grid, its planner, its end.

Pure logic (no ROS, no bus): times are seconds of the bridge's monotonic clock. The drive core
(cdpc_ros.bridge_core.core) asks a :class:`Playback` at every SYNC for the targets of the SYNC
scheduled at that time: the trajectory at the whole number of cycles since its start, whatever
the SYNC thread's wake-up jitter, and however late, frozen or far away its sender is. A
playback that must end early (canceled, halted, deactivated, its planner silent for
``planner_timeout``, another commander) hands its last targets and velocities to the command
follower, which brings the winches to a jerk-limited stop from there
(:meth:`cdpc_ros.bridge_core.follower.CommandFollower.take_over`).
"""

from __future__ import annotations

import numpy as np

from cdpc_ros.bridge_core.trajectory import grid_time, WinchTrajectory


class Playback:
    """A trajectory being played (see the module docstring).

    Parameters
    ----------
    ident : str
        Names it in the events (the action goal's id).
    trajectory : WinchTrajectory
    start : float
        When its time 0 is (s, the bridge's monotonic clock): a SYNC's scheduled time.
    cycle : float
        The SYNC period (s).
    planner : str
        The node whose liveliness (cdpc/planner_alive) keeps it playing.
    planner_timeout : float
        Silence of the planner (s) after which it stops.
    now : float
        The time it was accepted (the planner counts as heard then).
    """

    def __init__(self, ident: str, trajectory: WinchTrajectory, start: float, cycle: float,
                 planner: str, planner_timeout: float, now: float):
        self.ident, self.trajectory = ident, trajectory
        self.start, self.cycle = float(start), float(cycle)
        self.planner, self.planner_timeout = planner, float(planner_timeout)
        self.heard = float(now)
        self.t = 0.0                      # trajectory time of the last targets (s)
        n = trajectory.q.shape[1]
        self.q = trajectory.q[0].copy()   # the last targets (rad) and their velocity (rad/s)
        self.v = np.zeros(n)
        self.v_before = np.zeros(n)

    @property
    def duration(self) -> float:
        """Return how long the trajectory lasts, in s."""
        return self.trajectory.duration

    def alive(self, planner: str, now: float) -> None:
        """Take a heartbeat of ``planner`` heard at ``now`` (another node's changes nothing)."""
        if planner == self.planner:
            self.heard = max(self.heard, float(now))

    def silence(self, now: float) -> str:
        """Why the planner counts as gone ('' while it is heard often enough)."""
        quiet = now - self.heard
        if quiet > self.planner_timeout:
            return (f'the planner {self.planner} is silent (no cdpc/planner_alive for '
                    f'{quiet * 1e3:.0f} ms, planner_timeout {self.planner_timeout * 1e3:.0f} ms)')
        return ''

    def targets(self, scheduled: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the SYNC's targets due at ``scheduled`` in rad, and their velocity in rad/s.

        Before the start the first point; the velocity is the change over the last cycle, as the
        drives see it.
        """
        t = grid_time(scheduled, self.start, self.cycle)
        q, _ = self.trajectory.sample(t)
        if t > self.t:
            self.v_before, self.v = self.v, (q - self.q) / max(t - self.t, self.cycle)
        self.t, self.q = t, q
        return q, self.v

    @property
    def finished(self) -> bool:
        """Whether the last targets were the trajectory's end."""
        return self.t >= self.duration

    @property
    def progress(self) -> float:
        """0..1 of the duration played."""
        return min(1.0, self.t / self.duration) if self.duration > 0 else 1.0


__all__ = ['Playback']
