# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's ROS parameters: declared with descriptors, validated on change."""

import math

from rcl_interfaces.msg import ParameterType, SetParametersResult

from cdpc_ros.model.kinematics import MODES
from cdpc_ros.ros.parameters import declare_table
from cdpc_ros.ros.spin import REALTIME_PRIORITY_DOC
from cdpc_ros.planning.shaping import SHAPERS

_D, _DA = ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY

#: A change that applies to the running goal as well.
NOW = 'at once (a running goal too)'

#: (name, default, description, descriptor options): cdpc_ros.ros.parameters.declare_table's
#: rows; docs/parameters.md is generated from them.
PARAMETERS = (
    ('control_rate', 200.0, 'control loop rate (Hz)', dict(read_only=True, low=1.0, high=1000.0)),
    ('compensation', 'exact', 'inclination model of the inverse kinematics',
     dict(values=MODES, effect='at once (the held pose) and for the next goal; refused while a '
          'goal runs')),
    ('sway_shaping', 'zv', 'input shaping of the payload\'s horizontal travel against its swing',
     dict(values=SHAPERS, effect='at the next goal; refused while a goal runs')),
    ('travel_height', 2.4, 'platform height P_y for motions (m), above the floor and below the '
     'exit points', dict(effect='at the next goal')),
    ('clearance', 0.3, 'default lift above pick and place points (m)',
     dict(low=0.0, high=10.0, effect='at the next goal')),
    ('dwell', 0.5, 'wait at the pick and place points (s)',
     dict(low=0.0, high=60.0, effect='at the next goal')),
    ('goal_tolerance', 0.002, 'a goal is done when the payload, from the measured winch angles, '
     'is this close to its target (m)', dict(low=1e-6, high=1.0, effect=NOW)),
    ('settle_timeout', 2.0, 'time after a plan\'s end for the payload to come within '
     'goal_tolerance; later aborts (s)', dict(low=0.0, high=60.0, effect=NOW)),
    ('tracking_tolerance', 2.0, 'largest distance of the measured winch angles from the '
     'commands of the tracking_window before their measurement (rad); a late stream is caught '
     'up by the bridge within its max_lag', dict(low=0.001, high=100.0, effect=NOW)),
    ('tracking_window', 0.3, 'how long the measured winch angles may trail the commands (s), '
     'by the time the drives were sampled (the winch states\' stamps): the bridge\'s timeline '
     'and the drives\' following', dict(low=0.01, high=2.0, effect=NOW)),
    ('tracking_timeout', 0.5, 'how long the winches may be farther than tracking_tolerance '
     'before the motion aborts (s)', dict(low=0.0, high=10.0, effect=NOW)),
    ('start_from_home', False, 'run without a motor bridge: hold the home pose at start and '
     'accept goals without cdpc/bridge_state', dict(read_only=True)),
    ('home', [0.0, 1.4], 'payload point [x, y] (m) of start_from_home', dict(read_only=True)),
    ('bridge_node', 'motor_bridge', 'name of the node whose cdpc/winch_states and '
     'cdpc/bridge_state are trusted', dict(read_only=True)),
    ('initial_payload_mass', 0.0, 'payload on the hook at start (kg)',
     dict(read_only=True, low=0.0)),
    ('trajectory.max_velocity', [0.5, 0.2, 0.15], 'task-space velocity limits of (E_x, P_y, '
     'h_l) (m/s), h_l\'s at most what the loop winches can turn the hoist',
     dict(effect='at the next goal')),
    ('trajectory.max_acceleration', [1.0, 0.5, 0.4], 'task-space acceleration limits (m/s^2), '
     'h_l\'s as the velocity\'s', dict(effect='at the next goal')),
    ('trajectory.max_jerk', [5.0, 2.5, 2.0], 'task-space jerk limits (m/s^3)',
     dict(effect='at the next goal')),
    ('frame_id', 'cdpc_base', 'frame of the published poses and markers', dict(read_only=True)),
    ('monitor_decimation', 1, 'publish cable lengths, pose, payload target and estimate every '
     'N-th cycle (motor commands go out every cycle)',
     dict(read_only=True, low=1, high=1000, integer=True)),
    ('realtime_priority', 50, REALTIME_PRIORITY_DOC,
     dict(read_only=True, low=0, high=99, integer=True)),
    ('plan_check_timeout', 30.0, 'longest time a request may wait for its plan check (s)',
     dict(low=0.1, high=600.0, effect='at the next request')),
    ('winch_state_timeout', 1.0, 'age after which winch states count as stale: goals are '
     'refused and a running one aborts (s)',
     dict(low=0.0, high=60.0, effect='at once')),
)

_TYPES = {'trajectory.max_velocity': _DA, 'trajectory.max_acceleration': _DA,
          'trajectory.max_jerk': _DA, 'home': _DA, 'travel_height': _D}


def declare(node, crane):
    """Declare every parameter of :data:`PARAMETERS` on the node and judge their start values.

    ``crane``: the CraneParams the node runs (the heights a platform can have).

    Raises
    ------
    ValueError
        If a start value is refused (read-only ones included): the node does not start.
    """
    declare_table(node, PARAMETERS, _TYPES)
    verdict = check([node.get_parameter(name) for name, *_ in PARAMETERS], False, crane)
    if not verdict.successful:
        raise ValueError(verdict.reason)


def check(params, busy, crane):
    """Judge a change of params (``busy``: a goal runs) for ``crane``; a SetParametersResult."""
    for p in params:
        if p.name == 'compensation' and p.value not in MODES:
            return _no(f'compensation must be one of {MODES}, got {p.value!r}')
        if p.name == 'sway_shaping' and p.value not in SHAPERS:
            return _no(f'sway_shaping must be one of {SHAPERS}, got {p.value!r}')
        if p.name in ('compensation', 'sway_shaping') and busy:
            return _no(f'cannot change {p.name} while a goal runs')
        if p.name.startswith('trajectory.'):
            v = list(p.value)
            if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                return _no(f'{p.name} must be three positive numbers, got {v}')
            top = hoist_limits(crane).get(p.name)
            if top is not None and v[2] > top:
                return _no(f'{p.name}: the h_l limit {v[2]:g} is above what the winches allow, '
                           f'r_h x (winch limit x winches.drum_radius) / (r_p x gear_ratio) = '
                           f'{top:.4g} (the loop drum turns by the strands\' difference)')
        if p.name == 'travel_height' and not math.isfinite(p.value):
            return _no('travel_height must be finite')
        if p.name == 'travel_height' and not 0.0 < p.value < float(crane.a[:, 1].min()):
            return _no(f'travel_height must lie above the floor (0 m) and below the exit points '
                       f'({float(crane.a[:, 1].min()):g} m): the platform hangs between them; got '
                       f'{p.value:g}')
        if p.name == 'home':
            v = list(p.value)
            if len(v) != 2 or not all(math.isfinite(x) for x in v):
                return _no(f'home must be a payload point [x, y] (m), got {v}')
    return SetParametersResult(successful=True)


def hoist_limits(crane):
    """Return the fastest the hoist length h_l can change (m/s, m/s^2), by trajectory parameter.

    The loop drum turns by the difference of the loop strands' effective lengths, phi =
    (L_1 - L_2) / (2 r_p) with the platform still (cdpc_ros.model.geometry.effective_lengths),
    and the hoist drum by phi / gear_ratio: with each strand paid out at most at the winch
    limit x winches.drum_radius (r_w1, r_w2 of the loop's winches, both turning at the limit
    in opposite senses: (r_w1 + r_w2) / 2 per strand on average), h_l changes at most r_h /
    (r_p gear_ratio) times that.
    """
    strand = 0.5 * float(crane.winch_radius[0] + crane.winch_radius[1])
    scale = crane.r_h * strand / (crane.r_p * crane.gear_ratio)
    return {'trajectory.max_velocity': scale * crane.winch_max_velocity,
            'trajectory.max_acceleration': scale * crane.winch_max_acceleration}


def _no(reason):
    return SetParametersResult(successful=False, reason=reason)
