# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated CiA 402 servo drives behind the real CANopen protocol (canopen LocalNode).

Each drive is a canopen ``LocalNode`` with the object dictionary of an EDS (the shipped
``config/eds/cdpc_sim_drive.eds`` unless told otherwise), on a python-can bus shared with the
master, so every exchange crosses the bus as frames: boot-up, heartbeat (0x1017), SDO, NMT, the
PDO mapping the master writes, SYNC, RPDOs and TPDOs, EMCY. On every SYNC a drive applies the
received controlword (CiA 402 power state machine, quick stop option code 6: decelerate, stay in
QUICK STOP ACTIVE) and, in cyclic synchronous position mode, tracks the target under velocity and
acceleration limits over the CSP cycle (0x60C2, else 0x1006, else the SYNC interval), faulting
when the following error leaves its window (0x6065), and answers with its TPDOs within the cycle
or not at all (a SYNC this process handles more than a cycle late is applied, not answered: a
real drive never answers two SYNCs at once).

Like a real drive it consumes the master's heartbeat (0x1016:01): monitoring starts at the first
heartbeat; when the master falls silent for the consumer time the drive sends EMCY 0x8130, goes
NMT pre-operational (0x1029:01 = 0, CiA 301's default, so no RPDO is applied until the master
starts it again) and applies 0x6007 (1 fault, 2 disable voltage, 3 quick stop). The ``inject_*``
methods raise each fault the bridge must handle.

The motion is in :mod:`.csp_axis`, the heartbeat watch in :mod:`.heartbeat_consumer`.
"""

from __future__ import annotations

from collections.abc import Callable
import logging
import struct
import threading
import time

import can
import canopen

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.sim.csp_axis import CspAxis
from cdpc_ros.sim.heartbeat_consumer import HeartbeatConsumer
from cdpc_ros.canopen_master.od import load, sim_dictionary
from cdpc_ros.canopen_master.pdo import PdoLayout, send_frame

log = logging.getLogger(__name__)

#: Drive states after which it is no longer enabled (for quick_stop_time).
_STOPPED = (c.QUICK_STOP_ACTIVE, c.SWITCH_ON_DISABLED, c.READY, c.SWITCHED_ON,
            c.FAULT_REACTION, c.FAULT)


def frame_time(timestamp: float | None, now: float | None = None,
               wall: float | None = None) -> float:
    """Return the time.monotonic() at which a frame stamped ``timestamp`` arrived.

    python-can stamps a received frame with the wall clock (time.time()) of its arrival: the
    kernel's receive time on udp_multicast and socketcan, the send time on virtual. A drive that
    takes the SYNC's time from its stamp keeps the bus's clock when this process handles the
    frame late (a busy machine). A stamp that is missing, in the future or older than a second
    is not trusted: the handling time is used.
    """
    now = time.monotonic() if now is None else now
    if not timestamp:
        return now
    age = (time.time() if wall is None else wall) - timestamp
    return now - age if 0.0 <= age < 1.0 else now


class SimulatedDrive(CspAxis, HeartbeatConsumer):
    """One simulated winch drive: a CANopen device whose motion is a :class:`CspAxis`.

    Parameters
    ----------
    network : canopen.Network
        The drive side network (its own bus on the shared channel).
    node_id : int
    position : int
        Initial position actual value (counts).
    max_velocity, max_acceleration : float
        Tracking limits (counts/s, counts/s^2).
    eds : str, optional
        EDS file of its object dictionary (default: the shipped one).
    on_event : callable, optional
        Called with ``(time.monotonic(), node id, event)`` on every state change and fault.
    """

    def __init__(self, network: canopen.Network, node_id: int, position: float = 0,
                 max_velocity: float = 1e9, max_acceleration: float = 1e12, eds: str | None = None,
                 on_event: Callable[[float, int, str], None] | None = None):
        self.id = node_id
        self.network = network
        od = load(eds, node_id) if eds else sim_dictionary(node_id)
        self.node = canopen.LocalNode(node_id, od)
        network.add_node(self.node)
        CspAxis.__init__(self, position, max_velocity, max_acceleration)
        self.state = c.NOT_READY
        self.controlword = 0
        self.target = int(position)
        self.error_code = 0
        self.connected = True
        self.last_sync = None
        self.on_event = on_event
        self.events = []          # (time.monotonic(), state or event)
        self.syncs = 0
        self.rpdos = 0            # RPDO frames received
        self.tpdos = 0            # TPDO frames sent
        self.unanswered = 0       # SYNCs handled more than a cycle late: applied, not answered
        self.rpdo_listeners = []  # f(time.monotonic(), {index: value}) on every RPDO
        self._lock = threading.RLock()
        self._od_cache = {}       # configured objects, read on every SYNC; dropped on write
        self._tpdos = []          # PdoLayout of the synchronous TPDOs, read at NMT start
        self._rpdo_hooks = []     # (RPDO map, callback) added at NMT start
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(0x80, self._on_sync)
        network.subscribe(0, self._on_nmt)
        self._arm_consumer()
        self._set_od(c.MODES_DISPLAY, 0)

    # -- object dictionary ---------------------------------------------------------------------
    def has(self, index: int, subindex: int = 0) -> bool:
        """Whether the drive's dictionary has the object."""
        try:
            obj = self.node.object_dictionary[index]
            return subindex == 0 or subindex in obj
        except KeyError:
            return False

    def _set_od(self, index, value, subindex=0):
        if not self.has(index, subindex):
            return
        var = self.node.object_dictionary[index]
        if subindex:
            var = var[subindex]
        self.node.data_store.setdefault(index, {})[subindex] = var.encode_raw(value)
        self._od_cache.pop((index, subindex), None)

    def _on_read(self, index, subindex, od):
        live = {c.STATUSWORD: self.statusword(), c.POSITION_ACTUAL: int(round(self.position)),
                c.VELOCITY_ACTUAL: int(round(self.velocity)),
                c.TORQUE_ACTUAL: self.torque_actual(),
                c.ERROR_CODE: self.error_code, c.CONTROLWORD: self.controlword}
        return live.get(index)

    def _on_write(self, index, subindex, od, data):
        self._od_cache.pop((index, subindex), None)   # the server stores data after this
        if index == c.MODES_OF_OPERATION:
            mode, = struct.unpack('<b', data)
            self._set_od(c.MODES_DISPLAY, mode)
        elif index == c.CONTROLWORD:
            self.controlword, = struct.unpack('<H', data)
            self._apply_controlword()
        elif index == c.TARGET_POSITION:
            self.target, = struct.unpack('<i', data)
        elif index == c.CONSUMER_HEARTBEAT_TIME and subindex == 1:
            value, = struct.unpack('<I', data)
            self._arm_consumer(value)

    def od_value(self, index: int, subindex: int = 0) -> int | None:
        """Return an object's value as the drive holds it (what the master configured).

        None if the drive has no such object.
        """
        key = (index, subindex)
        try:
            return self._od_cache[key]
        except KeyError:
            pass
        if not self.has(index, subindex):
            value = None
        else:
            var = self.node.sdo[index] if not subindex else self.node.sdo[index][subindex]
            value = var.raw
        self._od_cache[key] = value
        return value

    # -- NMT, PDO -------------------------------------------------------------------------------
    def boot(self) -> None:
        """Power on: INITIALISING -> boot-up message -> PRE-OPERATIONAL; SWITCH ON DISABLED."""
        self.node.nmt.send_command(0x81)   # to INITIALISING, sends the boot-up message
        self.node.nmt.send_command(0x80)   # to PRE-OPERATIONAL, heartbeat from 0x1017
        self._set_state(c.SWITCH_ON_DISABLED)

    def _on_nmt(self, can_id, data, timestamp):
        if not self.connected or len(data) < 2 or data[1] not in (0, self.id):
            return
        if data[0] in (0x81, 0x82):                       # reset node / communication
            self._forget_configuration(communication_only=data[0] == 0x82)
            threading.Thread(target=self.boot, daemon=True).start()
        elif data[0] == 0x01:                             # start: apply the PDO configuration
            self.node.rpdo.read()
            self.node.tpdo.read()
            for m, cb in self._rpdo_hooks:    # a second start (re-activation) maps afresh
                if cb in m.callbacks:
                    m.callbacks.remove(cb)
            self._rpdo_hooks = []
            for m in self.node.rpdo.map.values():
                if m.enabled:
                    cb = self._rpdo_callback(PdoLayout(m))
                    m.add_callback(cb)
                    self._rpdo_hooks.append((m, cb))
            self._tpdos = [PdoLayout(m) for m in self.node.tpdo.map.values()
                           if m.enabled and m.trans_type is not None and 1 <= m.trans_type <= 240]

    def _forget_configuration(self, communication_only):
        """Forget what was written, as a reset does: the EDS defaults return (CiA 301, 7.2.8.3.2).

        Reset communication: the communication area (0x1000-0x1FFF: PDO maps, heartbeats,
        0x1016); reset node: every object (the mode, 0x6007, 0x60C2 as well).
        """
        with self._lock:
            for index in list(self.node.data_store):
                if not communication_only or 0x1000 <= index < 0x2000:
                    del self.node.data_store[index]
            self._od_cache.clear()
            self._tpdos = []
        self._arm_consumer()
        self._set_od(c.MODES_DISPLAY, 0)

    def _rpdo_callback(self, layout):
        names = {c.CONTROLWORD: 'controlword', c.TARGET_POSITION: 'target'}
        fields = [names.get(i) for i in layout.indices]   # other mapped objects: ignored

        def cb(pdo_map):
            if not self.connected or self.node.nmt.state != 'OPERATIONAL':
                return
            values = layout.struct.unpack_from(pdo_map.data)
            with self._lock:
                self.rpdos += 1
                for name, value in zip(fields, values):
                    if name is not None:
                        setattr(self, name, value)
            for listener in self.rpdo_listeners:
                listener(time.monotonic(), dict(zip(layout.indices, values)))
        return cb

    # -- the drive --------------------------------------------------------------------------------
    def statusword(self) -> int:
        """Return the CiA 402 statusword of the present state."""
        sw = c.STATUSWORD_OF[self.state] | 0x0200   # bit 9: remote
        if self.state == c.OPERATION_ENABLED and abs(self.target - self.position) < 1.0:
            sw |= c.SW_TARGET_REACHED
        if self.error_code == 0x8611:
            sw |= c.SW_FOLLOWING_ERROR
        return sw

    def _event(self, t, what):
        self.events.append((t, what))
        if self.on_event is not None:
            self.on_event(t, self.id, what)

    def _set_state(self, state):
        if state != self.state:
            self.state = state
            self._event(time.monotonic(), state)

    def _apply_controlword(self):
        self._set_state(c.next_transition(self.state, self.controlword))
        if self.state == c.SWITCH_ON_DISABLED and self.controlword & c.CW_FAULT_RESET:
            self.error_code = 0
            self._set_od(c.ERROR_REGISTER, 0)

    def _fault(self, code):
        self.error_code = code
        self._set_od(c.ERROR_REGISTER, 0x01)
        self._set_state(c.FAULT_REACTION)
        self.node.emcy.send(code, 0x01)
        self._set_state(c.FAULT)

    def cycle_time(self, now: float) -> float:
        """Return the CSP cycle (s): 0x60C2, else 0x1006, else the time since the last SYNC."""
        value = self.od_value(c.INTERPOLATION_PERIOD, 1)
        index = self.od_value(c.INTERPOLATION_PERIOD, 2)
        if value and index is not None:
            return value * 10.0 ** index
        period_us = self.od_value(c.COMM_CYCLE_PERIOD)
        if period_us:
            return period_us * 1e-6
        return now - self.last_sync if self.last_sync else 0.0

    def _on_sync(self, can_id, data, timestamp):
        if not self.connected or self.node.nmt.state != 'OPERATIONAL':
            return
        now = frame_time(timestamp)
        dt = self.cycle_time(now)
        self.last_sync = now
        self.syncs += 1
        with self._lock:
            self._apply_controlword()
            if self.continuous:
                self._latch(now, dt)
            else:
                self._track(dt)
        # a drive answers a SYNC within its period (its own real-time cycle), never later: one
        # this process handles more than a cycle after it arrived (a stall) goes unanswered
        if time.monotonic() - now > dt > 0.0:
            self.unanswered += 1
        else:
            self._send_tpdos()

    def _send_tpdos(self):
        values = {c.STATUSWORD: self.statusword(), c.POSITION_ACTUAL: int(round(self.position)),
                  c.VELOCITY_ACTUAL: int(round(self.velocity)),
                  c.TORQUE_ACTUAL: self.torque_actual(),
                  c.ERROR_CODE: self.error_code, c.MODES_DISPLAY: self.od_value(c.MODES_DISPLAY)}
        for layout in self._tpdos:
            try:
                send_frame(self.network, layout.cob_id,
                           layout.struct.pack(*(values.get(i, 0) for i in layout.indices)))
                self.tpdos += 1
            except can.CanError as err:   # pragma: no cover - the virtual bus does not fail
                log.warning('drive %d: TPDO not sent: %s', self.id, err)

    # -- faults -----------------------------------------------------------------------------------
    def inject_heartbeat_loss(self) -> None:
        """Fall silent (power or wiring lost): no heartbeat, PDO or SDO answers."""
        self.connected = False
        self.node.nmt.stop_heartbeat()
        self.network.unsubscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
        self._event(time.monotonic(), 'SILENT')

    def reconnect(self) -> None:
        """Undo inject_heartbeat_loss: the drive answers again and resumes its heartbeat."""
        self.network.subscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
        self.connected = True
        self.node.nmt.start_heartbeat(self.od_value(c.PRODUCER_HEARTBEAT_TIME))
        self._event(time.monotonic(), 'RECONNECTED')

    def inject_emcy(self, code: int = 0x4310) -> None:
        """Send an EMCY frame (e.g. over-temperature) without changing state."""
        self.node.emcy.send(code, 0x01)
        self._event(time.monotonic(), f'EMCY {code:#06x}')

    def inject_fault(self, code: int = 0x2310) -> None:
        """Go to FAULT with an EMCY (e.g. over-current)."""
        with self._lock:
            self._fault(code)

    def inject_bus_error(self, arbitration_id: int = 0x080, data: bytes = bytes(8)) -> None:
        """Put an error frame on the bus, as a controller reports a bus error.

        Default: a bus error, class 0x80 (cdpc_ros.canopen_master.can_errors has the others).
        """
        self.network.bus.send(can.Message(is_error_frame=True, arbitration_id=arbitration_id,
                                          is_extended_id=True, data=data))
        self._event(time.monotonic(), f'ERROR FRAME 0x{arbitration_id:X}')

    def quick_stop_time(self, since: float) -> float | None:
        """First time after since at which the drive left OPERATION ENABLED (or None)."""
        for t, state in self.events:
            if t >= since and state in _STOPPED:
                return t
        return None


__all__ = ['frame_time', 'SimulatedDrive']
