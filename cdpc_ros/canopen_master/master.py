# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CANopen master of the winch drives (canopen on python-can), without ROS: the drive group.

Sequence (docs/hardware.md): :meth:`WinchDrives.open` the bus, checking each drive's EDS first;
:meth:`~WinchDrives.wait_for_drives` (boot-up or heartbeat; an NMT reset communication if one
is silent); :meth:`~WinchDrives.configure` each by SDO (cdpc_ros.canopen_master.configure); then
:meth:`~WinchDrives.enable` (NMT start, the CiA 402 state machine to OPERATION ENABLED at the
present position), the cycle (:meth:`~WinchDrives.send_rpdos`, :meth:`~WinchDrives.send_sync`),
and :meth:`~WinchDrives.quick_stop`, :meth:`~WinchDrives.disable`, :meth:`~WinchDrives.goodbye`
(cdpc_ros.canopen_master.sequences).

The master produces its own heartbeat (:meth:`~WinchDrives.heartbeat`, called from the bridge's
cycle thread) from configure to the goodbye; the drives consume it (0x1016) and stop by
themselves when it ends (0x6007). The master consumes the drives' heartbeats: canopen records
their times and :meth:`~WinchDrives.check` compares their ages with ``heartbeat_timeout``, with
EMCY frames, FAULT statuswords, drives that left OPERATION ENABLED and CAN error frames, and
latches the first fault per drive. Every change of the group's state holds its lock.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import math
import threading
import time

import can
import canopen

from cdpc_ros.canopen_master import cia402 as c, od as odm, sequences
from cdpc_ros.canopen_master.backends import attach, backend
from cdpc_ros.canopen_master.bus_watch import BusWatch
from cdpc_ros.canopen_master.can_errors import decode
from cdpc_ros.canopen_master.config import DriveConfig, MasterConfig
from cdpc_ros.canopen_master.drive_state import DriveState, tpdo_callback
from cdpc_ros.canopen_master.configure import configure_drive, DriveSdo
from cdpc_ros.canopen_master.errors import DriveConfigError
from cdpc_ros.canopen_master.pdo import send_frame
from cdpc_ros.canopen_master.sync_history import SyncHistory
from cdpc_ros.canopen_master.can_errors import BusError

#: Longest wait of the receive thread for a frame (s): what closing the bus may wait for it.
NOTIFIER_CYCLE = 0.05


class WinchDrives:
    """The master side of the drive chain (see the module docstring).

    Parameters
    ----------
    configs : list of DriveConfig
    master : MasterConfig
    warn : callable, optional
        Takes warning texts (the bridge's logger); they are also kept in ``warnings``.
    """

    def __init__(self, configs: Sequence[DriveConfig], master: MasterConfig | None = None,
                 warn: Callable[[str], None] | None = None):
        ids = [cfg.node_id for cfg in configs]
        if len(set(ids)) != len(ids):
            raise DriveConfigError(f'drive node ids must differ, got {ids}')
        self.master = master or MasterConfig()
        if self.master.node_id in ids:
            raise DriveConfigError(f'master.node_id {self.master.node_id} is also a drive\'s')
        self.configs = list(configs)
        self.rate = float(self.master.rate)
        self.heartbeat_timeout = float(self.master.heartbeat_timeout)
        self.network = None
        self.nodes = {}
        self.states = {cfg.node_id: DriveState() for cfg in configs}
        self.dictionaries = {}
        self.has_velocity = {nid: False for nid in ids}
        self.has_torque = {nid: False for nid in ids}
        self.warnings = []
        self._warn = warn
        self._rpdo = {}            # node id -> RPDO1 PdoLayout, set by configure()
        self.booted = {}           # node id -> Event set by a boot-up message
        self.bus_error = ''        # latched bus fault that stops the drives
        self.controller_state = 'error-active'
        self.last_bus_error = ''
        self.syncs = SyncHistory(max(64, 2 * int(self.master.tpdo_timeout_cycles)))
        self.watch = BusWatch(self.master.node_id, ids, self.master.tpdo_timeout_cycles)
        self.reach = {}            # node id -> f(dt s): the farthest it moves (counts)
        self.frames_sent = {'sync': 0, 'rpdo': 0, 'heartbeat': 0}
        self.producing = False     # the master's heartbeat goes out
        self._next_heartbeat = 0.0
        self._lock = threading.Lock()       # the drives' states and the bus state
        self.bus_lock = threading.RLock()   # one cycle or sequence on the bus at a time

    def warn(self, text: str) -> None:
        """Keep and pass on a warning."""
        self.warnings.append(text)
        if self._warn is not None:
            self._warn(text)

    # -- configure --------------------------------------------------------------------------------
    def load_dictionaries(self) -> None:
        """Each drive's dictionary from its EDS (or the built-in one), checked before the bus.

        Raises
        ------
        DriveConfigError
            Naming what a drive's EDS lacks.
        """
        for k, cfg in enumerate(self.configs):
            path = self.master.eds_for(k, len(self.configs))
            od = odm.load(path, cfg.node_id) if path else odm.sim_dictionary(cfg.node_id)
            for text in odm.check_dictionary(od, cfg.node_id, self.master.allow_unsupervised):
                if path:
                    self.warn(f'drive {cfg.node_id} ({path}) lacks optional object {text}')
            self.dictionaries[cfg.node_id] = od

    def open(self) -> None:
        """Check the dictionaries, open the bus and start the canopen network.

        Raises
        ------
        BusUnavailable, DriveConfigError
        """
        self.load_dictionaries()
        bus = backend(self.master.interface).open(self.master.channel, self.master.bitrate)
        self.network = canopen.Network(bus)
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE   # bounds the wait at disconnect
        self.network.connect()
        self.network.notifier.add_listener(_ErrorFrames(self))
        attach(self.network)
        self.watch.attach(self.network)
        for cfg in self.configs:
            node = canopen.RemoteNode(cfg.node_id, self.dictionaries[cfg.node_id])
            node.sdo.RESPONSE_TIMEOUT = self.master.sdo_timeout
            node.sdo.MAX_RETRIES = 1
            self.network.add_node(node)
            node.emcy.add_callback(self._emcy_callback(cfg.node_id))
            booted = self.booted[cfg.node_id] = threading.Event()
            node.nmt.add_heartbeat_callback(lambda state, ev=booted: state == 0 and ev.set())
            self.nodes[cfg.node_id] = node
        self.producing = True     # the drives see their master from now on

    def _emcy_callback(self, node_id):
        def cb(err):
            with self._lock:
                st = self.states[node_id]
                st.emcy_code, st.emcy_time = err.code, time.monotonic()
        return cb

    def wait_for_drives(self) -> None:
        """Wait for a boot-up or heartbeat of every drive; reset a silent one once.

        Raises
        ------
        DriveNotResponding
            Naming the drives that sent nothing.
        """
        sequences.wait_for_drives(self)

    def configure(self, nids: Sequence[int] | None = None) -> None:
        """Configure the drives ``nids`` (all by default) by SDO from scratch, as after power-on.

        cdpc_ros.canopen_master.configure; raises DriveNotResponding, DriveConfigError.
        """
        if self.master.allow_unsupervised:
            self.warn('drives.allow_unsupervised is set: drives without a heartbeat consumer '
                      'keep moving if the bridge dies')
        for cfg in (k for k in self.configs if nids is None or k.node_id in nids):
            nid = cfg.node_id
            rpdo, tpdos, vel, torque = configure_drive(
                self.nodes[nid], nid, self.master, self.dictionaries[nid], self.warn)
            self._rpdo[nid], self.has_velocity[nid], self.has_torque[nid] = rpdo, vel, torque
            self.watch.configured[nid] = time.monotonic()
            maps = (self.nodes[nid].tpdo[1], self.nodes[nid].tpdo[2])
            for pdo_map, layout in zip(maps, tpdos):      # the drive's TPDOs, afresh
                pdo_map.callbacks[:] = [tpdo_callback(self.states[nid], layout, self._lock,
                                                      self.syncs, self.reach.get(nid))]
            sdo = DriveSdo(self.nodes[nid], nid)
            position, statusword = sdo.read(c.POSITION_ACTUAL), sdo.read(c.STATUSWORD)
            with self._lock:
                self.states[nid].position, self.states[nid].statusword = position, statusword

    # -- the master's heartbeat -------------------------------------------------------------------
    def heartbeat(self, now: float | None = None) -> bool:
        """Send the master's heartbeat if it is due (call at least every cycle).

        Returns whether one went out. It is sent from the caller's thread (the bridge's cycle),
        not by a kernel timer, so that it stops when the bridge process stops.
        """
        now = time.monotonic() if now is None else now
        if not self.producing or self.network is None or now < self._next_heartbeat:
            return False
        period = self.master.master_heartbeat_period
        self._next_heartbeat = max(self._next_heartbeat + period, now)
        try:
            send_frame(self.network, 0x700 + self.master.node_id, b'\x05')  # OPERATIONAL
        except can.CanError as err:
            self.report_bus_error(f'CAN bus error on send: {err}')
            return False
        self.frames_sent['heartbeat'] += 1
        return True

    # -- cycle ------------------------------------------------------------------------------------
    def start(self) -> None:
        """NMT start every drive (PDOs begin with the next SYNC)."""
        self.watch.start_sent()
        for node in self.nodes.values():
            node.nmt.state = 'OPERATIONAL'

    def send_rpdos(self, controlwords: Mapping[int, int], targets: Mapping[int, float]) -> None:
        """Send RPDO1 of every drive (controlword, target counts); applied at the next SYNC.

        Raises
        ------
        can.CanError
            If the bus refuses a frame (the caller reports it with :meth:`report_bus_error`).
        """
        network = self.network
        for nid in self.nodes:
            rp1 = self._rpdo[nid]
            send_frame(network, rp1.cob_id, rp1.pack({c.CONTROLWORD: controlwords[nid],
                                                      c.TARGET_POSITION: int(targets[nid])}))
            self.frames_sent['rpdo'] += 1

    def send_sync(self) -> None:
        """Send SYNC: every drive applies its last RPDOs and answers with its TPDOs."""
        with self._lock:        # before the frame: its answers may be handled before we return
            self.syncs.sent(time.time())
        try:
            send_frame(self.network, self.network.sync.cob_id, b'')
        except can.CanError:
            with self._lock:
                self.syncs.unsent()
            raise
        self.frames_sent['sync'] += 1

    def send_cycle(self, controlwords: Mapping[int, int], targets: Mapping[int, float]) -> None:
        """Send the RPDOs of every drive (see send_rpdos), then SYNC."""
        self.send_rpdos(controlwords, targets)
        self.send_sync()

    # -- the CiA 402 sequences (cdpc_ros.canopen_master.sequences) ---------------------------
    def enable(self) -> dict[int, int]:
        """NMT start and OPERATION ENABLED at the present position; returns the held counts."""
        return sequences.enable(self)

    def quick_stop(self, targets: Mapping[int, float] | None = None,
                   timeout: float = 1.0) -> list[int]:
        """Quick stop every drive until it is at rest; returns the drives that did not stop."""
        return sequences.quick_stop(self, targets, timeout)

    def disable(self, targets: Mapping[int, float] | None = None) -> list[int]:
        """Disable voltage on every drive (from quick stop: the brakes hold)."""
        return sequences.disable(self, targets)

    def goodbye(self, targets: Mapping[int, float] | None = None) -> list[str]:
        """Quick stop, disable, clear 0x1016, NMT pre-operational, end the heartbeat.

        Returns the problems met (each names the drive); never raises.
        """
        return sequences.goodbye(self, targets)

    def end_heartbeat(self) -> None:
        """Stop producing the master's heartbeat (the drives' consumers then see it end)."""
        self.producing = False

    # -- state ------------------------------------------------------------------------------------
    def snapshot(self) -> dict[int, DriveState]:
        """Copy every drive's state (thread-safe)."""
        with self._lock:
            return {nid: DriveState(**vars(st)) for nid, st in self.states.items()}

    def positions(self) -> dict[int, int]:
        """Position actual of every drive (counts)."""
        return {nid: st.position for nid, st in self.snapshot().items()}

    def heartbeat_age(self, nid: int) -> float:
        """Seconds since the last heartbeat of a drive (inf if none)."""
        ts = self.nodes[nid].nmt.timestamp
        return math.inf if not ts else time.time() - ts

    def nmt_state(self, nid: int) -> str:
        """NMT state of a drive as its heartbeat reports it."""
        return self.nodes[nid].nmt.state

    def alive(self) -> list[int]:
        """Node ids whose heartbeat is within heartbeat_timeout."""
        return [nid for nid in self.nodes if self.heartbeat_age(nid) <= self.heartbeat_timeout]

    def report_bus_error(self, error: BusError | str) -> None:
        """Record a bus problem: a decoded error frame (BusError) or a text (a send failure).

        An error that stops the drives is latched until :meth:`clear_faults`.
        """
        with self._lock:
            if isinstance(error, str):
                self.last_bus_error = error
                self.bus_error = self.bus_error or error
                return
            self.last_bus_error = error.text
            if error.state is not None:
                self.controller_state = error.state
            if error.stop and not self.bus_error:
                state = f', controller {error.state}' if error.state else ''
                self.bus_error = f'CAN {error.text}{state}'

    def check(self, since: float = 0.0, enabled: bool = False) -> dict[int, str]:
        """Detect faults; latch the first cause per drive. Returns {node id: new cause}.

        since : EMCY frames, boot-ups and other senders' frames before this time.monotonic()
        are ignored (already handled). enabled : the drives should be in OPERATION ENABLED,
        NMT OPERATIONAL and answer every SYNC (cdpc_ros.canopen_master.bus_watch).
        """
        new = {}
        foreign = self.watch.foreign_cause(since)
        with self._lock:
            due = max(st.tpdo_sync for st in self.states.values())   # the last any answered
            bus_error = self.bus_error or foreign
            for nid, st in self.states.items():
                if st.fault:
                    continue
                cause = st.fault_cause(self.heartbeat_age(nid), self.heartbeat_timeout, since,
                                       enabled, bus_error, self.watch.drive_cause(
                                           nid, since, enabled,
                                           self.syncs.unanswered(st.tpdo_sync, due)))
                if cause:
                    st.fault = cause
                    new[nid] = cause
        return new

    def clear_faults(self) -> None:
        """Forget latched faults and bus errors (after a successful recovery)."""
        with self._lock:
            for st in self.states.values():
                st.fault = st.jump = st.twice = ''
                st.emcy_code = 0
            self.bus_error = ''

    def close(self) -> None:
        """Stop the heartbeat and the network, close the bus (idempotent)."""
        self.end_heartbeat()
        if self.network is not None:
            try:
                self.network.disconnect()
            finally:
                self.network = None
                self.nodes = {}


def send_targets(group: WinchDrives, controlwords: Mapping[int, int] | None,
                 targets: Mapping[int, float], sync: bool = True) -> bool:
    """Send the group's RPDOs (unless ``controlwords`` is None), then SYNC if ``sync``.

    A frame the bus refuses is reported (:meth:`WinchDrives.report_bus_error`), never raised;
    returns whether everything went out.
    """
    try:
        with group.bus_lock:
            if controlwords is not None:
                group.send_rpdos(controlwords, targets)
            if sync:
                group.send_sync()
    except can.CanError as err:
        group.report_bus_error(f'CAN bus error on send: {err}')
        return False
    return True


class _ErrorFrames(can.Listener):
    """Error frames and receive failures of the bus, to the group."""

    def __init__(self, group):
        self.group = group

    def on_message_received(self, msg):
        if msg.is_error_frame:
            self.group.report_bus_error(decode(msg))

    def on_error(self, exc):
        self.group.report_bus_error(f'CAN bus error: {exc}')


__all__ = ['DriveConfig', 'DriveState', 'MasterConfig', 'send_targets', 'WinchDrives']
