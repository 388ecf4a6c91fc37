# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""SDO configuration of one drive, as drive vendors document it (CiA 301 / CiA 402).

In order, with the drive in NMT pre-operational: the device type (402); mode 8 (cyclic
synchronous position); the CSP cycle in 0x60C2 (value, index) and 0x1006 (us), each where the
drive has it; the PDO mapping (RPDO1 controlword + target position, TPDO1 statusword + position
actual, TPDO2 velocity + torque actual where it has them, all synchronous, every other PDO
disabled); its heartbeat producer time (0x1017); its consumer of the master's heartbeat (0x1016:01)
and what it does when the master is lost (0x6007); then the mode it reports, its position and
statusword. A missing optional object is a warning naming it; a missing required one fails.
"""

from __future__ import annotations

from collections.abc import Callable

import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from cdpc_ros.canopen_master import cia402 as c
from cdpc_ros.canopen_master.errors import DriveConfigError, DriveNotResponding
from cdpc_ros.canopen_master.od import entry, MISSING_ABORTS
from cdpc_ros.canopen_master.pdo import PdoLayout
from cdpc_ros.canopen_master.config import MasterConfig


class DriveSdo:
    """SDO access to one drive with errors in the bridge's terms."""

    def __init__(self, node: canopen.RemoteNode, nid: int):
        self.node, self.nid = node, nid

    def read(self, index: int, subindex: int = 0) -> int:
        """Read an object (raises DriveNotResponding / DriveConfigError)."""
        return self._access(index, subindex)

    def write(self, index: int, value: int, subindex: int = 0, optional: bool = False) -> bool:
        """Write an object; with ``optional``, a missing object returns False instead."""
        return self._access(index, subindex, value, optional)

    def _access(self, index, subindex, value=None, optional=False):
        name = f'0x{index:04X}' + (f':{subindex:02X}' if subindex else '')
        try:
            var = self.node.sdo[index] if not subindex else self.node.sdo[index][subindex]
            if value is None:
                return var.raw
            var.raw = value
            return True
        except KeyError:
            if optional:
                return False
            raise DriveConfigError(f'drive {self.nid} has no object {name} in its object '
                                   'dictionary (EDS)') from None
        except SdoCommunicationError as err:
            raise DriveNotResponding(f'drive {self.nid} does not answer SDO {name}: {err}') \
                from None
        except SdoAbortedError as err:
            if optional and err.code in MISSING_ABORTS:
                return False
            raise DriveConfigError(f'drive {self.nid} refused SDO {name}: {err}') from None


def configure_drive(node: canopen.RemoteNode, nid: int, master: MasterConfig,
                    od: canopen.ObjectDictionary,
                    warn: Callable[[str], None]) -> tuple[PdoLayout, list[PdoLayout], bool, bool]:
    """Configure one drive; returns (RPDO1 layout, [TPDO layouts], has velocity, has torque).

    ``node`` is the canopen RemoteNode, ``master`` the MasterConfig, ``od`` its dictionary,
    ``warn(text)`` takes the warnings.

    Raises
    ------
    DriveNotResponding, DriveConfigError
    """
    from cdpc_ros.canopen_master.od import interpolation_period

    sdo = DriveSdo(node, nid)
    dtype = sdo.read(c.DEVICE_TYPE)
    if dtype & 0xFFFF != 402:
        raise DriveConfigError(f'drive {nid} is not a CiA 402 drive (device type '
                               f'0x{dtype:08X})')
    node.nmt.state = 'PRE-OPERATIONAL'
    sdo.write(c.MODES_OF_OPERATION, c.MODE_CSP)
    value, exponent = interpolation_period(master.rate)
    if not (sdo.write(c.INTERPOLATION_PERIOD, value, 1, optional=True)
            and sdo.write(c.INTERPOLATION_PERIOD, exponent, 2, optional=True)):
        warn(f'drive {nid} has no 0x60C2 interpolation time period: it must take the CSP cycle '
             f'({1e3 / master.rate:g} ms) from the SYNC interval')
    if not sdo.write(c.COMM_CYCLE_PERIOD, int(round(1e6 / master.rate)), optional=True):
        warn(f'drive {nid} has no 0x1006 communication cycle period (optional): not written')
    layouts = _map_pdos(node, nid, od)
    sdo.write(c.PRODUCER_HEARTBEAT_TIME, int(round(master.heartbeat_period * 1e3)))
    supervised = (sdo.write(c.CONSUMER_HEARTBEAT_TIME, master.consumer_entry, 1,
                            optional=master.allow_unsupervised)
                  and sdo.write(c.ABORT_CONNECTION_OPTION, master.abort_option,
                                optional=master.allow_unsupervised))
    if not supervised:
        warn(f'drive {nid} does not watch the master (no 0x1016:01 or 0x6007): it will NOT stop '
             'by itself if the bridge dies or the cable is pulled (drives.allow_unsupervised)')
    mode = sdo.read(c.MODES_DISPLAY)
    if mode != c.MODE_CSP:
        raise DriveConfigError(f'drive {nid} reports mode {mode}, not cyclic synchronous '
                               'position (8)')
    return layouts


def _map_pdos(node, nid, od):
    """Map RPDO1, TPDO1 and TPDO2 (what the drive has of velocity and torque actual)."""
    tpdo2 = [i for i in (c.VELOCITY_ACTUAL, c.TORQUE_ACTUAL)
             if entry(od, i) is not None and entry(od, i).pdo_mappable]
    try:
        node.rpdo.read()
        node.tpdo.read()
        mapping = [(node.rpdo[1], (c.CONTROLWORD, c.TARGET_POSITION)),
                   (node.tpdo[1], (c.STATUSWORD, c.POSITION_ACTUAL))]
        if tpdo2 and 2 in node.tpdo.map:
            mapping.append((node.tpdo[2], tuple(tpdo2)))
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
        raise DriveNotResponding(f'drive {nid} stopped answering while its PDOs were mapped: '
                                 f'{err}') from None
    except SdoAbortedError as err:
        raise DriveConfigError(f'drive {nid} refused the PDO mapping: {err}') from None
    tpdos = [PdoLayout(m) for m, _ in mapping[1:]]
    return (PdoLayout(node.rpdo[1]), tpdos, c.VELOCITY_ACTUAL in tpdo2, c.TORQUE_ACTUAL in tpdo2)
