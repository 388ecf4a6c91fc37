# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CANopen master of the three winch drives (canopen on python-can), without ROS.

Sequence (see docs/hardware.md): open the bus; per drive wait for a boot-up or heartbeat (an NMT
reset communication if it is silent), check the device type by SDO, then configure by SDO: mode
8 (cyclic synchronous position), the PDO mapping (RPDO1 controlword + target position, RPDO2
velocity offset, TPDO1 statusword + position actual, TPDO2 velocity actual + torque actual, all
synchronous), the communication cycle period, the heartbeat producer time. Activation starts the
nodes (NMT), then runs the cycle (RPDOs, then SYNC) while the CiA 402 state machine goes to
OPERATION ENABLED with the target held at the present position.

The heartbeat consumer is here: canopen records the time of every heartbeat; :meth:`check` compares
their ages with ``heartbeat_timeout`` each cycle, together with EMCY frames, FAULT statuswords and
CAN error frames, and latches the first fault per drive.
"""

from dataclasses import dataclass
import math
import threading
import time

import can
import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from . import cia402 as c
from .backends import backend
from .errors import BusUnavailable, DriveConfigError, DriveNotResponding
from .od import cia402_dictionary
from .pdo import PdoLayout, send_frame


@dataclass(frozen=True)
class DriveConfig:
    """Units of one drive: winch angle (rad) <-> drive counts.

    ``counts = sign * q * gear_ratio * counts_per_revolution / (2 pi) + offset``, with q the winch
    angle and offset in counts; torque actual is per mille of ``rated_torque`` (N m at the motor).
    """

    node_id: int
    counts_per_revolution: int
    gear_ratio: float
    sign: int
    offset: int
    rated_torque: float

    def __post_init__(self):
        if not 1 <= int(self.node_id) <= 127:
            raise DriveConfigError(f'drive node id {self.node_id} is not in 1..127')
        if not self.counts_per_revolution > 0:
            raise DriveConfigError(f'drive {self.node_id}: counts_per_revolution must be > 0, '
                                   f'got {self.counts_per_revolution}')
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise DriveConfigError(f'drive {self.node_id}: gear_ratio must be > 0, '
                                   f'got {self.gear_ratio}')
        if self.sign not in (1, -1):
            raise DriveConfigError(f'drive {self.node_id}: sign must be 1 or -1, got {self.sign}')
        if not (math.isfinite(self.rated_torque) and self.rated_torque > 0):
            raise DriveConfigError(f'drive {self.node_id}: rated_torque must be > 0')

    @property
    def counts_per_rad(self):
        """Drive counts per winch radian (signed)."""
        return self.sign * self.gear_ratio * self.counts_per_revolution / (2 * math.pi)

    def to_counts(self, q):
        """Winch angle (rad) to drive position (counts)."""
        return int(round(q * self.counts_per_rad + self.offset))

    def to_rad(self, counts):
        """Drive position (counts) to winch angle (rad)."""
        return (counts - self.offset) / self.counts_per_rad

    def effort(self, torque_per_mille):
        """Torque actual (per mille of rated) to winch torque (N m)."""
        return self.sign * torque_per_mille * 1e-3 * self.rated_torque * self.gear_ratio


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
    tpdos: int = 0             # TPDO frames received
    fault: str = ''            # latched cause, '' when healthy

    @property
    def cia402_state(self):
        """Device state decoded from the statusword."""
        return c.state_of(self.statusword)


class WinchDrives:
    """The master side of the drive chain (see the module docstring)."""

    def __init__(self, configs, interface='socketcan', channel='can0', bitrate=1_000_000,
                 rate=200.0, heartbeat_period=0.05, heartbeat_timeout=0.1, boot_timeout=2.0,
                 sdo_timeout=0.3):
        if len({cfg.node_id for cfg in configs}) != len(configs):
            ids = [cfg.node_id for cfg in configs]
            raise DriveConfigError(f'drive node ids must differ, got {ids}')
        self.configs = list(configs)
        self.interface, self.channel, self.bitrate = interface, channel, bitrate
        self.rate = float(rate)
        self.heartbeat_period = float(heartbeat_period)
        self.heartbeat_timeout = float(heartbeat_timeout)
        self.boot_timeout = float(boot_timeout)
        self.sdo_timeout = float(sdo_timeout)
        self.network = None
        self.nodes = {}
        self.states = {cfg.node_id: DriveState() for cfg in configs}
        self._rpdo = {}            # node id -> (RPDO1, RPDO2) PdoLayout, set by configure()
        self._booted = {}          # node id -> Event set by a boot-up message
        self.bus_error = ''
        self.sync_stamp = None     # ROS-free wall time of the last SYNC (time.time())
        self.frames_sent = {'sync': 0, 'rpdo': 0}
        self._lock = threading.Lock()
        self._listener = None

    # -- configure --------------------------------------------------------------------------------
    def open(self):
        """Open the bus and start the canopen network (its own python-can Notifier).

        Raises
        ------
        BusUnavailable
        """
        bus = backend(self.interface).open(self.channel, self.bitrate)
        self.network = canopen.Network(bus)
        self.network.connect()

        drives = self

        class ErrorFrames(can.Listener):
            def on_message_received(self, msg):
                if msg.is_error_frame:
                    with drives._lock:
                        drives.bus_error = f'CAN error frame 0x{msg.arbitration_id:08X}'

            def on_error(self, exc):
                with drives._lock:
                    drives.bus_error = f'CAN bus error: {exc}'

        self._listener = ErrorFrames()
        self.network.notifier.add_listener(self._listener)
        for cfg in self.configs:
            node = canopen.RemoteNode(cfg.node_id, cia402_dictionary(cfg.node_id))
            node.sdo.RESPONSE_TIMEOUT = self.sdo_timeout
            node.sdo.MAX_RETRIES = 1
            self.network.add_node(node)
            node.emcy.add_callback(self._emcy_callback(cfg.node_id))
            booted = self._booted[cfg.node_id] = threading.Event()
            node.nmt.add_heartbeat_callback(lambda state, ev=booted: state == 0 and ev.set())
            self.nodes[cfg.node_id] = node

    def _emcy_callback(self, node_id):
        def cb(err):
            with self._lock:
                st = self.states[node_id]
                st.emcy_code, st.emcy_time = err.code, time.monotonic()
        return cb

    def wait_for_drives(self):
        """Wait for a boot-up or heartbeat of every drive; reset a silent one once.

        Raises
        ------
        DriveNotResponding
            Naming the drives that sent nothing.
        """
        missing = []
        for nid, node in self.nodes.items():
            if node.nmt.timestamp is not None:   # boot-up or heartbeat seen since open()
                continue
            try:
                node.nmt.wait_for_heartbeat(timeout=min(self.boot_timeout, 0.5))
                continue
            except canopen.nmt.NmtError:
                pass
            # reset communication: a present drive boots up. The boot-up is caught by a
            # callback armed before the reset (NmtMaster.wait_for_bootup starts listening only
            # after the command, and misses a drive that answers at once).
            booted = self._booted[nid]
            booted.clear()
            node.nmt.send_command(0x82)
            if not booted.wait(self.boot_timeout):
                missing.append(nid)
        if missing:
            raise DriveNotResponding(
                f'no boot-up or heartbeat from drive node id(s) {missing} within '
                f'{self.boot_timeout} s on {self.interface}:{self.channel} (check power, wiring, '
                'termination, node ids and bitrate)')

    def _sdo(self, nid, index, value=None):
        node = self.nodes[nid]
        try:
            if value is None:
                return node.sdo[index].raw
            node.sdo[index].raw = value
        except SdoCommunicationError as err:
            raise DriveNotResponding(f'drive {nid} does not answer SDO 0x{index:04X}: {err}') \
                from None
        except SdoAbortedError as err:
            raise DriveConfigError(f'drive {nid} refused SDO 0x{index:04X}: {err}') from None

    def configure(self):
        """Configure every drive by SDO (mode, PDO mapping, cycle period, heartbeat).

        Raises
        ------
        DriveNotResponding, DriveConfigError
        """
        for cfg in self.configs:
            nid = cfg.node_id
            node = self.nodes[nid]
            dtype = self._sdo(nid, c.DEVICE_TYPE)
            if dtype & 0xFFFF != 402:
                raise DriveConfigError(f'drive {nid} is not a CiA 402 drive (device type '
                                       f'0x{dtype:08X})')
            node.nmt.state = 'PRE-OPERATIONAL'
            self._sdo(nid, c.MODES_OF_OPERATION, c.MODE_CSP)
            self._sdo(nid, c.COMM_CYCLE_PERIOD, int(round(1e6 / self.rate)))
            try:
                node.rpdo.read()
                node.tpdo.read()
                mapping = (
                    (node.rpdo[1], (c.CONTROLWORD, c.TARGET_POSITION)),
                    (node.rpdo[2], (c.VELOCITY_OFFSET,)),
                    (node.tpdo[1], (c.STATUSWORD, c.POSITION_ACTUAL)),
                    (node.tpdo[2], (c.VELOCITY_ACTUAL, c.TORQUE_ACTUAL)),
                )
                for pdo_map in (*node.rpdo.map.values(), *node.tpdo.map.values()):
                    pdo_map.clear()
                    pdo_map.enabled = False
                for pdo_map, indices in mapping:
                    for index in indices:
                        pdo_map.add_variable(index)
                    pdo_map.trans_type = 1
                    pdo_map.enabled = True
                node.rpdo.save()
                node.tpdo.save()
            except SdoCommunicationError as err:
                raise DriveNotResponding(f'drive {nid} stopped answering while its PDOs were '
                                         f'mapped: {err}') from None
            except SdoAbortedError as err:
                raise DriveConfigError(f'drive {nid} refused the PDO mapping: {err}') from None
            self._rpdo[nid] = (PdoLayout(node.rpdo[1]), PdoLayout(node.rpdo[2]))
            for tpdo in (node.tpdo[1], node.tpdo[2]):
                tpdo.add_callback(self._tpdo_callback(nid, PdoLayout(tpdo)))
            self._sdo(nid, c.PRODUCER_HEARTBEAT_TIME, int(round(self.heartbeat_period * 1e3)))
            mode = self._sdo(nid, c.MODES_DISPLAY)
            if mode != c.MODE_CSP:
                raise DriveConfigError(f'drive {nid} reports mode {mode}, not cyclic synchronous '
                                       'position (8)')
            with self._lock:
                self.states[nid].position = self._sdo(nid, c.POSITION_ACTUAL)
                self.states[nid].statusword = self._sdo(nid, c.STATUSWORD)

    def _tpdo_callback(self, nid, layout):
        names = {c.STATUSWORD: 'statusword', c.POSITION_ACTUAL: 'position',
                 c.VELOCITY_ACTUAL: 'velocity', c.TORQUE_ACTUAL: 'torque'}
        fields = [names[i] for i in layout.indices]

        def cb(pdo_map):
            values = layout.struct.unpack_from(pdo_map.data)
            with self._lock:
                st = self.states[nid]
                for name, value in zip(fields, values):
                    setattr(st, name, value)
                st.tpdo_time = time.monotonic()
                st.tpdos += 1
        return cb

    # -- cycle ------------------------------------------------------------------------------------
    def start(self):
        """NMT start every drive (PDOs begin with the next SYNC)."""
        for node in self.nodes.values():
            node.nmt.state = 'OPERATIONAL'

    def send_rpdos(self, controlwords, targets, velocity_offsets=None):
        """Send RPDO1 (and RPDO2) of every drive; the drives apply them at the next SYNC.

        Parameters
        ----------
        controlwords, targets : dict of node id -> int
            Controlword and target position (counts).
        velocity_offsets : dict of node id -> int, optional
            Velocity feed-forward (counts/s).

        Raises
        ------
        can.CanError
            If the bus refuses a frame (the caller treats it as a bus error).
        """
        network = self.network
        for nid in self.nodes:
            rp1, rp2 = self._rpdo[nid]
            send_frame(network, rp1.cob_id, rp1.pack({c.CONTROLWORD: controlwords[nid],
                                                      c.TARGET_POSITION: int(targets[nid])}))
            self.frames_sent['rpdo'] += 1
            if velocity_offsets is not None:
                send_frame(network, rp2.cob_id,
                           rp2.pack({c.VELOCITY_OFFSET: int(velocity_offsets[nid])}))
                self.frames_sent['rpdo'] += 1

    def send_sync(self):
        """Send SYNC: every drive applies its last RPDOs and answers with its TPDOs."""
        send_frame(self.network, self.network.sync.cob_id, b'')
        self.frames_sent['sync'] += 1
        self.sync_stamp = time.time()

    def send_cycle(self, controlwords, targets, velocity_offsets=None):
        """Send the RPDOs of every drive (see send_rpdos), then SYNC."""
        self.send_rpdos(controlwords, targets, velocity_offsets)
        self.send_sync()

    def snapshot(self):
        """Copy every drive's state (thread-safe)."""
        with self._lock:
            return {nid: DriveState(**vars(st)) for nid, st in self.states.items()}

    def heartbeat_age(self, nid):
        """Seconds since the last heartbeat of a drive (inf if none)."""
        ts = self.nodes[nid].nmt.timestamp
        return math.inf if not ts else time.time() - ts

    def nmt_state(self, nid):
        """NMT state of a drive as its heartbeat reports it."""
        return self.nodes[nid].nmt.state

    def check(self, since=0.0):
        """Detect faults; latch the first cause per drive. Returns {node id: new cause}.

        since : EMCY frames before this time.monotonic() are ignored (already handled).
        """
        new = {}
        with self._lock:
            bus_error = self.bus_error
            for nid, st in self.states.items():
                if st.fault:
                    continue
                cause = ''
                if self.heartbeat_age(nid) > self.heartbeat_timeout:
                    cause = (f'heartbeat lost ({self.heartbeat_age(nid) * 1e3:.0f} ms > '
                             f'{self.heartbeat_timeout * 1e3:.0f} ms)')
                elif st.emcy_code and st.emcy_time > since:
                    cause = f'EMCY 0x{st.emcy_code:04X} ({c.EMCY_NAMES.get(st.emcy_code, "?")})'
                elif st.cia402_state in (c.FAULT, c.FAULT_REACTION):
                    cause = 'drive in FAULT'
                elif bus_error:
                    cause = bus_error
                if cause:
                    st.fault = cause
                    new[nid] = cause
        return new

    def clear_faults(self):
        """Forget latched faults and bus errors (after a successful recovery)."""
        with self._lock:
            for st in self.states.values():
                st.fault = ''
                st.emcy_code = 0
            self.bus_error = ''

    def close(self):
        """Stop the network and close the bus (idempotent)."""
        if self.network is not None:
            try:
                for node in self.nodes.values():
                    try:
                        node.nmt.state = 'PRE-OPERATIONAL'
                    except Exception:  # noqa: B902 - closing a broken bus must not raise
                        pass
                self.network.disconnect()
            finally:
                self.network = None
                self.nodes = {}


__all__ = ['BusUnavailable', 'DriveConfig', 'DriveState', 'WinchDrives']
