# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated CiA 402 servo drives behind the real CANopen protocol (canopen LocalNode).

Each drive is a canopen ``LocalNode`` on its own canopen ``Network``, on the same python-can
virtual channel as the master, so every exchange crosses the bus as frames: boot-up, heartbeat
(producer time 0x1017), SDO access to the object dictionary, NMT, the PDO mapping the master
writes, SYNC, RPDOs and TPDOs, EMCY. On every SYNC a drive applies the received controlword (CiA
402 power state machine, quick stop option code 6: decelerate, stay in QUICK STOP ACTIVE) and, in
cyclic synchronous position mode, tracks the target position under velocity and acceleration
limits, faulting when the following error leaves its window. The ``inject_*`` methods raise each
fault the bridge must handle.
"""

import logging
import struct
import threading
import time

import can
import canopen

from . import cia402 as c
from .od import cia402_dictionary
from .pdo import PdoLayout, send_frame

log = logging.getLogger(__name__)


class SimulatedDrive:
    """One simulated winch drive.

    Parameters
    ----------
    network : canopen.Network
        The drive side network (its own bus on the shared channel).
    node_id : int
    position : int
        Initial position actual value (counts).
    max_velocity, max_acceleration : float
        Tracking limits (counts/s, counts/s^2).
    """

    def __init__(self, network, node_id, position=0, max_velocity=1e9, max_acceleration=1e12):
        self.id = node_id
        self.network = network
        self.node = canopen.LocalNode(node_id, cia402_dictionary(node_id))
        network.add_node(self.node)
        self.max_velocity = float(max_velocity)
        self.max_acceleration = float(max_acceleration)
        self.position = float(position)
        self.velocity = 0.0
        self.state = c.NOT_READY
        self.controlword = 0
        self.target = int(position)
        self.velocity_offset = 0
        self.error_code = 0
        self.torque = 0
        self.connected = True
        self.last_sync = None
        self.events = []          # (time.monotonic(), state) on every state change
        self.syncs = 0
        self.rpdos = 0            # RPDO frames received
        self.tpdos = 0            # TPDO frames sent
        self.rpdo_listeners = []  # f(time.monotonic(), {index: value}) on every RPDO
        self._lock = threading.Lock()
        self._od_cache = {}       # configured objects, read on every SYNC; dropped on write
        self._tpdos = []          # PdoLayout of the synchronous TPDOs, read at NMT start
        self._rpdo_hooks = []     # (RPDO map, callback) added at NMT start
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(0x80, self._on_sync)
        network.subscribe(0, self._on_nmt)
        self._set_od(c.MODES_DISPLAY, 0)

    # -- object dictionary ---------------------------------------------------------------------
    def _set_od(self, index, value):
        self.node.data_store.setdefault(index, {})[0] = self.node.object_dictionary[index] \
            .encode_raw(value)
        self._od_cache.pop(index, None)

    def _on_read(self, index, subindex, od):
        live = {c.STATUSWORD: self.statusword(), c.POSITION_ACTUAL: int(round(self.position)),
                c.VELOCITY_ACTUAL: int(round(self.velocity)), c.TORQUE_ACTUAL: int(self.torque),
                c.ERROR_CODE: self.error_code, c.CONTROLWORD: self.controlword}
        return live.get(index)

    def _on_write(self, index, subindex, od, data):
        self._od_cache.pop(index, None)   # the SDO server stores data after this callback
        if index == c.MODES_OF_OPERATION:
            mode, = struct.unpack('<b', data)
            self._set_od(c.MODES_DISPLAY, mode)
        elif index == c.CONTROLWORD:
            self.controlword, = struct.unpack('<H', data)
            self._apply_controlword()

    def od_value(self, index):
        """Value of an object as the drive holds it (what the master configured)."""
        try:
            return self._od_cache[index]
        except KeyError:
            value = self._od_cache[index] = self.node.sdo[index].raw
            return value

    # -- NMT, PDO -------------------------------------------------------------------------------
    def boot(self):
        """Power on: INITIALISING -> boot-up message -> PRE-OPERATIONAL; SWITCH ON DISABLED."""
        self.node.nmt.send_command(0x81)   # to INITIALISING, sends the boot-up message
        self.node.nmt.send_command(0x80)   # to PRE-OPERATIONAL, heartbeat from 0x1017
        self._set_state(c.SWITCH_ON_DISABLED)

    def _on_nmt(self, can_id, data, timestamp):
        if not self.connected or len(data) < 2 or data[1] not in (0, self.id):
            return
        if data[0] in (0x81, 0x82):                       # reset node / communication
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

    def _rpdo_callback(self, layout):
        names = {c.CONTROLWORD: 'controlword', c.TARGET_POSITION: 'target',
                 c.VELOCITY_OFFSET: 'velocity_offset'}
        fields = [names.get(i) for i in layout.indices]   # other mapped objects: ignored

        def cb(pdo_map):
            if not self.connected:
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
    def statusword(self):
        """Return the CiA 402 statusword of the present state."""
        sw = c.STATUSWORD_OF[self.state] | 0x0200   # bit 9: remote
        if self.state == c.OPERATION_ENABLED and abs(self.target - self.position) < 1.0:
            sw |= c.SW_TARGET_REACHED
        if self.error_code == 0x8611:
            sw |= c.SW_FOLLOWING_ERROR
        return sw

    def _set_state(self, state):
        if state != self.state:
            self.state = state
            self.events.append((time.monotonic(), state))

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

    def _on_sync(self, can_id, data, timestamp):
        if not self.connected or self.node.nmt.state != 'OPERATIONAL':
            return
        now = time.monotonic()
        period_us = self.od_value(c.COMM_CYCLE_PERIOD)
        dt = period_us * 1e-6 if period_us else (now - self.last_sync if self.last_sync else 0.0)
        self.last_sync = now
        self.syncs += 1
        with self._lock:
            self._apply_controlword()
            self._track(dt)
        self._send_tpdos()

    def _track(self, dt):
        """Cyclic synchronous position tracking with velocity and acceleration limits."""
        mode = self.od_value(c.MODES_DISPLAY)
        if dt <= 0:
            return
        if self.state == c.OPERATION_ENABLED and mode == c.MODE_CSP:
            want = (self.target - self.position) / dt
        elif self.state == c.QUICK_STOP_ACTIVE:
            want = 0.0
        else:
            self.velocity = 0.0    # brake engaged
            return
        dec = self.od_value(c.QUICK_STOP_DECELERATION) or self.max_acceleration
        acc = dec if self.state == c.QUICK_STOP_ACTIVE else self.max_acceleration
        dv = max(-acc * dt, min(acc * dt, want - self.velocity))
        self.velocity = max(-self.max_velocity, min(self.max_velocity, self.velocity + dv))
        self.position += self.velocity * dt
        window = self.od_value(c.FOLLOWING_ERROR_WINDOW)
        if self.state == c.OPERATION_ENABLED and window and \
                abs(self.target - self.position) > window:
            self._fault(0x8611)
        # servo effort: proportional to the acceleration demand, per mille of rated torque
        self.torque = int(max(-3000, min(3000, 1000 * dv / max(acc * dt, 1e-9) * 0.1)))

    def _send_tpdos(self):
        values = {c.STATUSWORD: self.statusword(), c.POSITION_ACTUAL: int(round(self.position)),
                  c.VELOCITY_ACTUAL: int(round(self.velocity)), c.TORQUE_ACTUAL: int(self.torque),
                  c.ERROR_CODE: self.error_code, c.MODES_DISPLAY: self.od_value(c.MODES_DISPLAY)}
        for layout in self._tpdos:
            try:
                send_frame(self.network, layout.cob_id,
                           layout.struct.pack(*(values.get(i, 0) for i in layout.indices)))
                self.tpdos += 1
            except can.CanError as err:   # pragma: no cover - the virtual bus does not fail
                log.warning('drive %d: TPDO not sent: %s', self.id, err)

    # -- faults -----------------------------------------------------------------------------------
    def inject_heartbeat_loss(self):
        """Fall silent (power or wiring lost): no heartbeat, PDO or SDO answers."""
        self.connected = False
        self.node.nmt.stop_heartbeat()
        self.network.unsubscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
        self.events.append((time.monotonic(), 'SILENT'))

    def reconnect(self):
        """Undo inject_heartbeat_loss: the drive answers again and resumes its heartbeat."""
        self.network.subscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
        self.connected = True
        self.node.nmt.start_heartbeat(self.od_value(c.PRODUCER_HEARTBEAT_TIME))
        self.events.append((time.monotonic(), 'RECONNECTED'))

    def inject_emcy(self, code=0x4310):
        """Send an EMCY frame (e.g. over-temperature) without changing state."""
        self.node.emcy.send(code, 0x01)
        self.events.append((time.monotonic(), f'EMCY {code:#06x}'))

    def inject_fault(self, code=0x2310):
        """Go to FAULT with an EMCY (e.g. over-current)."""
        with self._lock:
            self._fault(code)

    def inject_bus_error(self):
        """Put an error frame on the bus (as a controller reports a bus error)."""
        self.network.bus.send(can.Message(is_error_frame=True, arbitration_id=0x20000080,
                                          is_extended_id=True, data=bytes(8)))
        self.events.append((time.monotonic(), 'ERROR FRAME'))

    def quick_stop_time(self, since):
        """First time after since at which the drive left OPERATION ENABLED (or None)."""
        for t, state in self.events:
            if t >= since and state in (c.QUICK_STOP_ACTIVE, c.SWITCH_ON_DISABLED, c.READY,
                                        c.SWITCHED_ON, c.FAULT_REACTION, c.FAULT):
                return t
        return None


class SimulatedDrives:
    """Three (or more) simulated drives on one bus of their own.

    ``interface='virtual'`` (default) shares a python-can virtual channel with the master in this
    process; ``udp_multicast`` puts them in another process (``python -m
    cdpc_ros.drives.simulated``).
    """

    def __init__(self, channel, node_ids, positions=None, max_velocity=1e9,
                 max_acceleration=1e12, interface='virtual'):
        self.network = canopen.Network()
        options = {'receive_own_messages': False} if interface == 'virtual' else {}
        self.network.connect(interface=interface, channel=channel, **options)
        positions = positions or [0] * len(node_ids)
        self.drives = {nid: SimulatedDrive(self.network, nid, pos, max_velocity, max_acceleration)
                       for nid, pos in zip(node_ids, positions)}

    def boot(self):
        """Power every drive on (boot-up messages)."""
        for d in self.drives.values():
            d.boot()

    def __getitem__(self, node_id):
        return self.drives[node_id]

    def close(self):
        """Stop heartbeats and disconnect."""
        for d in self.drives.values():
            d.node.nmt.stop_heartbeat()
        self.network.disconnect()


def main(argv=None):
    """Run simulated drives in their own process until Ctrl-C (for benches, bring-up tests).

    ``python -m cdpc_ros.drives.simulated --interface udp_multicast --ids 1 2 3 --counts 0 0 0``
    """
    import argparse
    import signal

    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel', default='239.74.163.2')
    p.add_argument('--ids', type=int, nargs='+', default=[1, 2, 3])
    p.add_argument('--counts', type=int, nargs='+', default=None, help='initial positions')
    p.add_argument('--max-velocity', type=float, default=1e9, help='counts/s')
    p.add_argument('--max-acceleration', type=float, default=1e12, help='counts/s^2')
    args = p.parse_args(argv)
    drives = SimulatedDrives(args.channel, args.ids, args.counts, args.max_velocity,
                             args.max_acceleration, interface=args.interface)
    drives.boot()
    print('ready', flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    stop.wait()
    drives.close()


if __name__ == '__main__':
    main()
