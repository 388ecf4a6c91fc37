# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CAN error frames as SocketCAN reports them (linux/can/error.h): controller state and severity.

python-can hands an error frame over as a ``can.Message`` with ``is_error_frame`` set; its
arbitration id holds the error classes and its data the details. The controller states are those
``ip -details link show can0`` prints: error-active, error-warning, error-passive, bus-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

# error classes (arbitration id bits)
TX_TIMEOUT = 0x001
LOST_ARBITRATION = 0x002
CONTROLLER = 0x004
PROTOCOL = 0x008
TRANSCEIVER = 0x010
NO_ACK = 0x020
BUS_OFF = 0x040
BUS_ERROR = 0x080
RESTARTED = 0x100
COUNTERS = 0x200

# controller status (data[1] of a CONTROLLER error)
RX_OVERFLOW = 0x01
TX_OVERFLOW = 0x02
RX_WARNING = 0x04
TX_WARNING = 0x08
RX_PASSIVE = 0x10
TX_PASSIVE = 0x20
BACK_TO_ACTIVE = 0x40

ACTIVE, WARNING, PASSIVE, OFF = 'error-active', 'error-warning', 'error-passive', 'bus-off'

_CLASSES = ((TX_TIMEOUT, 'TX timeout'), (LOST_ARBITRATION, 'lost arbitration'),
            (CONTROLLER, 'controller problem'), (PROTOCOL, 'protocol violation'),
            (TRANSCEIVER, 'transceiver status'), (NO_ACK, 'no acknowledge'),
            (BUS_OFF, 'bus off'), (BUS_ERROR, 'bus error'), (RESTARTED, 'controller restarted'))
_CONTROLLER = ((RX_OVERFLOW, 'RX buffer overflow'), (TX_OVERFLOW, 'TX buffer overflow'),
               (RX_WARNING, 'RX error warning'), (TX_WARNING, 'TX error warning'),
               (RX_PASSIVE, 'RX error passive'), (TX_PASSIVE, 'TX error passive'),
               (BACK_TO_ACTIVE, 'back to error active'))
#: Classes that only warn: normal on a shared bus, or a return to health.
_BENIGN = LOST_ARBITRATION | RESTARTED | COUNTERS


@dataclass(frozen=True)
class BusError:
    """What one error frame says.

    Attributes
    ----------
    state : str or None
        The controller state it reports (error-active, error-warning, error-passive, bus-off),
        None when it reports none.
    stop : bool
        Whether the drives must stop: bus-off, error-passive, a frame nobody acknowledged, a TX
        timeout, lost frames, protocol and transceiver errors.
    text : str
        For logs and diagnostics, e.g. ``'bus off (error frame 0x00000040)'``.
    counters : tuple or None
        (TX, RX) error counters when the frame carries them.
    """

    state: object
    stop: bool
    text: str
    counters: object = None


def decode(msg: can.Message) -> BusError:
    """Decode a python-can error frame (``msg.is_error_frame``) into a :class:`BusError`."""
    cls = msg.arbitration_id & 0x1FFFFFFF
    data = bytes(msg.data) + bytes(8 - min(len(msg.data), 8))
    parts = [name for bit, name in _CLASSES if cls & bit]
    stop = bool(cls & ~(_BENIGN | CONTROLLER))
    state = None
    if cls & CONTROLLER:
        status = data[1]
        parts += [name for bit, name in _CONTROLLER if status & bit]
        if status & (RX_PASSIVE | TX_PASSIVE):
            state, stop = PASSIVE, True
        elif status & (RX_WARNING | TX_WARNING):
            state = WARNING
        elif status & BACK_TO_ACTIVE:
            state = ACTIVE
        if status & (RX_OVERFLOW | TX_OVERFLOW):
            stop = True
    if cls & RESTARTED:
        state = ACTIVE
    if cls & BUS_OFF:
        state, stop = OFF, True
    counters = (data[6], data[7]) if cls & COUNTERS else None
    what = ', '.join(parts) or 'unknown error class'
    return BusError(state, stop, f'{what} (error frame 0x{cls:08X})', counters)
