# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The object dictionary of a CiA 402 winch drive, as far as the bridge uses it.

The master (canopen RemoteNode) and the simulated drives (canopen LocalNode) both use it. A real
drive has more objects; every object here is standard CiA 301 / CiA 402, so a vendor EDS can
replace this dictionary (parameter ``drives.eds``).
"""

from canopen import objectdictionary as odm
from canopen.objectdictionary import datatypes as dt

from . import cia402 as c


def _var(name, index, subindex, data_type, access='rw', default=0, mappable=False):
    v = odm.ODVariable(name, index, subindex)
    v.data_type, v.access_type, v.default, v.pdo_mappable = data_type, access, default, mappable
    return v


def _record(od, name, index, members):
    rec = odm.ODRecord(name, index)
    for sub, (mname, data_type, access, default) in enumerate(members):
        rec.add_member(_var(mname, index, sub, data_type, access, default))
    od.add_object(rec)


def cia402_dictionary(node_id):
    """Build the dictionary for one drive; PDO COB-IDs use the predefined connection set."""
    od = odm.ObjectDictionary()
    od.node_id = node_id
    for name, index, data_type, access, default, mappable in (
        ('Device type', c.DEVICE_TYPE, dt.UNSIGNED32, 'ro', c.DEVICE_TYPE_402, False),
        ('Error register', c.ERROR_REGISTER, dt.UNSIGNED8, 'ro', 0, False),
        ('Communication cycle period', c.COMM_CYCLE_PERIOD, dt.UNSIGNED32, 'rw', 0, False),
        ('Producer heartbeat time', c.PRODUCER_HEARTBEAT_TIME, dt.UNSIGNED16, 'rw', 0, False),
        ('Error code', c.ERROR_CODE, dt.UNSIGNED16, 'ro', 0, True),
        ('Controlword', c.CONTROLWORD, dt.UNSIGNED16, 'rw', 0, True),
        ('Statusword', c.STATUSWORD, dt.UNSIGNED16, 'ro', 0, True),
        ('Quick stop option code', c.QUICK_STOP_OPTION, dt.INTEGER16, 'rw', 6, False),
        ('Modes of operation', c.MODES_OF_OPERATION, dt.INTEGER8, 'rw', 0, True),
        ('Modes of operation display', c.MODES_DISPLAY, dt.INTEGER8, 'ro', 0, True),
        ('Position actual value', c.POSITION_ACTUAL, dt.INTEGER32, 'ro', 0, True),
        ('Following error window', c.FOLLOWING_ERROR_WINDOW, dt.UNSIGNED32, 'rw', 0, False),
        ('Velocity actual value', c.VELOCITY_ACTUAL, dt.INTEGER32, 'ro', 0, True),
        ('Torque actual value', c.TORQUE_ACTUAL, dt.INTEGER16, 'ro', 0, True),
        ('Target position', c.TARGET_POSITION, dt.INTEGER32, 'rw', 0, True),
        ('Max motor speed', c.MAX_MOTOR_SPEED, dt.UNSIGNED32, 'rw', 0, False),
        ('Profile acceleration', c.PROFILE_ACCELERATION, dt.UNSIGNED32, 'rw', 0, False),
        ('Quick stop deceleration', c.QUICK_STOP_DECELERATION, dt.UNSIGNED32, 'rw', 0, False),
        ('Velocity offset', c.VELOCITY_OFFSET, dt.INTEGER32, 'rw', 0, True),
        ('Supported drive modes', c.SUPPORTED_MODES, dt.UNSIGNED32, 'ro', 1 << (c.MODE_CSP - 1),
         False),
    ):
        od.add_object(_var(name, index, 0, data_type, access, default, mappable))
    _record(od, 'Identity object', c.IDENTITY, [
        ('Number of entries', dt.UNSIGNED8, 'ro', 4), ('Vendor-ID', dt.UNSIGNED32, 'ro', 0),
        ('Product code', dt.UNSIGNED32, 'ro', 0x402), ('Revision number', dt.UNSIGNED32, 'ro', 1),
        ('Serial number', dt.UNSIGNED32, 'ro', node_id)])
    for n in range(4):
        _record(od, f'RPDO{n + 1} communication parameter', c.RPDO_COMM + n, [
            ('Highest sub-index supported', dt.UNSIGNED8, 'ro', 2),
            ('COB-ID used by RPDO', dt.UNSIGNED32, 'rw', 0x200 + 0x100 * n + node_id),
            ('Transmission type', dt.UNSIGNED8, 'rw', 255)])
        _record(od, f'TPDO{n + 1} communication parameter', c.TPDO_COMM + n, [
            ('Highest sub-index supported', dt.UNSIGNED8, 'ro', 6),
            ('COB-ID used by TPDO', dt.UNSIGNED32, 'rw', 0x180 + 0x100 * n + node_id),
            ('Transmission type', dt.UNSIGNED8, 'rw', 255),
            ('Inhibit time', dt.UNSIGNED16, 'rw', 0), ('Reserved', dt.UNSIGNED8, 'rw', 0),
            ('Event timer', dt.UNSIGNED16, 'rw', 0), ('SYNC start value', dt.UNSIGNED8, 'rw', 0)])
        for base, kind in ((c.RPDO_MAP, 'RPDO'), (c.TPDO_MAP, 'TPDO')):
            _record(od, f'{kind}{n + 1} mapping parameter', base + n,
                    [('Number of mapped objects', dt.UNSIGNED8, 'rw', 0)]
                    + [(f'Mapping entry {k}', dt.UNSIGNED32, 'rw', 0) for k in range(1, 9)])
    return od
