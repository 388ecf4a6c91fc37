# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Object dictionaries: the drive's EDS, the objects the bridge needs, and checks before the bus.

A drive's object dictionary comes from its EDS file (parameter ``drives.eds``); without one the
bridge uses the shipped EDS of the simulated drives (``config/eds/cdpc_sim_drive.eds``), which
holds every object of :data:`REQUIRED` and :data:`OPTIONAL`. :func:`check_dictionary` says, from
the EDS alone, what a drive lacks for the bridge; the same objects are listed in
docs/hardware.md.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import canopen

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.errors import DriveConfigError

#: The shipped EDS of the simulated drives, under config/.
SIM_EDS = 'eds/cdpc_sim_drive.eds'


@dataclass(frozen=True)
class Need:
    """One object (or sub-object) the bridge uses and how.

    ``access``: 'r' read by SDO, 'w' written by SDO; ``pdo``: 'rx' mapped into an RPDO, 'tx'
    into a TPDO; ``why`` is shown when it is missing.
    """

    index: int
    subindex: int
    access: str
    pdo: str
    why: str

    @property
    def name(self) -> str:
        """``0x1016:01`` or ``0x6040``."""
        return f'0x{self.index:04X}' + (f':{self.subindex:02X}' if self.subindex else '')


#: Objects a drive must have: without one the bridge refuses the drive at configure.
REQUIRED = (
    Need(c.DEVICE_TYPE, 0, 'r', '', 'device type (CiA 402 check)'),
    Need(c.PRODUCER_HEARTBEAT_TIME, 0, 'w', '', 'the drive\'s heartbeat producer time'),
    Need(c.CONSUMER_HEARTBEAT_TIME, 1, 'w', '', 'heartbeat consumer of the master (unless '
         'drives.allow_unsupervised)'),
    Need(c.ABORT_CONNECTION_OPTION, 0, 'w', '', 'what the drive does when the master is lost '
         '(unless drives.allow_unsupervised)'),
    Need(c.RPDO_COMM, 1, 'w', '', 'RPDO1 COB-ID'), Need(c.RPDO_COMM, 2, 'w', '', 'RPDO1 type'),
    Need(c.RPDO_MAP, 0, 'w', '', 'RPDO1 mapping'),
    Need(c.TPDO_COMM, 1, 'w', '', 'TPDO1 COB-ID'), Need(c.TPDO_COMM, 2, 'w', '', 'TPDO1 type'),
    Need(c.TPDO_MAP, 0, 'w', '', 'TPDO1 mapping'),
    Need(c.CONTROLWORD, 0, 'w', 'rx', 'controlword (RPDO1)'),
    Need(c.TARGET_POSITION, 0, 'w', 'rx', 'target position (RPDO1)'),
    Need(c.STATUSWORD, 0, 'r', 'tx', 'statusword (TPDO1)'),
    Need(c.POSITION_ACTUAL, 0, 'r', 'tx', 'position actual value (TPDO1)'),
    Need(c.MODES_OF_OPERATION, 0, 'w', '', 'mode 8, cyclic synchronous position'),
    Need(c.MODES_DISPLAY, 0, 'r', '', 'mode check'),
)

#: Objects the bridge uses where the drive has them: a missing one is a warning.
OPTIONAL = (
    Need(c.COMM_CYCLE_PERIOD, 0, 'w', '', 'communication cycle period (SYNC consumers)'),
    Need(c.INTERPOLATION_PERIOD, 1, 'w', '', 'CSP cycle, interpolation time period value'),
    Need(c.INTERPOLATION_PERIOD, 2, 'w', '', 'CSP cycle, interpolation time index'),
    Need(c.VELOCITY_ACTUAL, 0, 'r', 'tx', 'velocity actual value (TPDO2): winch velocity'),
    Need(c.TORQUE_ACTUAL, 0, 'r', 'tx', 'torque actual value (TPDO2): winch effort'),
    Need(c.TPDO_COMM + 1, 1, 'w', '', 'TPDO2 COB-ID'),
    Need(c.TPDO_COMM + 1, 2, 'w', '', 'TPDO2 type'),
    Need(c.TPDO_MAP + 1, 0, 'w', '', 'TPDO2 mapping'),
)

#: SDO abort codes of an object that is not there (CiA 301): object, sub-index.
MISSING_ABORTS = (0x06020000, 0x06090011)

#: Largest data of a classic CAN frame (bytes).
PDO_BYTES = 8


def load(path: str, node_id: int) -> canopen.ObjectDictionary:
    """Read an EDS (or DCF) for one node.

    Raises
    ------
    DriveConfigError
        If the file cannot be read or parsed.
    """
    try:
        return canopen.import_od(str(path), node_id)
    except Exception as err:  # noqa: B902 - canopen raises anything from configparser up
        raise DriveConfigError(f'cannot read the EDS {path!s} of drive {node_id}: '
                               f'{type(err).__name__}: {err}') from None


def sim_dictionary(node_id: int) -> canopen.ObjectDictionary:
    """Load the shipped EDS of the simulated drives for one node id."""
    from cdpc_ros.paths import config_path

    return load(config_path(SIM_EDS), node_id)


def entry(od: canopen.ObjectDictionary, index: int,
          subindex: int = 0) -> canopen.objectdictionary.ODVariable | None:
    """Return the ODVariable at index/subindex, or None."""
    try:
        obj = od[index]
    except KeyError:
        return None
    if isinstance(obj, canopen.objectdictionary.ODVariable):
        return obj if subindex == 0 else None
    try:
        return obj[subindex]
    except KeyError:
        return None


def _why_unusable(var, need):
    if var is None:
        return 'missing'
    if 'w' in need.access and var.access_type not in ('rw', 'wo', 'rww', 'rwr'):
        return f'not writable (access {var.access_type})'
    if 'r' in need.access and var.access_type not in ('ro', 'rw', 'const', 'rwr', 'rww'):
        return f'not readable (access {var.access_type})'
    if need.pdo and not var.pdo_mappable:
        return 'not PDO-mappable'
    return ''


def check_dictionary(od: canopen.ObjectDictionary, node_id: int,
                     allow_unsupervised: bool = False) -> list[str]:
    """Check what a drive's dictionary lacks for the bridge.

    Returns
    -------
    missing_optional : list of str
        Each optional object that is missing or unusable, with the reason (a warning).

    Raises
    ------
    DriveConfigError
        Naming every required object that is missing or unusable, and a PDO mapping that does
        not fit a classic CAN frame.
    """
    bad, optional = [], []
    supervision = (c.CONSUMER_HEARTBEAT_TIME, c.ABORT_CONNECTION_OPTION)
    for need in REQUIRED:
        why = _why_unusable(entry(od, need.index, need.subindex), need)
        if why and allow_unsupervised and need.index in supervision:
            optional.append(f'{need.name} {need.why}: {why}')
        elif why:
            bad.append(f'{need.name} ({need.why}): {why}')
    for need in OPTIONAL:
        why = _why_unusable(entry(od, need.index, need.subindex), need)
        if why:
            optional.append(f'{need.name} ({need.why}): {why}')
    for label, indices in (('RPDO1', (c.CONTROLWORD, c.TARGET_POSITION)),
                           ('TPDO1', (c.STATUSWORD, c.POSITION_ACTUAL)),
                           ('TPDO2', (c.VELOCITY_ACTUAL, c.TORQUE_ACTUAL))):
        size = sum(len(v) // 8 for v in (entry(od, i) for i in indices) if v is not None)
        if size > PDO_BYTES:
            bad.append(f'{label} would carry {size} bytes, more than a CAN frame\'s {PDO_BYTES}')
    if bad:
        raise DriveConfigError(f'drive {node_id} cannot be driven by the bridge; its object '
                               f'dictionary lacks: ' + '; '.join(bad))
    return optional


def interpolation_period(rate: float) -> tuple[int, int]:
    """0x60C2 (value, index) for a cycle of ``1 / rate`` s: ``value * 10**index`` s.

    The value is UNSIGNED8 (1..255) and the index an exponent of ten; the representation with
    the fewest digits that holds the period to 0.1 % is chosen (5 ms: 5 and -3).

    Raises
    ------
    ValueError
        If no value and index give the period to 0.1 %; the message names the nearest rates
        that work.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f'control_rate must be a finite rate > 0 Hz, got {rate!r}')
    period = 1.0 / rate
    for index in range(2, -10, -1):          # the fewest digits that hold the period
        value = round(period / 10.0 ** index)
        if 1 <= value <= 255 and abs(value * 10.0 ** index - period) <= 1e-3 * period:
            return value, index
    rates = sorted({1.0 / (v * 10.0 ** i) for i in range(-9, 3) for v in range(1, 256)},
                   key=lambda r: abs(r - rate))
    below = next((r for r in rates if r < rate), None)
    above = next((r for r in rates if r > rate), None)
    near = ' or '.join(f'{r:.6g} Hz' for r in (below, above) if r is not None)
    raise ValueError(f'control_rate {rate:g} Hz: its period {period * 1e3:.6g} ms has no '
                     f'0x60C2 interpolation time period (value 1..255 x 10^index s) within 0.1 %; '
                     f'nearest rates that have one: {near}')
