# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the master knows of one drive (:class:`DriveState`), from the CAN receive thread."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import threading
import time

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.pdo import PdoLayout
from cdpc_ros.canopen_master.sync_history import SyncHistory

#: The DriveState field of each object a TPDO may map.
TPDO_FIELDS = {c.STATUSWORD: 'statusword', c.POSITION_ACTUAL: 'position',
               c.VELOCITY_ACTUAL: 'velocity', c.TORQUE_ACTUAL: 'torque'}


@dataclass
class DriveState:
    """What the master knows of one drive; updated from the CAN receive thread."""

    statusword: int = 0
    position: int = 0
    velocity: int = 0
    torque: int = 0
    emcy_code: int = 0
    emcy_time: float = 0.0
    tpdo_time: float = 0.0
    tpdo_sync: float = 0.0     # wall time of the SYNC the last position TPDO answered
    tpdo_follows: bool = False  # the position TPDO before it answered the SYNC before that
    tpdos: int = 0             # TPDO frames received
    jump: str = ''             # the last position TPDO out of reach of the last one, in words
    twice: str = ''            # a second position TPDO in one SYNC period, in words
    tpdo_unsure: bool = False  # the last answered its SYNC with the answer to the one before
    #                            missing: it may be that answer, late (a second may follow)
    fault: str = ''            # latched cause, '' when healthy

    @property
    def cia402_state(self) -> str:
        """Device state decoded from the statusword."""
        return c.state_of(self.statusword)

    def fault_cause(self, heartbeat_age: float, heartbeat_timeout: float, since: float = 0.0,
                    enabled: bool = False, bus_error: str = '', told: str = '') -> str:
        """Why this drive is faulty, or '' (the first that applies, in this order).

        Parameters
        ----------
        heartbeat_age : float
            Seconds since its last heartbeat (inf: none yet).
        heartbeat_timeout : float
            Largest heartbeat age that is not a fault (s).
        since : float
            EMCY frames before this time.monotonic() are ignored (already handled).
        enabled : bool
            The drive should be in OPERATION ENABLED: having left it is a fault.
        bus_error : str
            A latched bus fault that stops every drive ('' if none).
        told : str
            What the bus says of it that must stop it ('' if nothing): its NMT state or a reset
            from its heartbeats, its TPDOs missing.
        """
        if heartbeat_age > heartbeat_timeout:
            return (f'heartbeat lost ({heartbeat_age * 1e3:.0f} ms > '
                    f'{heartbeat_timeout * 1e3:.0f} ms)')
        if told:
            return told
        if self.jump:
            return self.jump
        if self.emcy_code and self.emcy_time > since:
            return f'EMCY 0x{self.emcy_code:04X} ({c.EMCY_NAMES.get(self.emcy_code, "?")})'
        if self.cia402_state in (c.FAULT, c.FAULT_REACTION):
            return 'drive in FAULT'
        if enabled and self.cia402_state != c.OPERATION_ENABLED:
            return f'left OPERATION ENABLED by itself ({self.cia402_state})'
        # a SYNC the master did not send makes every drive answer twice: named as such
        return bus_error or self.twice


def tpdo_callback(state: DriveState, layout: PdoLayout, lock: threading.Lock,
                  syncs: SyncHistory, reach: Callable[[float], float] | None = None
                  ) -> Callable[[object], None]:
    """Return a canopen PdoMap callback that stores a TPDO of ``layout`` in ``state``.

    The TPDO that maps the position also labels the state with the SYNC it answered, by the
    frame's arrival (:meth:`SyncHistory.label`), and whether the drive's position TPDO before it
    answered the SYNC before that one. A drive answers each SYNC once (CiA 301, transmission
    type 1), so a second position TPDO of one drive in one SYNC period is a second sender on its
    COB-ID, named in ``state.twice`` -- unless the drive's answer to the SYNC before was missing
    when the first arrived: that first was the late answer to it (a SYNC sent late and the next
    on time, or a drive that answered after the next SYNC had gone out), and the second is this
    SYNC's. ``reach(dt)``: the farthest (counts) a drive moves in ``dt`` s after its last good
    position; a TPDO beyond it (a forged or corrupt frame) is named in ``state.jump``. Neither
    is stored. ``lock`` guards ``state`` and ``syncs``.
    """
    fields = [TPDO_FIELDS[i] for i in layout.indices]
    carries_position = 'position' in fields

    def cb(pdo_map):
        values = dict(zip(fields, layout.struct.unpack_from(pdo_map.data)))
        with lock:
            state.tpdo_time = time.monotonic()
            state.tpdos += 1
            if carries_position:
                answered, before = syncs.label(pdo_map.timestamp, time.time())
                last, since, twice = state.tpdo_sync, state.tpdo_sync, False
                if last and answered and answered <= last:
                    twice = not (answered == last and state.tpdo_unsure)
                    since = before            # if not: the one before answered the SYNC before
                    unsure, follows = False, False
                else:
                    unsure = bool(before) and last < before   # (none yet: 0.0)
                    follows = bool(before) and last == before
                if last and reach is not None:   # the last stored is the last good
                    dt = max(answered - since, 0.0)
                    moved = values['position'] - state.position
                    if abs(moved) > reach(dt):
                        state.jump = (f'a position no drive could reach: {moved:+d} counts in '
                                      f'{dt * 1e3:.0f} ms (at most {reach(dt):.0f})')
                        return
                if twice:
                    state.twice = ('two position TPDOs in one SYNC period (a second sender on '
                                   f'COB-ID 0x{pdo_map.cob_id:03X}?)')
                    return
                state.tpdo_unsure, state.tpdo_follows = unsure, follows
                state.tpdo_sync = answered
            for name, value in values.items():
                setattr(state, name, value)
    return cb
