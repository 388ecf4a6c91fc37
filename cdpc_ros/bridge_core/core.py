# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's drive logic, free of ROS: the drive group, the command follower, the mode.

In the manner of ros2_canopen's ``Motor402``: motor_bridge_node wires parameters, topics, services
and the SYNC loop to a :class:`DriveBridge`; what the drives do is decided here. Modes:

- ``unconfigured`` (no bus), ``inactive`` (drives configured and disabled), ``busy`` (a
  transition runs);
- ``run``: OPERATION ENABLED: a trajectory plays (cdpc_ros.bridge_core.player), or the follower
  holds at the drives or follows the command stream;
- ``halted``: a command was refused or a halt asked for: the follower decelerates and holds
  (``enable`` resumes with a stream that starts at the drives);
- ``quick_stop``: a fault, an emergency stop, a stalled bridge or a bus error: the drives
  quick-stop (``recover`` re-enables them at their position).

Every change of the mode, the follower or its targets holds one lock. Time is
``time.monotonic()``; winch angles are rad, drive positions counts.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import threading
import time

import can
import numpy as np
from numpy.typing import ArrayLike

from cdpc_ros.bridge_core.follower import CommandFollower
from cdpc_ros.bridge_core.follower_limits import FollowerLimits
from cdpc_ros.bridge_core.motion import Motion
from cdpc_ros.bridge_core.supervision import Supervision, winch_states
from cdpc_ros.canopen_master import cia402 as c, sequences
from cdpc_ros.canopen_master.config import drive_counts, DriveConfig, MasterConfig
from cdpc_ros.canopen_master.config import winch_angles
from cdpc_ros.canopen_master.errors import DriveError
from cdpc_ros.canopen_master.master import send_targets, WinchDrives

#: Modes in which the drives are enabled (or quick-stopping).
ENABLED = ('run', 'halted', 'quick_stop')


class DriveBridge:
    """The drives behind the motor bridge (see the module docstring).

    Parameters
    ----------
    log : callable(level, text, every)
        ``level`` is ``'info'``, ``'warning'`` or ``'error'``; a line given ``every`` > 0 (s)
        repeats at most that often (the caller throttles by the line's kind).
    on_state : callable()
        Called after every change of the mode (or of what the state reports).
    publish_states : callable(stamp, q, qd, effort)
        The winch states of a SYNC that every drive answered: stamp (s, wall clock), angles
        (rad), velocities (rad/s, NaN where the drive maps none) and efforts (N m, or None).
    on_trajectory : callable(ident, event, *args), optional
        A trajectory ``started`` (start, s wall clock), or ``ended`` (success, message, seconds
        played).
    """

    def __init__(self, log: Callable[[str, str, float], None], on_state: Callable[[], None],
                 publish_states: Callable[..., None],
                 on_trajectory: Callable[..., None] | None = None):
        self._log, self._on_state, self._publish = log, on_state, publish_states
        self._on_trajectory = on_trajectory or (lambda *args: None)
        self.drives = self.sim = self.motion = self.supervision = None
        self.configs, self.limits = [], None
        self.mode, self.reason = 'unconfigured', 'not configured'
        self.estop, self.cycles = False, 0
        self.emcy_since, self._last_cycle, self._lock = time.monotonic(), None, threading.RLock()

    @property
    def follower(self) -> CommandFollower | None:
        """Return the command follower; None before the drives are enabled."""
        return self.motion.follower if self.motion is not None else None

    @property
    def stalls(self) -> int:
        """SYNC cycles held up by more than half the drives' consumer time of the master."""
        return self.supervision.stalls if self.supervision is not None else 0

    def set_mode(self, mode: str, reason: str) -> None:
        """Change the mode (under the lock) and report the state."""
        with self._lock:
            self.mode, self.reason = mode, reason
        self._on_state()

    # -- configure, enable, stop, goodbye ---------------------------------------------------------
    def open(self, configs: Sequence[DriveConfig], master: MasterConfig,
             limits: FollowerLimits) -> None:
        """Open the bus of the drives of ``configs`` and start the master's heartbeat.

        Raises DriveError, can.CanError or OSError (the caller closes).
        """
        self.configs, self.limits = configs, limits
        self.drives = WinchDrives(configs, master, lambda text: self._log('warning', text, 0.0))
        self.supervision = Supervision(self.drives, self._log, limits.max_velocity, limits.cycle,
                                       master.tpdo_timeout_cycles)
        self.drives.reach = {cfg.node_id: self.supervision.reach(cfg) for cfg in configs}
        self.drives.open()

    def configure(self, simulator: Callable[[Sequence[DriveConfig]], object] | None = None
                  ) -> None:
        """Find every drive and configure it by SDO.

        ``simulator``: a factory of simulated drives for ``configs`` (an object with ``boot()``
        and ``close()``), booted on the bus in this process first (a python-can virtual
        channel).
        """
        if simulator is not None:
            self.sim = simulator(self.configs)
            self.sim.boot()
        self.drives.wait_for_drives()
        self.drives.configure()

    def enable(self, why: str) -> None:
        """OPERATION ENABLED at the present position; the follower holds there."""
        self.set_mode('busy', why)
        if self.motion is not None:
            self.motion.end('the drives were enabled again')
        self.drives.clear_faults()
        held = self.drives.enable()
        with self._lock:
            self.motion = Motion(self.limits, self.to_rad(held), self._on_trajectory, self._log)
            self.emcy_since = time.monotonic()
            self._last_cycle = None
        if self.estop:
            self.quick_stop('emergency stop (cdpc/estop)')
        else:
            self.set_mode('run', why)

    def disable(self, stop_timeout: float = 2.0) -> None:
        """Quick stop, then disable voltage; the heartbeat goes on.

        A trajectory playing is brought to its jerk-limited stop first (at most
        ``stop_timeout`` s).
        """
        if self.stop_trajectory('the bridge was deactivated'):
            deadline = time.monotonic() + stop_timeout
            while self.motion.stopping is not None and time.monotonic() < deadline:
                time.sleep(0.005)
        self.set_mode('busy', 'stopping')
        with self._lock:
            targets = self.counts(self.follower.targets) if self.follower else None
        left = self.drives.quick_stop(targets)
        left += self.drives.disable(targets)
        if left:
            self._log('error', f'drive(s) {sorted(set(left))} did not stop and disable', 0.0)

    def goodbye(self) -> None:
        """Quick stop, disable, clear 0x1016, NMT pre-operational, end the heartbeat.

        The caller then stops its SYNC loop and calls :meth:`close`.
        """
        if self.drives is not None and self.drives.network is not None:
            self.set_mode('busy', 'goodbye')
            targets = self.counts(self.follower.targets) if self.follower else None
            problems = self.drives.goodbye(targets)
            for problem in problems:
                self._log('error', f'goodbye: {problem}', 0.0)
            if not problems:
                self._log('info', 'goodbye: drives quick-stopped, disabled and pre-operational',
                          0.0)

    def close(self) -> None:
        """Close the bus and the simulated drives (no goodbye)."""
        if self.drives is not None:
            self.drives.close()
            self.drives = None
        if self.sim is not None:
            self.sim.close()
            self.sim = None
        self.motion = None

    # -- the SYNC cycle ---------------------------------------------------------------------------
    def cycle(self, now: float | None = None, scheduled: float | None = None) -> None:
        """One SYNC cycle: heartbeat, winch states, the stall rule, faults, RPDOs, SYNC.

        ``now`` (s, monotonic) defaults to the time the cycle holds the lock: a cycle that waited
        for it is late by that wait. ``scheduled``: the time the SYNC was due (the loop's
        schedule, default ``now``): a trajectory is played on that grid.
        """
        drives = self.drives
        if drives is None:
            return
        with drives.bus_lock:
            drives.heartbeat()
        with self._lock:
            if self.mode not in ENABLED or self.follower is None:
                return
            now = time.monotonic() if now is None else now
            late, self._last_cycle = (now - self._last_cycle if self._last_cycle else 0.0), now
            snap = drives.snapshot()
            answered, why, fault = self.supervision.review(snap, late, self.mode,
                                                           self.emcy_since)
            if answered:
                self._publish(answered, *winch_states(self.configs, snap, drives.has_velocity,
                                                      drives.has_torque))
            if why:
                self.quick_stop(why, fault)
                if fault:
                    return
            self.cycles += 1
            if self.mode == 'quick_stop':
                cw, targets, fresh = c.CW_QUICK_STOP, self.follower.targets, True
                sequences.hold_deaf(drives, self._log)
            else:
                targets, fresh, changed = self.motion.targets(
                    now, now if scheduled is None else scheduled)
                if changed:
                    self._on_state()
                cw = c.CW_ENABLE_OPERATION
                if self.follower.halted and self.follower.stopped:
                    cw |= c.CW_HALT_BIT
            send_targets(drives, {n: cw for n in drives.nodes} if fresh else None,
                         self.counts(targets))

    # -- trajectories -----------------------------------------------------------------------------
    def play(self, *args: object, **kwargs: object) -> float:
        """Validate a trajectory whole and play it (:meth:`Motion.play`); its start (wall s)."""
        with self._lock:
            if self.mode != 'run' or self.motion is None:
                raise ValueError(f'the bridge does not accept a trajectory now: {self.mode} '
                                 f'({self.reason})')
            begun = self.motion.play(*args, **kwargs)
        self._on_state()
        return begun

    def stop_trajectory(self, reason: str, ident: str | None = None) -> bool:
        """Bring the trajectory playing to a jerk-limited stop (:meth:`Motion.stop`)."""
        with self._lock:
            stopped = self.motion is not None and self.motion.stop(reason, ident)
        if stopped:
            self._on_state()
        return stopped

    # -- stops ------------------------------------------------------------------------------------
    def quick_stop(self, reason: str, fault: bool = False) -> None:
        """Quick-stop every drive now (not at the next cycle) and latch the mode."""
        with self._lock:
            snap = self.drives.snapshot()
            self.follower.hold(self.to_rad({n: st.position for n, st in snap.items()}))
            self.mode, self.reason = 'quick_stop', reason
            self.motion.end(f'quick stop: {reason}')
            try:
                with self.drives.bus_lock:
                    self.drives.send_cycle({n: c.CW_QUICK_STOP for n in snap},
                                           self.counts(self.follower.targets))
            except can.CanError as err:
                self._log('error', f'quick stop not sent: {err}', 0.0)
        self._log('error' if fault else 'warning', f'quick stop: {reason}', 0.0)
        sequences.hold_deaf(self.drives, self._log)   # those out of OPERATIONAL, by SDO
        self._on_state()

    def halt(self, reason: str) -> bool:
        """Halt the follower (it decelerates, then holds) if it follows; True if it did."""
        with self._lock:
            if self.mode not in ('run', 'halted') or self.follower is None:
                return False
            self.motion.stop(f'halted: {reason}')
            self.follower.halt(reason)
            self._halted(self.follower.halted)
        return True

    def _halted(self, reason):
        self.mode, self.reason = 'halted', reason
        self._log('error', f'halted: {reason}', 1.0)
        self._on_state()

    def set_estop(self, active: bool) -> None:
        """Take the emergency stop: quick stop while enabled; released, recover is needed."""
        if active and not self.estop:
            self.estop = True
            if self.mode in ('run', 'halted'):
                self.quick_stop('emergency stop (cdpc/estop)')
        elif not active:
            self.estop = False
        self._on_state()

    # -- commands ---------------------------------------------------------------------------------
    def on_command(self, now: float, q: Sequence[float], qd: Sequence[float] | None, lost: int,
                   stamp: float | None) -> None:
        """Judge a motor command that arrived (rad, rad/s) and send the targets at once.

        ``lost``: commands lost on the way (DDS sequence numbers); ``stamp``: the sender's (s).
        """
        with self._lock:
            drives = self.drives
            if self.mode != 'run' or self.motion is None or drives is None:
                return
            took = self.motion.command(now, q, qd, lost, stamp)
            if took is None:
                return
            reason, changed, targets = took
            if reason:
                self._halted(reason)
            elif changed:
                self._on_state()
            # the RPDOs go out now; the drives apply them at the next SYNC
            send_targets(drives, {n: c.CW_ENABLE_OPERATION for n in drives.nodes},
                         self.counts(targets), sync=False)

    # -- the services -----------------------------------------------------------------------------
    def resume(self) -> tuple[bool, str]:
        """motor_bridge/enable: follow again a stream that starts at the drives; (ok, message)."""
        with self._lock:
            if self.mode not in ('run', 'halted'):
                return False, (f'stopped ({self.reason}): call motor_bridge/recover'
                               if self.mode == 'quick_stop' else
                               f'not active ({self.mode}): configure and activate the bridge')
            if self.motion.why_busy:
                return False, self.motion.why_busy
            self.follower.reset(self.follower.targets)   # a fresh stream must start here
            self.mode, self.reason = 'run', 'enabled'
        self._on_state()
        return True, 'following motor commands that start at the drives'

    def recover(self) -> tuple[bool, str]:
        """motor_bridge/recover: reconfigure drives that reset, re-enable; (ok, message)."""
        why = (f'not active ({self.mode}): configure and activate' if self.mode not in ENABLED
               else 'emergency stop is still active' if self.estop else '')
        try:
            if not why:
                sequences.reconfigure_reset(self.drives)
                silent = sorted(set(self.drives.nodes) - set(self.drives.alive()))
                why = f'drive(s) {silent} still send no heartbeat' if silent else ''
            if why:
                return False, why
            self.enable('recovered')
        except (DriveError, can.CanError) as err:
            self.quick_stop(f'recovery failed: {err}', fault=True)
            return False, f'recovery failed: {err}'
        return True, 'drives re-enabled at the present position'

    def to_rad(self, counts: Mapping[int, float]) -> np.ndarray:
        """Drive positions by node id (counts) to winch angles (rad), in winch order."""
        return winch_angles(self.configs, counts)

    def counts(self, q: ArrayLike) -> dict[int, int]:
        """Winch angles (rad) to drive positions by node id (counts)."""
        return drive_counts(self.configs, q)


__all__ = ['DriveBridge', 'ENABLED']
