# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A simulated drive's watch of the master's heartbeat (CiA 301 consumer heartbeat, 0x1016).

Monitoring starts at the master's first heartbeat; when the master falls silent for the
consumer time (0x1016:01, ``master id << 16 | ms``) the drive sends EMCY 0x8130, goes NMT
pre-operational if 0x1029:01 is 0 (CiA 301's default, so no RPDO is applied until the master
starts it again) and applies 0x6007, the abort connection option code (1 fault, 2 disable
voltage, 3 quick stop).

:class:`HeartbeatConsumer` is a part of
:class:`~cdpc_ros.sim.drive.SimulatedDrive`; the host provides ``network``,
``node`` (a canopen LocalNode), ``connected``, ``state``, ``error_code``, ``od_value``,
``_set_od``, ``_set_state``, ``_event`` and a re-entrant ``_lock``.
"""

from __future__ import annotations

import time

from cdpc_ros.canopen_master import cia402 as c

__all__ = ['HeartbeatConsumer']


class HeartbeatConsumer:
    """The consumer heartbeat of the master, and the drive's reaction when it is lost."""

    consumer_time = None       # s, or None while not watching
    master_seen = None         # time.monotonic() of the master's last heartbeat
    master_lost = False
    _master_cob = None

    def _arm_consumer(self, entry=None):
        """Watch the master named by 0x1016:01 (``id << 16 | ms``); 0 stops watching."""
        if entry is None:
            entry = self.od_value(c.CONSUMER_HEARTBEAT_TIME, 1) or 0
        if self._master_cob is not None:
            self.network.unsubscribe(self._master_cob, self._on_master_heartbeat)
            self._master_cob = None
        self.master_seen, self.master_lost = None, False
        master, ms = (entry >> 16) & 0x7F, entry & 0xFFFF
        self.consumer_time = ms * 1e-3 if master and ms else None
        if self.consumer_time is not None:
            self._master_cob = 0x700 + master
            self.network.subscribe(self._master_cob, self._on_master_heartbeat)

    def _on_master_heartbeat(self, can_id, data, timestamp):
        if self.connected:
            self.master_seen = time.monotonic()   # monitoring starts at the first one
            self.master_lost = False              # watched again; nothing is re-enabled

    def watch_master(self, now: float) -> bool:
        """Act on a lost master (called by the drives' monitor thread); True when it did."""
        if self.consumer_time is None or self.master_seen is None or self.master_lost \
                or now - self.master_seen <= self.consumer_time:
            return False
        self.master_lost = True      # a drive cut off the bus loses its master too
        self._event(now, 'MASTER HEARTBEAT LOST')
        with self._lock:
            self.error_code = 0x8130
            self._set_od(c.ERROR_REGISTER, 0x11)       # generic + communication
            if self.connected:
                self.node.emcy.send(0x8130, 0x11)
            behaviour = self.od_value(c.ERROR_BEHAVIOR, 1)
            if behaviour in (None, 0) and self.node.nmt.state == 'OPERATIONAL':
                self.node.nmt.state = 'PRE-OPERATIONAL'
            action = self.od_value(c.ABORT_CONNECTION_OPTION)
            if action == 1:
                self._set_state(c.FAULT_REACTION)
                self._set_state(c.FAULT)
            elif action == 2:
                self._set_state(c.SWITCH_ON_DISABLED)
            elif action == 3 and self.state == c.OPERATION_ENABLED:
                self._set_state(c.QUICK_STOP_ACTIVE)
        return True
