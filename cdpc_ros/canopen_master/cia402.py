# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CiA 402 drive profile: the objects the bridge uses, controlwords and the state machine."""

from __future__ import annotations

# Communication profile (CiA 301)
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COMM_CYCLE_PERIOD = 0x1006          # us
CONSUMER_HEARTBEAT_TIME = 0x1016    # :01 = node id << 16 | ms
PRODUCER_HEARTBEAT_TIME = 0x1017    # ms
ERROR_BEHAVIOR = 0x1029             # :01 on a communication error: 0 pre-operational, 1 none
IDENTITY = 0x1018
RPDO_COMM, RPDO_MAP = 0x1400, 0x1600
TPDO_COMM, TPDO_MAP = 0x1800, 0x1A00

# Drive profile (CiA 402)
ABORT_CONNECTION_OPTION = 0x6007    # 0 none, 1 fault, 2 disable voltage, 3 quick stop
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
FOLLOWING_ERROR_WINDOW = 0x6065
VELOCITY_ACTUAL = 0x606C
TORQUE_ACTUAL = 0x6077              # per mille of rated torque
TARGET_POSITION = 0x607A
PROFILE_ACCELERATION = 0x6083
QUICK_STOP_DECELERATION = 0x6085
MAX_MOTOR_SPEED = 0x6080
VELOCITY_OFFSET = 0x60B1
INTERPOLATION_PERIOD = 0x60C2       # :01 value (UNSIGNED8), :02 index (INTEGER8): value 10^index s
SUPPORTED_MODES = 0x6502

#: 0x6007 abort connection option codes (CiA 402).
ABORT_ACTIONS = {0: 'no action', 1: 'fault signal', 2: 'disable voltage', 3: 'quick stop'}

MODE_CSP = 8
DEVICE_TYPE_402 = 0x00020192        # drive profile 402, servo drive

# Controlword commands (bits 0-3 and 7)
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_FAULT_RESET = 0x0080
CW_HALT_BIT = 0x0100

# Device states, decoded from the statusword
NOT_READY = 'NOT READY TO SWITCH ON'
SWITCH_ON_DISABLED = 'SWITCH ON DISABLED'
READY = 'READY TO SWITCH ON'
SWITCHED_ON = 'SWITCHED ON'
OPERATION_ENABLED = 'OPERATION ENABLED'
QUICK_STOP_ACTIVE = 'QUICK STOP ACTIVE'
FAULT_REACTION = 'FAULT REACTION ACTIVE'
FAULT = 'FAULT'

_STATES = (  # (mask, value, state), CiA 402 table of the statusword
    (0x4F, 0x00, NOT_READY),
    (0x4F, 0x40, SWITCH_ON_DISABLED),
    (0x6F, 0x21, READY),
    (0x6F, 0x23, SWITCHED_ON),
    (0x6F, 0x27, OPERATION_ENABLED),
    (0x6F, 0x07, QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, FAULT_REACTION),
    (0x4F, 0x08, FAULT),
)

STATUSWORD_OF = {  # the statusword a drive reports in each state (bit 4: voltage enabled)
    NOT_READY: 0x0000, SWITCH_ON_DISABLED: 0x0040, READY: 0x0031, SWITCHED_ON: 0x0033,
    OPERATION_ENABLED: 0x0037, QUICK_STOP_ACTIVE: 0x0017, FAULT_REACTION: 0x001F, FAULT: 0x0008,
}
SW_TARGET_REACHED = 0x0400
SW_FOLLOWING_ERROR = 0x2000


def state_of(statusword: int) -> str:
    """Decode the device state of a CiA 402 statusword."""
    for mask, value, state in _STATES:
        if statusword & mask == value:
            return state
    return 'UNKNOWN'


def next_transition(state: str, controlword: int) -> str:
    """Return the state a CiA 402 device goes to on controlword (power drive state machine).

    Returns the new state (unchanged when the controlword commands no transition there).
    """
    cmd = controlword & 0x8F
    if state in (FAULT,):
        return SWITCH_ON_DISABLED if controlword & CW_FAULT_RESET else FAULT
    if state == FAULT_REACTION:
        return FAULT
    if cmd & 0x02 == 0:                                 # disable voltage: transitions 7, 9, 10, 12
        return SWITCH_ON_DISABLED if state != NOT_READY else state
    if cmd & 0x04 == 0:                                 # quick stop bit low
        if state == OPERATION_ENABLED:
            return QUICK_STOP_ACTIVE                     # transition 11
        if state in (READY, SWITCHED_ON):
            return SWITCH_ON_DISABLED                    # transitions 7, 10
        return state
    low = cmd & 0x0F
    if low == 0x06:                                     # shutdown: 2, 6, 8
        return READY if state in (SWITCH_ON_DISABLED, READY, SWITCHED_ON, OPERATION_ENABLED) \
            else state
    if low == 0x07:                                     # switch on: 3, 5
        return SWITCHED_ON if state in (READY, SWITCHED_ON, OPERATION_ENABLED) else state
    if low == 0x0F:                                     # enable operation: 4, 16
        if state in (SWITCHED_ON, OPERATION_ENABLED):
            return OPERATION_ENABLED
        if state == QUICK_STOP_ACTIVE:
            return OPERATION_ENABLED                     # transition 16 (option code 5..7)
        return state
    return state


#: EMCY error codes the simulator raises and the diagnostics name (CiA 301 / 402).
EMCY_NAMES = {
    0x0000: 'no error', 0x1000: 'generic error', 0x2310: 'continuous over-current',
    0x3210: 'DC link over-voltage', 0x4310: 'drive over-temperature',
    0x7305: 'incremental sensor fault', 0x8130: 'heartbeat / life guard error',
    0x8611: 'following error', 0x8140: 'recovered from bus off',
    0x8100: 'communication error', 0x8120: 'CAN in error passive mode',
}
