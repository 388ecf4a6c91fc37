# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The CAN process's logic in this process, without ROS and without its pipe: the protocol frame
by frame, commands, faults, safety.

A :class:`~cdpc_ros.bridge_core.can_process.CanProcess` is given the requests and messages the
motor bridge node sends it (configure, enable, command, estop, ...) exactly as its pipe hands
them over, and what it tells the node is recorded. The drives are simulated behind the real
CANopen protocol on a python-can virtual channel; a Sniffer on the same channel sees every frame
as a third device would. The follower's rules are tested with time passed in (test_follower.py);
the node over a real CAN process in test_motor_bridge.py.
"""

import gc
import itertools
import struct
import threading
import time
import types

import numpy as np
import pytest

from cdpc_ros.bridge_core.can_process import CanProcess
from cdpc_ros.canopen_master import can_errors as ce
from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.client.sniffer import Sniffer
from cdpc_ros.motor_bridge import parameters as bp
from cdpc_ros.paths import default_crane
from cdpc_ros.sim.can_process import simulated_drives
from cdpc_ros.sim.drives import SimulatedDrives
from helpers.eds import OPTIONAL_OBJECTS, without

_channels = itertools.count()
MASTER_HB = 0x700 + 127
CRANE = default_crane()


class Bridge:
    """A CanProcess with simulated drives on a virtual channel, as its process runs it."""

    def __init__(self, **overrides):
        # the heartbeat consumers (150 ms) see producer threads that share this process's GIL,
        # and a full collection of the test process's heap holds it for up to 75 ms: collect
        # now and freeze what exists (as cdpc_ros.ros.spin.run does for a node)
        gc.collect()
        gc.freeze()
        self.channel = f'can_process_test_{next(_channels)}'
        self.values = {name: default for name, default, *_ in bp.PARAMETERS}
        self.values.update({'can.interface': 'virtual', 'can.channel': self.channel,
                            'simulate_drives': True})
        self.values.update(overrides)
        bp.validate(self.values, CRANE)       # a bad value is refused here, as by the node
        self.sniffer = Sniffer(self.channel)
        self.told = []                        # (name, args) of every message to the node
        self.told_at = []                     # when each was told (s, monotonic)
        self.scheduled = {}                   # the master's k-th SYNC: when its loop step was due
        self._recording = False
        self.side = CanProcess(self._told, simulator=simulated_drives)

    def _told(self, name, *args, droppable=False):
        self.told.append((name, args))
        self.told_at.append(time.monotonic())

    @property
    def core(self):
        return self.side.core

    @property
    def state(self):
        """The state the CAN process last told."""
        return next(args[0] for name, args in reversed(self.told) if name == 'state')

    def when(self, predicate):
        """When the first state told that ``predicate`` holds was told (s, monotonic)."""
        return next(t for (name, args), t in zip(self.told, self.told_at)
                    if name == 'state' and predicate(args[0]))

    def winch(self):
        """(stamp, q, qd, effort) of the last winch states told, or None."""
        return next((args for name, args in reversed(self.told) if name == 'winch'), None)

    def set(self, **values):
        self.values.update(values)

    def _request(self, name, *args):
        """'' if the request succeeded, else why not (as the node would log it)."""
        try:
            self.side.handle(name, args)
            return ''
        except Exception as err:  # noqa: B902 - what the node would be answered
            return str(err)

    def configure(self):
        configs, master, limits = bp.validate(self.values, CRANE)
        simulation = {'crane': CRANE, 'channel': self.channel,
                      'initial_angles': self.values['simulation.initial_angles'],
                      'home': self.values['simulation.home']} \
            if self.values['simulate_drives'] else None
        why = self._request('configure', {'configs': configs, 'master': master,
                                          'limits': limits, 'priority': 0,
                                          'simulation': simulation})
        if why == '' and self.core.drives is not None and not self._recording:
            self._record_schedule()
        return why

    def _record_schedule(self):
        """Note when the SYNC loop's step that sends each SYNC was due (its place on the grid).

        SYNC k on the bus is the first configured master's k-th: one sender, in order on the
        virtual channel.
        """
        group, side = self.core.drives, self.side
        send = group.send_sync

        def send_sync():
            loop = side.loop
            if loop is not None and threading.current_thread().name == loop.name:
                self.scheduled[group.frames_sent['sync']] = loop.scheduled
            send()
        group.send_sync = send_sync
        self._recording = True

    def activate(self):
        return self._request('enable', 'activated')

    def deactivate(self):
        return self._request('disable')

    def shutdown(self):
        return self._request('goodbye')

    def up(self):
        assert self.configure() == ''
        assert self.activate() == ''

    def angles(self):
        """Winch angles the drives report (rad)."""
        return np.array([cfg.to_rad(self.core.drives.snapshot()[cfg.node_id].position)
                         for cfg in self.core.configs])

    def command(self, q, qd=(0.0, 0.0, 0.0), stamp=None):
        """A motor command as the node hands it over: arrived now, stamped now or ``stamp``."""
        self.side.message('command', (time.monotonic(), list(q), list(qd), 0,
                                      time.time() if stamp is None else stamp))

    def estop(self, active):
        self.side.message('estop', (active,))

    def stream(self, q_of_k, n, pause=0.005):
        """Send q_of_k(k) for k in range(n), one every pause (as a commander would)."""
        for k in range(n):
            self.command(q_of_k(k))
            time.sleep(pause)

    def capture(self, q=None):
        """Stream commands at the held position until the bridge follows them."""
        q = self.angles() if q is None else q
        self.stream(lambda k: q, 10)
        assert self.wait(lambda: self.core.follower.captured, 1.0)
        return q

    def call(self, name):
        """A service of the node: enable (resume), halt or recover; (success, message)."""
        value = self.side.handle({'enable': 'resume'}.get(name, name),
                                 ('halt requested',) if name == 'halt' else ())
        ok, message = (value, '') if isinstance(value, bool) else value
        return types.SimpleNamespace(success=ok, message=message)

    def wait(self, predicate, timeout=3.0):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            time.sleep(0.002)
        return predicate()

    def frames(self, since=0, cob=None):
        out = self.sniffer.frames[since:]
        return out if cob is None else [(t, m) for t, m in out if m.arbitration_id == cob]

    def close(self):
        if self.core is not None:
            self.shutdown()
        self.sniffer.close()


@pytest.fixture
def bridge():
    b = Bridge()
    yield b
    b.close()


def _sdo_downloads(frames, node_id):
    """(index, subindex, raw bytes as an unsigned int) of every expedited SDO download."""
    out = []
    for _, m in frames:
        if m.arbitration_id == 0x600 + node_id and m.data[0] & 0xE0 == 0x20:
            n = (m.data[0] >> 2) & 0x3 if m.data[0] & 0x01 else 0
            index, sub = struct.unpack_from('<HB', m.data, 1)
            value = int.from_bytes(bytes(m.data[4:8 - n]), 'little')
            out.append((index, sub, value))
    return out


def _first(frames, predicate):
    return next((k for k, (_, m) in enumerate(frames) if predicate(m)), None)


def test_configure_and_activate_frame_by_frame(bridge):
    bridge.up()
    time.sleep(0.1)
    frames = bridge.frames()
    first_sdo = _first(frames, lambda m: 0x601 <= m.arbitration_id <= 0x67F)
    first_hb = _first(frames, lambda m: m.arbitration_id == MASTER_HB)
    assert first_hb is not None and first_hb < first_sdo     # the master is seen from the start
    assert all(bytes(m.data) == b'\x05' for _, m in bridge.frames(cob=MASTER_HB))
    for drive in bridge.core.configs:
        nid = drive.node_id
        assert _first(frames, lambda m: m.arbitration_id == 0x700 + nid and m.data[0] == 0) \
            is not None                                        # boot-up
        writes = _sdo_downloads(frames, nid)
        d = {(i, s): v for i, s, v in writes}
        assert d[(c.MODES_OF_OPERATION, 0)] == c.MODE_CSP
        assert d[(c.INTERPOLATION_PERIOD, 1)] == 5                       # 5 x 10^-3 s
        assert struct.unpack('<b', bytes([d[(c.INTERPOLATION_PERIOD, 2)]]))[0] == -3
        assert d[(c.COMM_CYCLE_PERIOD, 0)] == 5000                       # us
        assert d[(c.PRODUCER_HEARTBEAT_TIME, 0)] == 50
        assert d[(c.CONSUMER_HEARTBEAT_TIME, 1)] == (127 << 16) | 150     # 3 x 50 ms
        assert d[(c.ABORT_CONNECTION_OPTION, 0)] == 3                    # quick stop
        # the PDO mapping: index << 16 | subindex << 8 | bits
        assert d[(0x1600, 0)] == 2 and d[(0x1600, 1)] == 0x60400010 \
            and d[(0x1600, 2)] == 0x607A0020
        assert d[(0x1A00, 0)] == 2 and d[(0x1A00, 1)] == 0x60410010 \
            and d[(0x1A00, 2)] == 0x60640020
        assert d[(0x1A01, 0)] == 2 and d[(0x1A01, 1)] == 0x606C0020 \
            and d[(0x1A01, 2)] == 0x60770010
        for comm in (0x1400, 0x1800, 0x1801):
            assert d[(comm, 2)] == 1                                      # synchronous
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids[-1] & 0x80000000 == 0                           # enabled at the end
        for comm in (0x1401, 0x1402, 0x1403, 0x1802, 0x1803):
            cobids = [v for i, s, v in writes if (i, s) == (comm, 1)]
            assert cobids and cobids[-1] & 0x80000000                     # disabled
        sim = bridge.core.sim[nid]
        assert sim.od_value(c.MODES_DISPLAY) == c.MODE_CSP
        assert sim.consumer_time == pytest.approx(0.15) and sim.master_seen is not None
        assert sim.cycle_time(0.0) == pytest.approx(0.005)
        # NMT start after configuration, SYNC only after start
        start = _first(frames, lambda m: m.arbitration_id == 0 and list(m.data) == [1, nid])
        sync = _first(frames, lambda m: m.arbitration_id == 0x80)
        last_sdo = max(k for k, (_, m) in enumerate(frames) if m.arbitration_id == 0x600 + nid)
        assert last_sdo < start < sync
        # controlwords in RPDO1: shutdown, switch on, enable operation in this order, the target
        # the present position (no jump)
        rpdo = [struct.unpack_from('<Hi', m.data) for _, m in frames
                if m.arbitration_id == 0x200 + nid]
        cws = [cw for cw, _ in rpdo]
        order = [cws.index(cw) for cw in (c.CW_SHUTDOWN, c.CW_SWITCH_ON, c.CW_ENABLE_OPERATION)]
        assert order == sorted(order)
        assert all(abs(t - rpdo[0][1]) <= 1 for _, t in rpdo[:order[-1] + 1])
        tpdo = [struct.unpack_from('<Hi', m.data) for _, m in frames
                if m.arbitration_id == 0x180 + nid]
        assert c.state_of(tpdo[-1][0]) == c.OPERATION_ENABLED
        hb = [t for t, m in frames if m.arbitration_id == 0x700 + nid and m.data[0] == 0x05]
        assert len(hb) >= 2 and 0.03 < np.median(np.diff(hb)) < 0.07
    hb = [t for t, _ in bridge.frames(cob=MASTER_HB)]
    assert 0.04 < np.median(np.diff(hb)) < 0.06


def test_command_reaches_the_drives_after_the_next_sync(bridge):
    bridge.up()
    q0 = bridge.angles()
    target = q0 + np.array([0.05, -0.05, 0.02])
    n0 = len(bridge.sniffer.frames)
    bridge.stream(lambda k: target, 30)   # as the kinematics node does at its rate
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    frames = bridge.frames(n0)
    for drive in bridge.core.configs:
        counts = drive.to_counts(target[drive.node_id - 1])
        k_rpdo = _first(frames, lambda m: m.arbitration_id == 0x200 + drive.node_id
                        and struct.unpack_from('<Hi', m.data)[1] == counts)
        k_sync = next(k for k in range(k_rpdo, len(frames)) if frames[k][1].arbitration_id == 0x80)
        k_tpdo = next(k for k in range(k_sync, len(frames))
                      if frames[k][1].arbitration_id == 0x180 + drive.node_id)
        assert k_rpdo < k_sync < k_tpdo
    assert bridge.wait(lambda: bridge.winch() and np.allclose(bridge.winch()[1], target,
                                                              atol=2e-4), 2.0)
    stamp, q, qd, effort = bridge.winch()
    assert len(effort) == 3 and len(qd) == 3
    assert abs(stamp - time.time()) < 0.5
    assert bridge.state['captured']


def test_a_command_goes_out_on_arrival_and_applies_at_the_next_sync():
    """At a slow SYNC (5 Hz) the RPDO of a command is on the bus long before the next SYNC."""
    b = Bridge(control_rate=5.0, command_timeout=1.0, **{'master.heartbeat_period': 0.2})
    try:
        b.up()
        sim = b.core.sim[1]
        drive = b.core.configs[0]
        n_sync = len(b.frames(cob=0x80))
        assert b.wait(lambda: len(b.frames(cob=0x80)) > n_sync, 1.0)
        q = b.angles() + np.array([0.01, -0.01, 0.005])
        before = sim.position
        t_pub = time.monotonic()
        b.command(q)
        counts = drive.to_counts(q[0])

        def rpdo():
            return next(((t, k) for k, (t, m) in enumerate(b.sniffer.frames)
                         if m.arbitration_id == 0x201
                         and struct.unpack_from('<Hi', m.data)[1] == counts), None)
        assert b.wait(lambda: rpdo() is not None, 1.0)
        t_rpdo, k = rpdo()
        assert t_rpdo - t_pub < 0.1                  # a cycle is 0.2 s: sent on arrival
        syncs_between = [1 for t, m in b.sniffer.frames[:k]
                         if m.arbitration_id == 0x80 and t > t_pub]
        assert not syncs_between and sim.position == before   # not applied yet ...
        assert b.wait(lambda: sim.target == counts and sim.position != before, 1.0)  # ... at SYNC
    finally:
        b.close()


def test_deactivate_quick_stops_then_disables_and_the_heartbeat_goes_on(bridge):
    bridge.up()
    n0 = len(bridge.sniffer.frames)
    assert bridge.deactivate() == ''
    frames = bridge.frames(n0)
    cws = [struct.unpack_from('<H', m.data)[0] for _, m in frames if m.arbitration_id == 0x201]
    assert c.CW_QUICK_STOP in cws and cws[-1] == c.CW_DISABLE_VOLTAGE
    assert cws.index(c.CW_QUICK_STOP) < len(cws) - 1
    assert all(st.cia402_state == c.SWITCH_ON_DISABLED
               for st in bridge.core.drives.snapshot().values())
    n1, t1 = len(bridge.sniffer.frames), time.monotonic()
    time.sleep(0.3)
    hb = bridge.frames(n1, cob=MASTER_HB)
    assert len(hb) >= 4 and not bridge.frames(n1, cob=0x80)      # heartbeat, no SYNC
    assert all(s.master_lost is False for s in bridge.core.sim.drives.values())
    # a second activation maps once and follows commands
    sim = bridge.core.sim[1]
    assert bridge.activate() == ''
    assert len(sim.node.rpdo[1].callbacks) == 1
    q0 = bridge.capture()
    target = q0 + np.array([0.01, 0.01, -0.01])
    bridge.stream(lambda k: target, 30)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), target, atol=2e-4), 2.0)
    assert time.monotonic() - t1 > 0.3


def test_the_goodbye_frame_by_frame(bridge):
    """shutdown: quick stop, disable, 0x1016 cleared, NMT pre-operational, then no heartbeat."""
    bridge.up()
    bridge.capture()
    n0 = len(bridge.sniffer.frames)
    t0 = time.monotonic()
    assert bridge.shutdown() == ''
    took = time.monotonic() - t0
    time.sleep(0.2)
    frames = bridge.frames(n0)
    ids = list(bridge.values['drives.node_ids'])

    def first(pred):
        return _first(frames, pred)

    qs = first(lambda m: m.arbitration_id == 0x201 and m.data[0] == c.CW_QUICK_STOP)
    dis = first(lambda m: m.arbitration_id == 0x201 and m.data[0] == c.CW_DISABLE_VOLTAGE)
    sdo = [first(lambda m, n=n: m.arbitration_id == 0x600 + n and struct.unpack_from(
        '<HB', m.data, 1) == (c.CONSUMER_HEARTBEAT_TIME, 1)) for n in ids]
    nmt = [first(lambda m, n=n: m.arbitration_id == 0 and list(m.data) == [0x80, n])
           for n in ids]
    assert None not in (qs, dis, *sdo, *nmt)
    assert qs < dis < min(sdo) and max(sdo) < min(nmt)
    for n in ids:                      # 0x1016:01 written 0 and acknowledged
        assert (c.CONSUMER_HEARTBEAT_TIME, 1, 0) in _sdo_downloads(frames, n)
        assert first(lambda m, n=n: m.arbitration_id == 0x580 + n and m.data[0] == 0x60)
    assert not [1 for k, (_, m) in enumerate(frames) if k > max(nmt)
                and m.arbitration_id in {MASTER_HB, 0x80} | {0x200 + n for n in ids}]
    assert took < 2.0
    assert bridge.core is None            # the bus and the simulated drives are closed


def test_the_drives_stop_by_themselves_when_the_master_heartbeat_ends(bridge):
    """A hung bridge, seen by the drives: they quick-stop (0x6007), go pre-operational and send
    EMCY 0x8130; a heartbeat that resumes re-enables nothing until recover."""
    bridge.up()
    bridge.capture()
    sim = bridge.core.sim
    t0 = time.monotonic()
    bridge.core.drives.producing = False          # the bridge's heartbeat stops
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    last_heartbeat = bridge.frames(cob=MASTER_HB)[-1][0]
    stop = max(sim[n].quick_stop_time(t0) for n in (1, 2, 3)) - last_heartbeat
    consumer = sim[1].consumer_time
    assert consumer <= stop <= consumer + 0.1
    assert all(sim[n].node.nmt.state == 'PRE-OPERATIONAL' for n in (1, 2, 3))
    assert all(sim[n].error_code == 0x8130 for n in (1, 2, 3))
    bridge.core.drives.producing = True           # the bridge comes back
    assert bridge.wait(lambda: bridge.core.mode == 'quick_stop', 1.0)
    reason = bridge.core.reason
    assert 'EMCY 0x8130' in reason or 'left OPERATION ENABLED' in reason
    time.sleep(0.2)
    assert all(sim[n].state == c.QUICK_STOP_ACTIVE for n in (1, 2, 3))   # nothing re-enabled
    res = bridge.call('recover')
    assert res.success, res.message
    assert all(sim[n].state == c.OPERATION_ENABLED for n in (1, 2, 3))


FAULTS = [
    ('emcy', lambda sim: sim.inject_emcy(0x4310), 'EMCY 0x4310'),
    ('fault', lambda sim: sim.inject_fault(0x2310), 'EMCY 0x2310'),
    ('bus error', lambda sim: sim.inject_bus_error(), 'bus error'),
    # a drive gone silent: its TPDOs are missed first (tpdo_timeout_cycles), then its heartbeat
    ('heartbeat', lambda sim: sim.inject_heartbeat_loss(), 'no position TPDO for the last 3'),
]


@pytest.mark.parametrize('name, inject, words', FAULTS, ids=[f[0] for f in FAULTS])
def test_fault_quick_stops_every_drive_and_latches(bridge, name, inject, words):
    bridge.up()
    period = bridge.values['heartbeat_period']
    timeout = bridge.values['heartbeat_timeout']
    sim = bridge.core.sim
    t0 = time.monotonic()
    inject(sim[2])
    assert bridge.wait(lambda: bridge.core.mode == 'quick_stop', 2.0)
    assert words in bridge.core.reason and 'drive 2' in bridge.core.reason
    others = [1, 3] if name == 'heartbeat' else [1, 2, 3]
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in others), 1.0)
    stop = max(sim[n].quick_stop_time(t0) for n in others) - t0
    bound = period + (timeout if name == 'heartbeat' else 0.0)
    print(f'{name}: quick stop on all drives {stop * 1e3:.1f} ms after injection '
          f'(bound {bound * 1e3:.0f} ms)')
    assert stop <= bound

    def reported():
        return any(d['node_id'] == 2 and words in d['fault']
                   for d in bridge.side.stats()['drives'])

    assert bridge.wait(reported, 2.0)
    assert bridge.wait(lambda: bridge.state['mode'] == 'quick_stop', 1.0)
    held = bridge.angles()
    bridge.command(held + 0.01)
    time.sleep(0.1)
    assert bridge.core.mode == 'quick_stop'
    assert np.allclose(bridge.angles(), held, atol=1e-3)
    assert not bridge.call('enable').success
    if name == 'heartbeat':
        assert bridge.wait(lambda: bridge.core.drives.heartbeat_age(2) > timeout, 2.0)
        res = bridge.call('recover')
        assert not res.success and 'heartbeat' in res.message
        # cut off longer than its consumer time, the drive has lost its master too
        assert bridge.wait(lambda: any(e[1] == 'MASTER HEARTBEAT LOST' for e in sim[2].events),
                           2.0)
        sim[2].reconnect()
        assert bridge.wait(lambda: bridge.core.drives.heartbeat_age(2) < 0.5 * timeout, 2.0)
    res = bridge.call('recover')
    assert res.success, res.message
    assert bridge.core.mode == 'run'
    assert all(st.cia402_state == c.OPERATION_ENABLED
               for st in bridge.core.drives.snapshot().values())
    q = bridge.capture()
    bridge.stream(lambda k: q + 0.01, 20)
    assert bridge.wait(lambda: np.allclose(bridge.angles(), q + 0.01, atol=2e-4), 1.0)


@pytest.mark.parametrize('cls, data, state, stops', [
    (ce.BUS_OFF, bytes(8), ce.OFF, True),
    (ce.CONTROLLER, bytes([0, ce.TX_PASSIVE, 0, 0, 0, 0, 0, 0]), ce.PASSIVE, True),
    (ce.CONTROLLER, bytes([0, ce.RX_WARNING, 0, 0, 0, 0, 0, 0]), ce.WARNING, False),
], ids=['bus-off', 'error-passive', 'error-warning'])
def test_controller_states_from_error_frames(bridge, cls, data, state, stops):
    bridge.up()
    bridge.capture()
    t0 = time.monotonic()
    bridge.core.sim[1].inject_bus_error(cls, data)

    def diag():
        return bridge.side.stats()['controller_state'] == state

    assert bridge.wait(diag, 2.0)
    if stops:
        assert bridge.wait(lambda: bridge.core.mode == 'quick_stop', 1.0)
        assert state in bridge.core.reason
        sim = bridge.core.sim
        assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    else:
        time.sleep(0.1)
        assert bridge.core.mode == 'run'


def test_estop_quick_stops_all_drives(bridge):
    bridge.up()
    t0 = time.monotonic()
    bridge.estop(True)
    sim = bridge.core.sim
    assert bridge.wait(lambda: all(sim[n].quick_stop_time(t0) for n in (1, 2, 3)), 1.0)
    assert 'emergency stop' in bridge.core.reason
    assert not bridge.call('recover').success        # estop still active
    bridge.estop(False)
    assert bridge.wait(lambda: not bridge.core.estop, 2.0)
    assert bridge.call('recover').success


def test_watchdog_stops_and_holds(bridge):
    bridge.up()
    q = bridge.capture()
    bridge.stream(lambda k: q + 0.002 * k, 39)            # a moving command stream ...
    bridge.command(q + 0.002 * 39)
    t_last = time.monotonic()                              # ... sent last now
    assert bridge.wait(lambda: bridge.core.follower.watchdog, 2.0)   # ... that stops
    # no earlier than command_timeout after it (it cannot have arrived before it was sent)
    assert time.monotonic() - t_last > bridge.values['command_timeout'] - 1e-3
    time.sleep(0.05)
    held = bridge.angles()
    time.sleep(0.1)
    assert np.allclose(bridge.angles(), held, atol=1e-9)
    assert bridge.wait(lambda: bridge.state['watchdog'] and bridge.state['mode'] == 'run', 1.0)


def test_a_stream_that_does_not_start_at_the_drives_is_ignored(bridge):
    bridge.up()
    q = bridge.angles()
    bridge.stream(lambda k: q + 0.5, 20)
    assert bridge.core.mode == 'run' and bridge.core.follower.waiting
    assert np.allclose(bridge.angles(), q, atol=1e-9)
    assert bridge.wait(lambda: bridge.state['waiting'] and not bridge.state['captured'], 1.0)
    bridge.capture(q)
    assert not bridge.core.follower.waiting


def test_a_jump_by_the_bridge_clock_halts_whatever_its_stamp(bridge):
    """+8 rad with the stamp of now + 1e6 s; the drives never move toward it."""
    bridge.up()
    q = bridge.capture()
    bridge.command(q + np.array([8.0, 0.0, 0.0]), stamp=time.time() + 1e6)
    assert bridge.wait(lambda: bridge.core.mode == 'halted', 1.0)
    assert 'jumps' in bridge.core.reason and "bridge's time" in bridge.core.reason
    time.sleep(0.2)
    assert np.allclose(bridge.angles(), q, atol=1e-3)
    assert bridge.state['mode'] == 'halted'
    assert bridge.call('enable').success
    bridge.capture(q)
    bridge.command(q, qd=(0.0, 99.0, 0.0))
    assert bridge.wait(lambda: bridge.core.mode == 'halted', 1.0)
    assert 'exceeds winches.max_velocity' in bridge.core.reason
    assert bridge.call('halt').success and bridge.call('enable').success


def test_chatter_halts(bridge):
    """Two targets 0.28 rad apart alternating at 200 Hz: halted within five reversals, the
    targets never moving toward the chatter faster than the acceleration limit allows."""
    bridge.up()
    q = bridge.capture()
    sent = []
    for k in range(30):
        if bridge.core.mode == 'halted':
            break
        bridge.command(q + np.array([0.28 * (k % 2), 0.0, 0.0]))
        sent.append(time.monotonic())
        time.sleep(0.005)
    assert bridge.wait(lambda: bridge.core.mode == 'halted', 1.0)
    assert 'reversed' in bridge.core.reason
    halted = bridge.when(lambda state: state['mode'] == 'halted')
    assert len([t for t in sent if t < halted]) <= 7       # the sixth command's reversal
    time.sleep(0.1)
    # at the acceleration limit from rest, over the time from the first command to the halt
    # and the cycle that applies it (0.18 rad over the ~30 ms five reversals take at 200 Hz)
    span = halted - sent[0] + 2 * bridge.core.limits.cycle
    bound = 0.5 * bridge.core.limits.max_acceleration * span ** 2
    assert np.max(np.abs(bridge.angles() - q)) <= bound + 1e-3


def test_a_command_outside_the_winch_range_halts():
    b = Bridge(**{'simulation.initial_angles': [399.9, 0.0, 0.0]})
    try:
        b.up()
        q = b.capture()
        b.stream(lambda k: q + np.array([0.02 * (k + 1), 0.0, 0.0]), 10)
        assert b.wait(lambda: b.core.mode == 'halted', 1.0)
        assert 'outside the winch range' in b.core.reason
        assert np.max(b.angles()) <= 400.0 + 1e-3
    finally:
        b.close()


def test_a_missing_drive_is_named_and_configure_can_be_retried():
    """Drives 1 and 2 on the bus as external devices (as hardware would be); 3 is missing."""
    b = Bridge(simulate_drives=False, boot_timeout=0.3)
    devices = SimulatedDrives(b.channel, [1, 2])
    try:
        devices.boot()
        why = b.configure()
        assert 'no boot-up or heartbeat from drive node id(s) [3]' in why
        late = SimulatedDrives(b.channel, [3])   # the third drive is powered on
        try:
            late.boot()
            assert b.configure() == ''
            assert b.activate() == ''
            assert devices[1].od_value(c.MODES_DISPLAY) == c.MODE_CSP
        finally:
            b.shutdown()
            late.close()
    finally:
        devices.close()
        b.close()


def test_drives_with_only_what_cia402_requires(tmp_path):
    """External drives from an EDS without 0x1006, 0x60C2 and the other optional objects: the
    bridge, not told of it, configures them with a warning naming each missing object."""
    eds = without(tmp_path, OPTIONAL_OBJECTS)
    b = Bridge(simulate_drives=False)
    devices = SimulatedDrives(b.channel, [1, 2, 3], eds=eds)
    try:
        devices.boot()
        assert b.configure() == ''
        warnings = b.core.drives.warnings
        assert any('0x1006' in w and 'drive 1' in w for w in warnings), warnings
        assert any('0x60C2' in w and 'drive 3' in w for w in warnings), warnings
        assert b.activate() == ''
        q = b.capture()
        b.stream(lambda k: q + 0.01, 20)
        assert b.wait(lambda: np.allclose(b.angles(), q + 0.01, atol=2e-4), 1.0)
        assert not devices[2].has(c.INTERPOLATION_PERIOD)
    finally:
        b.close()
        devices.close()


@pytest.mark.parametrize('missing, words', [
    ((0x1016,), '0x1016:01'), ((0x6007,), '0x6007'), ((0x607A,), '0x607A'),
])
def test_an_eds_that_lacks_a_required_object_is_refused_before_the_bus(tmp_path, missing, words):
    eds = without(tmp_path, missing)
    b = Bridge(**{'drives.eds': [eds], 'simulate_drives': False, 'boot_timeout': 0.2})
    try:
        n0 = len(b.sniffer.frames)
        why = b.configure()
        assert words in why and 'drive 1' in why
        assert len(b.sniffer.frames) == n0          # nothing was sent
        if missing[0] in (0x1016, 0x6007):
            b.set(**{'drives.allow_unsupervised': True})
            devices = SimulatedDrives(b.channel, [1, 2, 3], eds=eds)
            try:
                devices.boot()
                assert b.configure() == ''
                assert any('allow_unsupervised' in w for w in b.core.drives.warnings)
                b.shutdown()
            finally:
                devices.close()
    finally:
        b.close()


def _cycle(bridge, now):
    """One cycle at the time ``now`` passed (s, monotonic), then a real period for the drives'
    threads to answer its SYNC, as the loop would leave them."""
    bridge.core.cycle(now=now)
    time.sleep(0.005)


def _cycles_by_hand(bridge):
    """Stop the SYNC loop: the test runs the cycles, at the times it passes (s, monotonic)."""
    bridge.side.loop.stop()
    t = time.monotonic()
    for k in range(5):
        _cycle(bridge, t + 0.005 * k)
    return t + 0.02


def test_a_short_stall_is_counted_and_the_bridge_goes_on(bridge):
    """A cycle 85 ms after the last (more than half the 150 ms consumer time, less than it with
    the 50 ms heartbeat period before): the drives still heard the master; the bridge goes on."""
    bridge.up()
    bridge.capture()
    t = _cycles_by_hand(bridge)
    stalls = bridge.core.stalls
    _cycle(bridge, t + 0.085)
    assert bridge.core.stalls == stalls + 1
    _cycle(bridge, t + 0.09)
    assert bridge.core.mode == 'run', bridge.core.reason
    assert any('stalled for 85 ms' in text for _, (level, text) in
               [(n, a) for n, a in bridge.told if n == 'log'])


def test_a_stalled_bridge_quick_stops_when_it_resumes(bridge):
    """A cycle 120 ms after the last: with a heartbeat period before the stall, the consumer
    time may have run out and the drives may have stopped by themselves; the bridge must not
    re-enable them."""
    bridge.up()
    bridge.capture()
    t = _cycles_by_hand(bridge)
    _cycle(bridge, t + 0.12)
    assert bridge.core.mode == 'quick_stop'
    assert 'stalled for 120 ms' in bridge.core.reason


def test_an_estop_during_a_catch_up_ends_it(bridge):
    """The drives trail a command by a few rad when the emergency stop comes."""
    bridge.up()
    q0 = bridge.capture()
    time.sleep(0.3)                                   # 0.3 s of silence (watchdog)
    bridge.stream(lambda k: q0 + np.array([8.0, -4.0, 2.0]), 3)
    assert bridge.wait(lambda: bridge.core.follower.lag > 1.0, 1.0), bridge.core.reason
    bridge.estop(True)
    assert bridge.wait(lambda: bridge.core.mode == 'quick_stop', 1.0)
    assert bridge.core.follower.lag == 0.0
    n = bridge.core.follower.catch_up_cycles
    time.sleep(0.1)
    assert bridge.core.follower.catch_up_cycles == n
    bridge.estop(False)
