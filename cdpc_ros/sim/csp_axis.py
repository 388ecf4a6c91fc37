# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motion of a simulated CiA 402 servo in cyclic synchronous position mode (CSP).

:class:`CspAxis` is the servo side of :class:`~cdpc_ros.sim.drive.SimulatedDrive`:
it tracks the drive's target (counts) under velocity and acceleration limits, decelerates at the
quick stop deceleration (0x6085) in QUICK STOP ACTIVE, holds on its brake when disabled, faults
on a following error outside its window (0x6065) and sets the torque actual (0x6077, per mille of
rated torque). Either once per SYNC (``_track``) or continuously on a plant's clock between
SYNCs (``continuous``: ``_latch`` at each SYNC, :meth:`CspAxis.advance` in between).

The host class provides the CiA 402 side: ``state``, ``target``, ``od_value(index,
subindex)``, ``_fault(code)`` and a re-entrant ``_lock``.
"""

from __future__ import annotations

from cdpc_ros.canopen_master import cia402 as c

__all__ = ['CspAxis']


class CspAxis:
    """Position, velocity and torque of one servo axis (counts, counts/s, per mille).

    Parameters
    ----------
    position : float
        Initial position actual value (counts).
    max_velocity, max_acceleration : float
        Tracking limits (counts/s, counts/s^2).

    Attributes
    ----------
    position, velocity : float
        Position actual (counts) and velocity actual (counts/s).
    torque : int
        The servo's effort (per mille of rated torque) without a plant; :meth:`torque_actual`
        is what the drive reports.
    torque_source : callable or None
        ``f(drive) -> per mille``: the load of a plant attached; None: the servo's effort,
        proportional to the acceleration demand.
    continuous : bool
        Moved by :meth:`advance` between SYNCs (a real-time plant) rather than once per SYNC.
    """

    def __init__(self, position: float = 0, max_velocity: float = 1e9,
                 max_acceleration: float = 1e12):
        self.max_velocity = float(max_velocity)
        self.max_acceleration = float(max_acceleration)
        self.position = float(position)
        self.velocity = 0.0
        self.torque = 0
        self.torque_source = None
        self.continuous = False
        self._aim = (0.0, 0.0, 0.0)   # (velocity, until, period) of the interpolation
        self._advanced = None      # time of the last advance()

    @property
    def advanced(self):
        """The time (s, monotonic) the drive last moved to, or None."""
        return self._advanced

    def _latch(self, now, dt):
        """Take a SYNC in continuous mode: aim at the target over one period."""
        self.advance(now)
        if dt > 0 and self.state == c.OPERATION_ENABLED and \
                self.od_value(c.MODES_DISPLAY) == c.MODE_CSP:
            self._aim = ((self.target - self.position) / dt, now + dt, dt)
        else:
            self._aim = (0.0, now, 0.0)

    def advance(self, now: float) -> None:
        """Move continuously to ``now`` (continuous mode, a real-time plant attached).

        Between SYNCs the drive interpolates its target linearly over one interpolation period
        (0x60C2), as a CSP drive does on its own clock: its position has no steps however the
        SYNC frames arrive, its velocity and acceleration stay within its limits. Quick stop
        decelerates at 0x6085; disabled, the brake holds. A time at or before the last one it
        moved to (the plant's thread sampling while a SYNC latched a later time) moves nothing:
        the drive's clock never runs back, so no stretch of its motion is counted twice.
        """
        with self._lock:
            last = self._advanced
            if last is not None and now <= last:
                return
            self._advanced = now
            dt = now - last if last is not None else 0.0
            if dt <= 0:
                return
            velocity, until, period = self._aim
            if self.state == c.OPERATION_ENABLED:
                # a SYNC late by up to a period: the drive rides on at the same velocity
                want = velocity if now <= until + period else 0.0
            elif self.state == c.QUICK_STOP_ACTIVE:
                want = 0.0
            else:
                self.velocity = 0.0
                self._update_torque(0.0, dt)
                return
            self._move_toward(want, dt)

    def _track(self, dt):
        """Cyclic synchronous position tracking with velocity and acceleration limits."""
        if dt <= 0:
            return
        if self.state == c.OPERATION_ENABLED and self.od_value(c.MODES_DISPLAY) == c.MODE_CSP:
            want = (self.target - self.position) / dt
        elif self.state == c.QUICK_STOP_ACTIVE:
            want = 0.0
        else:
            self.velocity = 0.0    # brake engaged
            self._update_torque(0.0, dt)
            return
        self._move_toward(want, dt)

    def _move_toward(self, want, dt):
        """Move dt (s) toward velocity want within the limits (quick stop at 0x6085).

        Checks the following error window (0x6065) while enabled and sets the torque actual.
        """
        dec = self.od_value(c.QUICK_STOP_DECELERATION) or self.max_acceleration
        acc = dec if self.state == c.QUICK_STOP_ACTIVE else self.max_acceleration
        dv = max(-acc * dt, min(acc * dt, want - self.velocity))
        self.velocity = max(-self.max_velocity, min(self.max_velocity, self.velocity + dv))
        self.position += self.velocity * dt
        window = self.od_value(c.FOLLOWING_ERROR_WINDOW)
        if self.state == c.OPERATION_ENABLED and window and \
                abs(self.target - self.position) > window:
            self._fault(0x8611)
        self._update_torque(dv / max(acc * dt, 1e-9), dt)

    def _update_torque(self, demand, dt):
        """Set the servo's effort (per mille), proportional to the acceleration demand.

        With a plant attached the torque actual is its load, read when it is sent
        (:meth:`torque_actual`): a real-time plant moves the drive a thousand times a second,
        a TPDO reads it once per SYNC.
        """
        if self.torque_source is None:
            self.torque = int(max(-3000, min(3000, 100.0 * demand)))

    def torque_actual(self) -> int:
        """Torque actual (0x6077, per mille of rated torque): the plant's load, or the effort."""
        if self.torque_source is None:
            return self.torque
        t = round(self.torque_source(self))
        return -32768 if t < -32768 else 32767 if t > 32767 else t
