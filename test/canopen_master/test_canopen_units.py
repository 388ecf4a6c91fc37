# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Drive layer without a bus: CiA 402 tables, unit conversion, backends by name."""

import math
import os

from hypothesis import given, strategies as st
import pytest

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.backends import backend
from cdpc_ros.canopen_master.errors import BusUnavailable, DriveConfigError
from cdpc_ros.canopen_master.master import DriveConfig
from cdpc_ros.canopen_master.sync_history import SyncHistory


@pytest.mark.parametrize('statusword, state', [
    (0x0000, c.NOT_READY), (0x0040, c.SWITCH_ON_DISABLED), (0x0231, c.READY),
    (0x0233, c.SWITCHED_ON), (0x0637, c.OPERATION_ENABLED), (0x0017, c.QUICK_STOP_ACTIVE),
    (0x001F, c.FAULT_REACTION), (0x0008, c.FAULT), (0x2218, c.FAULT),
])
def test_statusword_decoding_follows_the_cia402_table(statusword, state):
    assert c.state_of(statusword) == state


@pytest.mark.parametrize('state, controlword, after', [
    (c.SWITCH_ON_DISABLED, c.CW_SHUTDOWN, c.READY),                  # transition 2
    (c.READY, c.CW_SWITCH_ON, c.SWITCHED_ON),                        # 3
    (c.SWITCHED_ON, c.CW_ENABLE_OPERATION, c.OPERATION_ENABLED),     # 4
    (c.OPERATION_ENABLED, c.CW_SWITCH_ON, c.SWITCHED_ON),            # 5
    (c.SWITCHED_ON, c.CW_SHUTDOWN, c.READY),                         # 6
    (c.READY, c.CW_DISABLE_VOLTAGE, c.SWITCH_ON_DISABLED),           # 7
    (c.OPERATION_ENABLED, c.CW_SHUTDOWN, c.READY),                   # 8
    (c.OPERATION_ENABLED, c.CW_DISABLE_VOLTAGE, c.SWITCH_ON_DISABLED),  # 9
    (c.OPERATION_ENABLED, c.CW_QUICK_STOP, c.QUICK_STOP_ACTIVE),     # 11
    (c.QUICK_STOP_ACTIVE, c.CW_DISABLE_VOLTAGE, c.SWITCH_ON_DISABLED),  # 12
    (c.FAULT, c.CW_FAULT_RESET, c.SWITCH_ON_DISABLED),               # 15
    (c.QUICK_STOP_ACTIVE, c.CW_ENABLE_OPERATION, c.OPERATION_ENABLED),  # 16
    (c.FAULT, c.CW_ENABLE_OPERATION, c.FAULT),                       # no way out but reset
    (c.SWITCH_ON_DISABLED, c.CW_ENABLE_OPERATION, c.SWITCH_ON_DISABLED),  # no skipping
])
def test_power_state_machine_transitions(state, controlword, after):
    assert c.next_transition(state, controlword) == after
    # the statusword a drive reports in the new state decodes back to it
    assert c.state_of(c.STATUSWORD_OF[after]) == after


@given(q=st.floats(-400, 400), cpr=st.integers(256, 1 << 20), ratio=st.floats(1, 100),
       sign=st.sampled_from([1, -1]), offset=st.integers(-10**6, 10**6))
def test_counts_round_trip_within_one_count(q, cpr, ratio, sign, offset):
    cfg = DriveConfig(1, cpr, ratio, sign, offset, 1.0)
    back = cfg.to_rad(cfg.to_counts(q))
    assert abs(back - q) <= 0.5 / abs(cfg.counts_per_rad) + 1e-12
    # a positive winch angle moves the counts the configured way
    assert (cfg.to_counts(q + 1.0) - cfg.to_counts(q)) * sign > 0


def test_counts_by_hand():
    cfg = DriveConfig(2, 4096, 10.0, -1, 1000, 1.27)
    assert cfg.to_counts(2 * math.pi) == -40960 + 1000       # one winch turn, ten motor turns
    assert cfg.effort(500) == pytest.approx(-0.5 * 1.27 * 10.0)


@pytest.mark.parametrize('kwargs, words', [
    (dict(node_id=0), 'not in 1..127'), (dict(counts_per_revolution=0), 'counts_per_revolution'),
    (dict(gear_ratio=-1.0), 'gear_ratio'), (dict(sign=0), 'sign'),
    (dict(rated_torque=math.nan), 'rated_torque'),
])
def test_bad_drive_config(kwargs, words):
    args = dict(node_id=1, counts_per_revolution=4096, gear_ratio=10.0, sign=1, offset=0,
                rated_torque=1.0)
    args.update(kwargs)
    with pytest.raises(DriveConfigError, match=words):
        DriveConfig(**args)


def test_backends_by_name():
    assert backend('virtual').can_simulate and not backend('socketcan').can_simulate
    bus = backend('virtual').open('units', 1000000)
    bus.shutdown()
    with pytest.raises(BusUnavailable, match='unknown CAN interface'):
        backend('carrier_pigeon')
    with pytest.raises(BusUnavailable):
        backend('')


def test_pdo_layout_packs_what_canopen_encodes():
    """PdoLayout against canopen's own per-variable encoding of the same mapped PDO."""
    import canopen

    from cdpc_ros.canopen_master.od import sim_dictionary
    from cdpc_ros.canopen_master.pdo import PdoLayout

    node = canopen.LocalNode(5, sim_dictionary(5))
    tpdo = node.tpdo[1]
    tpdo.clear()
    tpdo.cob_id = 0x185
    for index in (c.STATUSWORD, c.POSITION_ACTUAL, c.TORQUE_ACTUAL):
        tpdo.add_variable(index)
    values = {c.STATUSWORD: 0x1637, c.POSITION_ACTUAL: -123456, c.TORQUE_ACTUAL: -321}
    for var in tpdo:
        var.raw = values[var.index]
    layout = PdoLayout(tpdo)
    assert layout.pack(values) == bytes(tpdo.data)
    assert layout.unpack(bytes(tpdo.data)) == values
    assert layout.cob_id == tpdo.cob_id
    tpdo.clear()
    tpdo.add_variable(c.CONTROLWORD)
    tpdo.map[0].length = 8   # a partial object: not a whole number
    with pytest.raises(ValueError, match='not a whole byte-aligned number'):
        PdoLayout(tpdo)


def test_frame_deep_copy_is_an_equal_independent_frame():
    import copy

    import can

    from cdpc_ros.canopen_master.pdo import Frame

    f = Frame(arbitration_id=0x181, data=[1, 2, 3], channel='x', timestamp=12.5)
    g = copy.deepcopy(f)
    assert isinstance(g, Frame) and g.equals(f) and g.channel == 'x'
    assert g.equals(can.Message(arbitration_id=0x181, data=[1, 2, 3], channel='x',
                                timestamp=12.5))
    g.data[0] = 9
    assert f.data[0] == 1


@pytest.mark.parametrize('rate, value, index', [
    (200.0, 5, -3), (500.0, 2, -3), (1000.0, 1, -3), (100.0, 1, -2), (400.0, 25, -4),
    (1.0, 1, 0), (333.3333, 3, -3), (125.0, 8, -3),
])
def test_interpolation_period_by_hand(rate, value, index):
    from cdpc_ros.canopen_master.od import interpolation_period

    assert interpolation_period(rate) == (value, index)
    assert value * 10.0 ** index == pytest.approx(1.0 / rate, rel=1e-3)


def test_a_rate_0x60c2_cannot_hold_is_refused_with_the_nearest_that_work():
    from cdpc_ros.canopen_master.od import interpolation_period

    with pytest.raises(ValueError, match=r'300 Hz.*3\.33333 ms.*294\.118 Hz or 303\.03 Hz'):
        interpolation_period(300.0)
    for near in (294.1176470588235, 303.030303030303):
        interpolation_period(near)                # the suggestions do work


def test_the_shipped_eds_has_every_object_the_bridge_uses(tmp_path):
    from cdpc_ros.canopen_master import od
    from helpers.eds import without

    assert od.check_dictionary(od.sim_dictionary(3), 3) == []
    minimal = od.load(without(tmp_path, [0x1006, 0x60C2]), 3)
    missing = od.check_dictionary(minimal, 3)
    assert any(m.startswith('0x1006') for m in missing)
    assert sum(m.startswith('0x60C2') for m in missing) == 2
    with pytest.raises(DriveConfigError, match=r'drive 3 .*0x6064 .*missing'):
        od.check_dictionary(od.load(without(tmp_path, [0x6064], 'b.eds'), 3), 3)
    # supervision objects are required unless unsupervised drives are allowed
    lax = od.load(without(tmp_path, [0x1016, 0x6007], 'c.eds'), 3)
    with pytest.raises(DriveConfigError, match='0x1016:01.*0x6007'):
        od.check_dictionary(lax, 3)
    assert len(od.check_dictionary(lax, 3, allow_unsupervised=True)) == 2


def test_an_eds_with_the_wrong_access_or_mapping_is_refused(tmp_path):
    import configparser

    from cdpc_ros.canopen_master import od

    eds = configparser.RawConfigParser()
    eds.optionxform = str
    from cdpc_ros.paths import config_path

    eds.read(config_path(od.SIM_EDS))
    eds.set('607A', 'AccessType', 'ro')              # target position not writable
    eds.set('6041', 'PDOMapping', '0x0')             # statusword not mappable
    path = tmp_path / 'bad.eds'
    with open(path, 'w') as f:
        eds.write(f)
    with pytest.raises(DriveConfigError, match=r'0x607A .*not writable.*0x6041 .*not PDO'):
        od.check_dictionary(od.load(path, 1), 1)
    with pytest.raises(DriveConfigError, match='cannot read the EDS'):
        od.load(tmp_path / 'none.eds', 1)


@pytest.mark.parametrize('cls, data, state, stop, words', [
    (0x040, bytes(8), 'bus-off', True, 'bus off'),
    (0x004, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]), 'error-passive', True, 'TX error passive'),
    (0x004, bytes([0, 0x10, 0, 0, 0, 0, 0, 0]), 'error-passive', True, 'RX error passive'),
    (0x004, bytes([0, 0x08, 0, 0, 0, 0, 0, 0]), 'error-warning', False, 'TX error warning'),
    (0x004, bytes([0, 0x40, 0, 0, 0, 0, 0, 0]), 'error-active', False, 'back to error active'),
    (0x004, bytes([0, 0x01, 0, 0, 0, 0, 0, 0]), None, True, 'RX buffer overflow'),
    (0x100, bytes(8), 'error-active', False, 'controller restarted'),
    (0x002, bytes(8), None, False, 'lost arbitration'),
    (0x020, bytes(8), None, True, 'no acknowledge'),
    (0x088, bytes(8), None, True, 'protocol violation, bus error'),
    (0x200, bytes([0, 0, 0, 0, 0, 0, 97, 12]), None, False, 'unknown'),
])
def test_socketcan_error_frames_decoded(cls, data, state, stop, words):
    import can

    from cdpc_ros.canopen_master.can_errors import decode

    e = decode(can.Message(is_error_frame=True, arbitration_id=0x20000000 | cls,
                           is_extended_id=True, data=data))
    assert (e.state, e.stop) == (state, stop)
    assert words in e.text and f'0x{cls:08X}' in e.text
    if cls & 0x200:
        assert e.counters == (97, 12)


@pytest.mark.parametrize('channel, group, port', [
    ('239.74.163.2', '239.74.163.2', 43113), ('239.74.163.2:43120', '239.74.163.2', 43120),
    ('ff15:7079:7468:6f6e:6465:6d6f:6d63:6173', 'ff15:7079:7468:6f6e:6465:6d6f:6d63:6173',
     43113), ('[ff15::1]:5000', 'ff15::1', 5000),
])
def test_udp_channels_with_a_port(channel, group, port):
    from cdpc_ros.canopen_master.backends import split_udp_channel

    assert split_udp_channel(channel) == (group, port)


def test_udp_channel_errors():
    from cdpc_ros.canopen_master.backends import split_udp_channel

    with pytest.raises(BusUnavailable, match='port must be a number'):
        split_udp_channel('239.1.1.1:x')
    with pytest.raises(BusUnavailable, match='not in 1..65535'):
        split_udp_channel('239.1.1.1:70000')


def test_a_udp_bus_gets_the_frames_of_the_others_not_its_own():
    """Like SocketCAN: what a bus sends reaches every other bus of the group, not itself.

    Two buses send the same bytes (the same id, data and time stamp): each gets the other's.
    """
    import can

    port = 43000 + os.getpid() % 500
    a = backend('udp_multicast').open(f'239.74.163.9:{port}', 1_000_000)
    b = backend('udp_multicast').open(f'239.74.163.9:{port}', 1_000_000)
    try:
        for k in range(20):
            a.send(can.Message(arbitration_id=0x180 + k % 3, data=[k, 1, 2], timestamp=k,
                               is_extended_id=False))
        b.send(can.Message(arbitration_id=0x80, data=b'', is_extended_id=False, timestamp=5.0))
        a.send(can.Message(arbitration_id=0x80, data=b'', is_extended_id=False, timestamp=5.0))
        got_b = [b.recv(2.0) for _ in range(21)]
        assert [m.arbitration_id for m in got_b[:20]] == [0x180 + k % 3 for k in range(20)]
        assert [list(m.data) for m in got_b[:20]] == [[k, 1, 2] for k in range(20)]
        assert got_b[20].arbitration_id == 0x80 and b.recv(0.3) is None
        m = a.recv(2.0)                                    # b's SYNC, not one of its own
        assert m is not None and m.arbitration_id == 0x80 and a.recv(0.3) is None
        assert a.own_frames_dropped == 21 and b.own_frames_dropped == 1
    finally:
        a.shutdown()
        b.shutdown()


def _drain(bus):
    n = 0
    while bus.recv(0.2) is not None:
        n += 1
    return n


def test_a_recording_udp_bus_holds_seconds_of_frames_and_counts_those_a_bus_lost():
    """A bus whose socket was enlarged loses nothing while its process reads none of 3000 frames
    (about 4 s of a 100 Hz crane's bus, over ten times what the default buffer of 208 kB
    holds); a bus with the default buffer drops the rest, and its count of lost frames is what
    it was sent less what it received."""
    import can
    import socket

    port = 43500 + os.getpid() % 400
    channel = f'239.74.163.10:{port}'
    tx, rx, plain = (backend('udp_multicast').open(channel, 1_000_000) for _ in range(3))
    try:
        assert rx.enlarge_receive_buffer() > 4 * 212992
        assert rx.frames_lost() == plain.frames_lost() == 0
        sent = 3000
        for k in range(sent):
            tx.send(can.Message(arbitration_id=0x181, data=k.to_bytes(4, 'little'),
                                is_extended_id=False))
        got, got_plain = _drain(rx), _drain(plain)
        assert got == sent and rx.frames_lost() == 0
        assert 0 < got_plain < sent
        assert plain.frames_lost() == sent - got_plain
    finally:
        for bus in (tx, rx, plain):
            bus.shutdown()
    with pytest.raises(LookupError, match='inode'):
        from cdpc_ros.canopen_master.backends import socket_drops

        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as unix:
            socket_drops(unix)


@pytest.mark.parametrize('kwargs, words', [
    (dict(node_id=0), 'master.node_id 0'), (dict(abort_option=7), 'abort_option 7'),
    (dict(consumer_time=0.04), 'must exceed master.heartbeat_period'),
    (dict(rate=5.0), 'shorter than one control period'),
    (dict(heartbeat_timeout=0.04), 'heartbeat_timeout'), (dict(rate=math.inf), 'rate'),
    (dict(heartbeat_period=0.0155), r'^heartbeat_period 0.0155 s is not a whole number'),
    (dict(master_heartbeat_period=0.0505, consumer_time=0.2),
     r'master.heartbeat_period 0.0505 s is not a whole'),
    (dict(consumer_time=0.1504), r'master.consumer_time 0.1504 s is not a whole'),
])
def test_bad_master_config(kwargs, words):
    from cdpc_ros.canopen_master.config import MasterConfig

    with pytest.raises(DriveConfigError, match=words):
        MasterConfig(**kwargs)
    assert MasterConfig().consumer_entry == (127 << 16) | 150


def test_eds_per_drive():
    from cdpc_ros.canopen_master.config import MasterConfig

    assert MasterConfig().eds_for(1, 3) is None
    assert MasterConfig(eds=('a.eds',)).eds_for(2, 3) == 'a.eds'
    assert MasterConfig(eds=('a', 'b', 'c')).eds_for(1, 3) == 'b'
    with pytest.raises(DriveConfigError, match='names 2 files for 3 drives'):
        MasterConfig(eds=('a', 'b')).eds_for(0, 3)


def test_a_drive_state_names_its_fault_in_order_of_precedence():
    """DriveState.fault_cause: heartbeat, then a new EMCY, FAULT, left enabled, the bus."""
    from cdpc_ros.canopen_master.drive_state import DriveState
    enabled = c.STATUSWORD_OF[c.OPERATION_ENABLED]
    fault = c.STATUSWORD_OF[c.FAULT]
    ok = DriveState(statusword=enabled)
    assert ok.fault_cause(0.01, 0.1, enabled=True) == ''
    assert ok.fault_cause(0.25, 0.1) == 'heartbeat lost (250 ms > 100 ms)'
    assert ok.fault_cause(math.inf, 0.1).startswith('heartbeat lost')
    emcy = DriveState(statusword=fault, emcy_code=0x2310, emcy_time=5.0)
    assert emcy.fault_cause(0.0, 0.1, since=4.0).startswith('EMCY 0x2310')
    assert emcy.fault_cause(0.0, 0.1, since=6.0) == 'drive in FAULT'      # EMCY already handled
    off = DriveState(statusword=c.STATUSWORD_OF[c.SWITCH_ON_DISABLED])
    assert off.fault_cause(0.0, 0.1) == ''
    assert 'left OPERATION ENABLED by itself' in off.fault_cause(0.0, 0.1, enabled=True)
    assert ok.fault_cause(0.0, 0.1, bus_error='CAN bus-off') == 'CAN bus-off'


def test_a_csp_axis_never_moves_its_clock_back():
    """CspAxis.advance at a time before the last (a plant sampling after a SYNC latched) is a
    no-op: the motion of the overlap is not integrated twice."""
    import threading

    from cdpc_ros.sim.csp_axis import CspAxis

    class Axis(CspAxis):
        state, target, _lock = c.OPERATION_ENABLED, 0, threading.RLock()

        def od_value(self, index, subindex=0):
            return c.MODE_CSP if index == c.MODES_DISPLAY else None

        def _fault(self, code):
            raise AssertionError(f'fault {code:#x}')

    def run(times):
        a = Axis(0.0, max_velocity=1e6, max_acceleration=1e9)
        a.target = 1000
        a._latch(0.0, 0.005)         # 1000 counts over one 5 ms cycle: 2e5 counts/s
        for t in times:
            a.advance(t)
        return a.position

    straight = run([0.001, 0.002, 0.003])
    assert straight == pytest.approx(600.0, abs=1e-6)              # 3 ms at 2e5 counts/s
    assert run([0.001, 0.002, 0.0015, 0.003]) == straight          # 1.5 ms: before 2 ms


def test_an_inline_bus_receives_in_the_senders_thread_and_a_virtual_one_hears_it():
    """backend('inline'): frames reach its listeners before send returns, on the sender's
    thread; an ordinary virtual bus of the same channel receives them as before."""
    import threading

    import can

    from cdpc_ros.canopen_master.backends import InlineBus

    channel = f'inline_units_{threading.get_ident()}'
    inline = backend('inline').open(channel, 1000000)
    plain = backend('virtual').open(channel, 1000000)
    got = []

    class Record(can.Listener):
        def on_message_received(self, msg):
            got.append((msg.arbitration_id, bytes(msg.data), threading.get_ident()))

    class Broken(can.Listener):
        def on_message_received(self, msg):
            raise RuntimeError('a listener that fails')

    try:
        assert isinstance(inline, InlineBus) and backend('inline').can_simulate
        inline.deliver_to([Broken(), Record()])        # one failing listener stops nothing
        plain.send(can.Message(arbitration_id=0x181, data=b'\x01\x02', is_extended_id=False))
        assert got == [(0x181, b'\x01\x02', threading.get_ident())]    # already, this thread
        inline.send(can.Message(arbitration_id=0x80, data=b'', is_extended_id=False))
        heard = plain.recv(1.0)
        assert heard is not None and heard.arbitration_id == 0x80
        assert len(got) == 1                            # its own frame is not received
    finally:
        inline.shutdown()
        plain.shutdown()


def test_a_tpdo_is_labelled_with_the_last_sync_before_it_arrived_not_before_it_was_handled():
    h = SyncHistory(keep=4)
    assert h.label(100.0, 100.0) == (0.0, 0.0) and h.last == 0.0      # no SYNC yet
    for t in (10.00, 10.01, 10.02):
        h.sent(t)
    # received 2 ms after the second SYNC, handled after the third: the second's answer
    assert h.label(10.012, 10.025) == (10.01, 10.00)
    assert h.label(10.021, 10.025) == (10.02, 10.01)
    assert h.label(10.001, 10.025) == (10.00, 0.0)      # the first kept has no known predecessor
    assert h.label(9.999, 10.025) == (0.0, 0.0)        # before every SYNC kept: answers none
    # a stamp that is not the wall clock (missing, in the future, too old): the last SYNC sent
    for stamp in (None, 0.0, 10.5, 8.0):
        assert h.label(stamp, 10.025) == (10.02, 10.01)
    h.unsent()                                          # the bus refused the third
    assert h.last == 10.01 and h.label(10.021, 10.025) == (10.01, 10.00)
    for t in (10.02, 10.03, 10.04):
        h.sent(t)
    assert h.label(10.005, 10.045) == (0.0, 0.0)        # 10.00 fell out of the 4 kept
    assert h.label(10.0105, 10.045) == (10.01, 0.0)
    h.sent(10.03)                                       # a clock step back keeps the order
    assert h.last > 10.04 and h.label(10.06, 10.07) == (h.last, 10.04)


def test_unanswered_syncs_count_those_due_after_the_last_answer():
    h = SyncHistory(keep=8)
    for t in (1.00, 1.01, 1.02, 1.03):
        h.sent(t)
    assert h.unanswered(1.01) == 2 and h.unanswered(1.03) == 0
    assert h.unanswered(0.0) == 4                       # never answered: every one kept
    assert h.unanswered(1.00, due=1.025) == 2           # 1.03's answer is not due yet
    assert h.unanswered(1.02, due=1.015) == 0
