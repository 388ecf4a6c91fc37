# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the bus says of the drives' NMT states and of senders that are not the master.

CiA 301 gives a master all it needs to know that a drive is not where it left it: every
heartbeat carries the node's NMT state (0x05 OPERATIONAL, 0x04 STOPPED, 0x7F PRE-OPERATIONAL),
a reset announces itself by a boot-up message (heartbeat state 0x00), and on a bus with one master
no one else sends NMT commands (0x000), SYNC (0x080) or the master's heartbeat (0x700 + its node
id). The master receives none of its own frames (socketcan, virtual and the udp_multicast backend
drop them), so each of those three is another sender's.

:class:`BusWatch` records those frames from the receive thread; the drive group asks it for the
causes it must stop on. Times are ``time.monotonic()``.
"""

from __future__ import annotations

from collections.abc import Iterable
import threading
import time

import canopen

#: NMT state codes of a heartbeat (CiA 301, 7.2.8.3.2.1).
NMT_STATES = {0x00: 'BOOT-UP', 0x04: 'STOPPED', 0x05: 'OPERATIONAL', 0x7F: 'PRE-OPERATIONAL'}
OPERATIONAL = 0x05
BOOTUP = 0x00
#: NMT command specifiers (CiA 301, 7.2.8.3.1).
NMT_COMMANDS = {0x01: 'start', 0x02: 'stop', 0x80: 'enter pre-operational', 0x81: 'reset node',
                0x82: 'reset communication'}


class BusWatch:
    """NMT states from the drives' heartbeats; boot-ups; frames only the master may send.

    Parameters
    ----------
    master_id : int
        The master's node id (its heartbeat is 0x700 + it).
    drive_ids : iterable of int
    tpdo_timeout_cycles : int
        SYNCs in a row a drive may leave without its position TPDO while enabled.

    It also keeps which drives out of OPERATIONAL are being held by SDO (``held``, under
    ``hold_lock``; cdpc_ros.canopen_master.sequences.hold_deaf) and counts the master's enables
    (``enables``): a hold decided before an enable is not carried out after it.
    """

    def __init__(self, master_id: int, drive_ids: Iterable[int], tpdo_timeout_cycles: int = 3):
        self.master_id = int(master_id)
        self.tpdo_timeout_cycles = int(tpdo_timeout_cycles)
        self.held, self.hold_lock, self.enables = set(), threading.Lock(), 0
        self.heartbeats = {nid: (0.0, None) for nid in drive_ids}   # (time, state code)
        self.bootups = {nid: 0.0 for nid in self.heartbeats}        # time of the last one
        self.started = 0.0         # when the master last sent NMT start (0: never)
        self.configured = {}       # node id -> when the master last configured it
        self.foreign = []          # (time, what): frames only the master may send
        self._lock = threading.Lock()

    def attach(self, network: canopen.Network) -> None:
        """Subscribe to the frames it watches (after ``network.connect()``)."""
        network.subscribe(0x000, self._on_nmt)
        network.subscribe(0x080, self._on_sync)
        network.subscribe(0x700 + self.master_id, self._on_master_heartbeat)
        for nid in self.heartbeats:
            network.subscribe(0x700 + nid, self._on_heartbeat)

    def start_sent(self) -> None:
        """Note that the master sent NMT start: boot-ups and states count from now on."""
        with self._lock:
            self.started = time.monotonic()

    # -- the receive thread -----------------------------------------------------------------------
    def _on_heartbeat(self, can_id, data, timestamp):
        if not data:
            return
        nid, state, now = can_id - 0x700, data[0] & 0x7F, time.monotonic()
        with self._lock:
            self.heartbeats[nid] = (now, state)
            if state == BOOTUP:
                self.bootups[nid] = now

    def _foreign(self, what):
        with self._lock:
            self.foreign.append((time.monotonic(), what))
            del self.foreign[:-16]

    def _on_nmt(self, can_id, data, timestamp):
        cs = data[0] if data else None
        target = f'node {data[1]}' if len(data) > 1 and data[1] else 'all nodes'
        name = NMT_COMMANDS.get(cs, f'0x{cs:02X}' if cs is not None else 'empty')
        self._foreign(f'an NMT command the master did not send ({name}, {target})')

    def _on_sync(self, can_id, data, timestamp):
        self._foreign('a SYNC frame the master did not send (another SYNC producer on the bus)')

    def _on_master_heartbeat(self, can_id, data, timestamp):
        self._foreign(f'a heartbeat with the master\'s node id {self.master_id} '
                      f'(0x{can_id:03X}) that the master did not send')

    # -- the causes -------------------------------------------------------------------------------
    def drive_cause(self, nid: int, since: float, operational: bool,
                    missing: int = 0) -> str:
        """Why drive ``nid`` must stop, from frames after ``since``, or ''.

        A boot-up (the drive reset); with ``operational``, a heartbeat whose state is not
        OPERATIONAL, or ``missing`` (the SYNCs since its last position TPDO that the others
        answered) that reaches tpdo_timeout_cycles. Only frames after the master's last NMT
        start count (:meth:`start_sent`): before it, a boot-up and PRE-OPERATIONAL are a
        drive's configuration phase.
        """
        with self._lock:
            booted = self.bootups[nid]
            at, state = self.heartbeats[nid]
            if not self.started:
                return ''
            since = max(since, self.started)
        if booted > since:
            return 'sent a boot-up: it reset (its configuration and its homing may be lost)'
        if operational and at > since and state != OPERATIONAL:
            name = NMT_STATES.get(state, 'unknown')
            return f'NMT state {name} (heartbeat 0x{state:02X}), not OPERATIONAL'
        if operational and missing >= self.tpdo_timeout_cycles:
            return (f'no position TPDO for the last {missing} SYNCs (tpdo_timeout_cycles '
                    f'{self.tpdo_timeout_cycles})')
        return ''

    def reset_since_configured(self) -> list[int]:
        """Return the drives that sent a boot-up since the master last configured them."""
        with self._lock:
            return [n for n, t in self.bootups.items() if t > self.configured.get(n, 0.0)]

    def nmt_state(self, nid: int) -> int | None:
        """Return the state code of the drive's last heartbeat (None before one)."""
        with self._lock:
            return self.heartbeats[nid][1]

    def foreign_cause(self, since: float) -> str:
        """Return the first frame after ``since`` that only the master may send, or ''."""
        with self._lock:
            for at, what in self.foreign:
                if at > since:
                    return what
        return ''


__all__ = ['BOOTUP', 'BusWatch', 'NMT_COMMANDS', 'NMT_STATES', 'OPERATIONAL']
