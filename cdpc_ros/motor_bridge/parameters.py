# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's ROS parameters.

Declared with descriptors, read into the drive layer's configurations (DriveConfig,
MasterConfig, FollowerLimits), which the CAN process gets at configure: a change of one of
:data:`AT_CONFIGURE` is refused while the bridge is configured (it would not take effect until
the next configure). :data:`AT_PLAY` are read for each trajectory.
"""

from rcl_interfaces.msg import ParameterType

from cdpc_ros.canopen_master.errors import DriveConfigError
from cdpc_ros.canopen_master.config import DriveConfig, MasterConfig
from cdpc_ros.bridge_core.follower import FollowerLimits
from cdpc_ros.canopen_master.od import interpolation_period
from cdpc_ros.ros.parameters import declare_table

#: (name, default, description, descriptor options): cdpc_ros.ros.parameters.declare_table's
#: rows, without the ``effect`` of :data:`PARAMETERS`.
_ROWS = (
    ('can.interface', 'socketcan', 'python-can interface: socketcan (hardware), virtual '
     '(simulated drives in this process), udp_multicast (drives in another process)', {}),
    ('can.channel', 'can0', 'CAN channel (udp_multicast: the multicast group)', {}),
    ('can.bitrate', 1000000, 'CAN bitrate (bit/s)', dict(low=10000, high=1000000, integer=True)),
    ('simulate_drives', False, 'run simulated CiA 402 drives on the virtual bus inside this '
     'process', {}),
    ('control_rate', 200.0, 'SYNC rate (Hz); its period must fit 0x60C2 (value 1..255 x '
     '10^index s) to 0.1 %', dict(low=1.0, high=1000.0)),
    ('heartbeat_period', 0.05, 'the drives\' heartbeat producer time, written to 0x1017 (s)',
     dict(low=0.01, high=10.0)),
    ('heartbeat_timeout', 0.15, 'the bridge\'s consumer time of the drives\' heartbeats: a drive '
     'silent this long is lost (s)', dict(low=0.01, high=30.0)),
    ('tpdo_timeout_cycles', 3, 'SYNCs in a row a drive may leave without its position TPDO '
     'that the other drives answered, while enabled; more quick-stops every drive',
     dict(low=1, high=1000, integer=True)),
    ('boot_timeout', 2.0, 'wait for boot-up or heartbeat at configure (s)',
     dict(low=0.1, high=60.0)),
    ('master.node_id', 127, 'node id of the bridge as NMT master; the drives consume its '
     'heartbeat', dict(low=1, high=127, integer=True)),
    ('master.heartbeat_period', 0.05, 'the bridge\'s heartbeat producer time (s)',
     dict(low=0.005, high=10.0)),
    ('master.consumer_time', 0.0, 'written to every drive\'s 0x1016:01: a master silent this '
     'long is lost and the drive stops by 0x6007 (s); 0: 3 x master.heartbeat_period',
     dict(low=0.0, high=65.0)),
    ('master.abort_option', 3, 'written to every drive\'s 0x6007: 0 no action, 1 fault, 2 '
     'disable voltage, 3 quick stop', dict(low=0, high=3, integer=True)),
    ('drives.allow_unsupervised', False, 'accept drives without 0x1016 or 0x6007 (they keep '
     'moving if the bridge dies); warns at every configure', {}),
    ('drives.eds', [''], 'EDS file of the drives: [""] the built-in dictionary, one path for all, '
     'or one per drive', {}),
    ('command_timeout', 0.1, 'command watchdog: no command this long, the drives stop and hold '
     '(s)', dict(low=0.005, high=1.0)),
    ('jump_tolerance', 1.5, 'a command may move at most this x winches.max_velocity x (the '
     'bridge\'s time since the last command + one cycle) from the last one; further halts',
     dict(low=1.0, high=10.0)),
    ('max_lag', 0.25, 'farthest the drive targets may trail the command, in seconds at '
     'winches.max_velocity; further halts', dict(low=0.0, high=2.0)),
    ('command_extrapolation', 0.05, 'a late command (with velocities) is carried on at its '
     'velocity for at most this long, then the drives stop (s); 0: never',
     dict(low=0.0, high=1.0)),
    ('command_delay', 0.0, 'stamped commands are followed this long after the time their '
     'stamps place them at (s): a jitter buffer; one that arrives up to this much later than the '
     'fastest is followed exactly instead of extrapolated and caught up; below command_timeout',
     dict(low=0.0, high=0.5)),
    ('chatter.max_reversals', 4, 'direction reversals of one winch\'s command allowed within '
     'chatter.window; more halts', dict(low=1, high=100, integer=True)),
    ('chatter.window', 1.0, 'window of the reversal count (s)', dict(low=0.05, high=60.0)),
    ('chatter.min_amplitude', 0.01, 'smallest swing between two turning points that counts as a '
     'reversal (rad)', dict(low=1e-6, high=100.0)),
    ('stop_jerk', 8000.0, 'jerk of a halt\'s or the watchdog\'s stop (rad/s^3): the deceleration '
     'reaches winches.max_acceleration in max_acceleration / stop_jerk s', dict(low=100.0,
                                                                                high=1e7)),
    ('drives.node_ids', [1, 2, 3], 'CANopen node ids of winch 1, 2, 3', {}),
    ('drives.counts_per_revolution', [4096, 4096, 4096], 'encoder counts per motor revolution',
     {}),
    ('drives.gear_ratio', [10.0, 10.0, 10.0], 'motor revolutions per winch revolution', {}),
    ('drives.sign', [1, 1, 1], '+1 or -1: direction of a positive winch angle', {}),
    ('drives.offset', [0, 0, 0], 'drive counts at zero winch angle (homing reference)', {}),
    ('drives.rated_torque', [1.0, 1.0, 1.0], 'motor rated torque (N m, 0x6076): torque actual '
     'is per mille of it', {}),
    ('simulation.initial_angles', [0.0], 'winch angles of the simulated drives at power-on (rad); '
     '[0.0]: the pose of simulation.home', {}),
    ('simulation.home', [0.0, 1.4, 2.4], 'payload x, y and platform height of the simulated '
     'crane at power-on (m)', {}),
    ('planner_timeout', 1.0, 'a trajectory stops (jerk-limited) when its planner has published '
     'no cdpc/planner_alive for this long (s)', dict(low=0.05, high=30.0)),
    ('trajectory.start_tolerance', 0.001, 'largest distance of a trajectory\'s first point from '
     'the drives\' present targets (rad)', dict(low=1e-6, high=0.1)),
    ('realtime_priority', 55, 'SCHED_FIFO priority (1-99) of the CAN process\'s SYNC thread (its '
     'other threads one below, this node\'s threads two below), 0 for normal scheduling; needs '
     'CAP_SYS_NICE or an rtprio limit (/etc/security/limits.conf), else a warning',
     dict(read_only=True, low=0, high=99, integer=True)),
    ('node_timeout', 0.5, 'silence of this node after which its CAN process stops the drives '
     'and ends (s): no emergency stop could reach them',
     dict(read_only=True, low=0.1, high=10.0)),
)

#: Read for each trajectory the bridge takes.
AT_PLAY = ('planner_timeout', 'trajectory.start_tolerance')
#: The writable parameters the CAN process gets at configure (what the drives do, their units,
#: the bus, the heartbeats, the follower's limits): refused while the bridge is configured.
AT_CONFIGURE = tuple(n for n, _, _, o in _ROWS if not o.get('read_only') and n not in AT_PLAY)
#: The rows declared; docs/parameters.md is generated from them.
_AT_CONFIGURE = 'at the next configure (refused while the bridge is configured)'
PARAMETERS = tuple(
    (n, d, t, o if o.get('read_only') else
     dict(o, effect='at the next trajectory' if n in AT_PLAY else _AT_CONFIGURE))
    for n, d, t, o in _ROWS)

_LISTS = {'drives.node_ids': ParameterType.PARAMETER_INTEGER_ARRAY,
          'drives.counts_per_revolution': ParameterType.PARAMETER_INTEGER_ARRAY,
          'drives.sign': ParameterType.PARAMETER_INTEGER_ARRAY,
          'drives.offset': ParameterType.PARAMETER_INTEGER_ARRAY,
          'drives.gear_ratio': ParameterType.PARAMETER_DOUBLE_ARRAY,
          'drives.rated_torque': ParameterType.PARAMETER_DOUBLE_ARRAY,
          'simulation.initial_angles': ParameterType.PARAMETER_DOUBLE_ARRAY,
          'simulation.home': ParameterType.PARAMETER_DOUBLE_ARRAY,
          'drives.eds': ParameterType.PARAMETER_STRING_ARRAY}


def declare(node):
    """Declare every parameter of :data:`PARAMETERS` on the node."""
    declare_table(node, PARAMETERS, _LISTS)


def drive_configs(values):
    """Build the three DriveConfig from the ``drives.*`` values ({name: value}).

    Raises
    ------
    DriveConfigError
        Naming the parameter.
    """
    ids = list(values['drives.node_ids'])
    if len(ids) != 3:
        raise DriveConfigError(f'drives.node_ids must name 3 drives, got {ids}')
    keys = ('counts_per_revolution', 'gear_ratio', 'sign', 'offset', 'rated_torque')
    lists = {k: list(values[f'drives.{k}']) for k in keys}
    for k, v in lists.items():
        if len(v) != 3:
            raise DriveConfigError(f'drives.{k} must have 3 values, got {v}')
    return [DriveConfig(int(ids[i]), int(lists['counts_per_revolution'][i]),
                        float(lists['gear_ratio'][i]), int(lists['sign'][i]),
                        int(lists['offset'][i]), float(lists['rated_torque'][i]))
            for i in range(3)]


def master_config(values):
    """Build the MasterConfig from the parameter values (DriveConfigError, ValueError)."""
    interpolation_period(float(values['control_rate']))     # a rate 0x60C2 can hold
    period = float(values['master.heartbeat_period'])
    consumer = float(values['master.consumer_time']) or 3.0 * period
    eds = tuple(p for p in values['drives.eds'] if p)
    return MasterConfig(
        interface=values['can.interface'], channel=values['can.channel'],
        bitrate=int(values['can.bitrate']), rate=float(values['control_rate']),
        heartbeat_period=float(values['heartbeat_period']),
        heartbeat_timeout=float(values['heartbeat_timeout']),
        tpdo_timeout_cycles=int(values['tpdo_timeout_cycles']),
        boot_timeout=float(values['boot_timeout']), node_id=int(values['master.node_id']),
        master_heartbeat_period=period, consumer_time=consumer,
        abort_option=int(values['master.abort_option']),
        allow_unsupervised=bool(values['drives.allow_unsupervised']), eds=eds)


def follower_limits(values, crane):
    """Build the FollowerLimits from the parameter values and the crane's winch limits."""
    return FollowerLimits(
        cycle=1.0 / float(values['control_rate']), max_velocity=crane.winch_max_velocity,
        max_acceleration=crane.winch_max_acceleration, min_angle=crane.winch_min_angle,
        max_angle=crane.winch_max_angle, command_timeout=float(values['command_timeout']),
        jump_tolerance=float(values['jump_tolerance']), max_lag=float(values['max_lag']),
        chatter_reversals=int(values['chatter.max_reversals']),
        chatter_window=float(values['chatter.window']),
        chatter_amplitude=float(values['chatter.min_amplitude']),
        extrapolation=float(values['command_extrapolation']),
        stop_jerk=float(values['stop_jerk']), command_delay=float(values['command_delay']))


def validate(values, crane):
    """Return every configuration the values make; raise the first error."""
    configs = drive_configs(values)
    master = master_config(values)
    limits = follower_limits(values, crane)
    return configs, master, limits
