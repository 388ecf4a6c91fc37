# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Byte layout of a mapped PDO, for packing and unpacking a whole frame at once.

canopen encodes a PDO one mapped variable at a time (``pdo_map[i].raw``), which costs tens of
microseconds per frame in Python; at a 500 Hz SYNC the master and the simulated drives handle
thousands of PDOs a second. A :class:`PdoLayout` is read from a configured canopen ``PdoMap``
(after ``read()`` or ``save()``) and packs or unpacks all of its variables with one
``struct.Struct``: the same bytes canopen would put on the bus.
"""

from __future__ import annotations

import struct

import can
import canopen
from canopen.objectdictionary import ODVariable

#: struct codes of the whole-byte CANopen data types a winch PDO maps.
_CODES = {ODVariable.STRUCT_TYPES[t].format[-1:] for t in ODVariable.STRUCT_TYPES
          if isinstance(ODVariable.STRUCT_TYPES[t], struct.Struct)}


class PdoLayout:
    """Indices and one little-endian struct for the variables of a mapped PDO.

    Parameters
    ----------
    pdo_map : canopen.pdo.PdoMap
        A map whose variables are whole objects of a struct-packable type, byte aligned.

    Raises
    ------
    ValueError
        If a mapped variable is not a whole struct-packable object (then use canopen's
        per-variable access).
    """

    def __init__(self, pdo_map: canopen.pdo.PdoMap):
        codes = []
        self.indices = []
        for var in pdo_map:
            packer = ODVariable.STRUCT_TYPES.get(var.od.data_type)
            code = packer.format[-1:] if isinstance(packer, struct.Struct) else None
            if code not in _CODES or var.length != 8 * packer.size or var.offset % 8:
                raise ValueError(f'{pdo_map.name}: object 0x{var.index:04X} '
                                 f'({var.length} bits at bit {var.offset}) is not a whole '
                                 'byte-aligned number')
            codes.append(code)
            self.indices.append(var.index)
        self.cob_id = pdo_map.cob_id
        self.struct = struct.Struct('<' + ''.join(codes))

    def unpack(self, data: bytes) -> dict[int, int]:
        """Return {index: value} of a received frame's data."""
        return dict(zip(self.indices, self.struct.unpack_from(data)))

    def pack(self, values: dict[int, int]) -> bytes:
        """Frame data for {index: value} (every mapped index must be given)."""
        return self.struct.pack(*(values[i] for i in self.indices))


class Frame(can.Message):
    """A can.Message whose deep copy is cheap.

    python-can's virtual bus deep-copies every frame for every receiver, and
    ``copy.deepcopy(bytearray)`` goes through the generic reduce protocol; at a 500 Hz SYNC that
    copy is a tenth of the bridge's time. The frame on the bus is the same.
    """

    __slots__ = ()

    def __deepcopy__(self, memo):
        return Frame(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                     is_extended_id=self.is_extended_id, is_remote_frame=self.is_remote_frame,
                     is_error_frame=self.is_error_frame, channel=self.channel, dlc=self.dlc,
                     data=bytearray(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                     bitrate_switch=self.bitrate_switch,
                     error_state_indicator=self.error_state_indicator)


def send_frame(network: canopen.Network, can_id: int, data: bytes) -> None:
    """Send a data frame on a canopen Network, as ``network.send_message`` does, as a Frame."""
    msg = Frame(is_extended_id=can_id > 0x7FF, arbitration_id=can_id, data=data)
    with network.send_lock:
        network.bus.send(msg)
    network.check()
