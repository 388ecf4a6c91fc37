# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Drive layer without a bus: CiA 402 tables, unit conversion, backends by name."""

import math

from hypothesis import given, strategies as st
import pytest

from cdpc_ros.drives import backend, BusUnavailable, cia402 as c, DriveConfigError
from cdpc_ros.drives.master import DriveConfig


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

    from cdpc_ros.drives.od import sim_dictionary
    from cdpc_ros.drives.pdo import PdoLayout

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

    from cdpc_ros.drives.pdo import Frame

    f = Frame(arbitration_id=0x181, data=[1, 2, 3], channel='x', timestamp=12.5)
    g = copy.deepcopy(f)
    assert isinstance(g, Frame) and g.equals(f) and g.channel == 'x'
    assert g.equals(can.Message(arbitration_id=0x181, data=[1, 2, 3], channel='x',
                                timestamp=12.5))
    g.data[0] = 9
    assert f.data[0] == 1
