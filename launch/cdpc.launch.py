# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Start the crane on a ROS 2 Jazzy installation: ``ros2 launch cdpc_ros cdpc.launch.py``.

Launch arguments:
- ``simulate:=true``: the simulated hardware as its own process (``simulated_crane``: three
  simulated CiA 402 drives with the MuJoCo plant behind them, on a udp_multicast CAN bus) and the
  motor bridge driving it over that bus with ``config/drives_sim.yaml``, the kinematics node at
  its ``control_rate``; ``simulate:=false``
  (default): the motor bridge on the drives of ``drives_config`` (``config/drives.yaml``,
  socketcan ``can0``).
- ``sim_channel``: the simulated bus, ``group:port`` (default: port 43113 + ROS_DOMAIN_ID, so
  that launches in different ROS domains do not share drives).
- ``crane_config``, ``drives_config``: other parameter files.
- ``sim_crane``, ``sim_drives``: the crane and drives files the simulated crane is built from,
  when it is not its model (default: ``crane_config`` and ``config/drives_sim.yaml``, the files
  the nodes read): a true crane of ``python -m cdpc_ros.sim.true_crane``.
- ``autostart:=false``: leave the motor bridge unconfigured (configure and activate it with
  ``ros2 lifecycle set /motor_bridge configure`` and ``activate``).
- ``nodes``: which host's part this launch starts (docs/deployment.md): ``all`` (default)
  every node; ``crane`` the host wired to the CAN bus: the motor bridge (and the simulated crane
  with ``simulate:=true``); ``operator`` the other host: the statics and kinematics nodes.
- ``dds_profile``: the Fast DDS profile of the processes it starts (default
  ``config/fastdds.xml``: UDP on every interface, no shared memory; ``''``: the environment's).
  With a profile, a ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` of the environment becomes
  ``SUBNET`` for them (rmw_fastrtps adds shared memory for LOCALHOST whatever the profile says).

The motor bridge is a lifecycle node: this file configures it once it is up and activates it
once configured.
"""

import os

from ament_index_python.packages import get_package_share_directory
from cdpc_ros.paths import simulation_rate
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction
from launch.actions import RegisterEventHandler, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition


#: The values of ``nodes:=``: which hosts' nodes a launch starts.
HOSTS = {'all': ('crane', 'operator'), 'crane': ('crane',), 'operator': ('operator',)}


def _on(host):
    """Return the expression (a list of substitutions) true when ``nodes:=`` includes host."""
    return ["'", host, "' in ", repr(HOSTS), "['", LaunchConfiguration('nodes'), "']"]


def _bridge(parameters, simulated):
    """Return the motor bridge with its configure and activate events, for one simulate value."""
    want = "'true'" if simulated else "'false'"
    when = PythonExpression(["'", LaunchConfiguration('simulate'), "' == ", want, ' and ',
                             *_on('crane')])
    bridge = LifecycleNode(
        package='cdpc_ros', executable='motor_bridge_node', name='motor_bridge', namespace='',
        output='screen', parameters=parameters, condition=IfCondition(when))
    autostart = IfCondition(PythonExpression(
        ["'", LaunchConfiguration('autostart'), "' == 'true' and ", when]))
    configure = EmitEvent(
        event=ChangeState(lifecycle_node_matcher=matches_action(bridge),
                          transition_id=Transition.TRANSITION_CONFIGURE),
        condition=autostart)
    # once: the start-up's configure is followed by activate; a user's later configure is not
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=bridge, start_state='configuring', goal_state='inactive',
        entities=[EmitEvent(event=ChangeState(
            lifecycle_node_matcher=matches_action(bridge),
            transition_id=Transition.TRANSITION_ACTIVATE))], handle_once=True),
        condition=autostart)
    return bridge, activate, configure


def _kinematics(parameters, simulated):
    """Return the kinematics node for one simulate value."""
    when = PythonExpression(["'", LaunchConfiguration('simulate'), "' == '", simulated, "' and ",
                             *_on('operator')])
    return [Node(package='cdpc_ros', executable='kinematics_node', name='kinematics',
                 output='screen', parameters=parameters, condition=IfCondition(when))]


def _dds(context):
    """Set the Fast DDS profile (and a discovery range that keeps it) for the processes below."""
    profile = LaunchConfiguration('dds_profile').perform(context)
    if not profile:
        return []
    actions = [SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE', profile)]
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '') == 'LOCALHOST':
        actions += [SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET'),
                    LogInfo(msg='ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes rmw_fastrtps add '
                            'its shared-memory transport: the crane runs with SUBNET and '
                            f'{profile} (UDP only); dds_profile:="" keeps LOCALHOST')]
    return actions


def generate_launch_description():
    """Statics, kinematics and the motor bridge (and the simulated crane) as configured."""
    share = get_package_share_directory('cdpc_ros')
    crane = LaunchConfiguration('crane_config')
    drives = LaunchConfiguration('drives_config')
    simulate = LaunchConfiguration('simulate')
    channel = LaunchConfiguration('sim_channel')
    sim_yaml = os.path.join(share, 'config', 'drives_sim.yaml')
    domain = EnvironmentVariable('ROS_DOMAIN_ID', default_value='0')
    default_channel = PythonExpression(["'239.74.163.2:' + str(43113 + int('", domain, "'))"])
    # simulated: drives_sim.yaml alone (a complete drives file: two files that both set a key
    # would let the later file win over -p overrides), the bus's channel last
    simulated = _bridge([crane, sim_yaml, {'can.channel': channel}], True)
    hardware = _bridge([crane, drives], False)
    return LaunchDescription([
        DeclareLaunchArgument('crane_config',
                              default_value=os.path.join(share, 'config', 'crane.yaml')),
        DeclareLaunchArgument('drives_config',
                              default_value=os.path.join(share, 'config', 'drives.yaml')),
        DeclareLaunchArgument('sim_crane', default_value=crane,
                              description='crane file of the simulated crane (a true crane)'),
        DeclareLaunchArgument('sim_drives', default_value=sim_yaml,
                              description='drives file of the simulated crane (its offsets)'),
        DeclareLaunchArgument('simulate', default_value='false',
                              description='the simulated crane (drives and MuJoCo plant) on '
                              'udp_multicast instead of the drives on can0'),
        DeclareLaunchArgument('sim_channel', default_value=default_channel,
                              description='udp_multicast group:port of the simulated bus'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='configure and activate the motor bridge'),
        DeclareLaunchArgument('nodes', default_value='all', choices=list(HOSTS),
                              description='the nodes of which host: all, crane (the motor '
                              'bridge and the simulated crane) or operator (statics, '
                              'kinematics)'),
        DeclareLaunchArgument('dds_profile',
                              default_value=os.path.join(share, 'config', 'fastdds.xml'),
                              description='Fast DDS profile of the processes (UDP, no shared '
                              'memory); empty: the environment\'s'),
        OpaqueFunction(function=_dds),
        Node(package='cdpc_ros', executable='simulated_crane', name='cdpc_plant',
             output='screen', arguments=['--ros', '--channel', channel,
                                         '--crane', LaunchConfiguration('sim_crane'),
                                         '--drives', LaunchConfiguration('sim_drives')],
             condition=IfCondition(PythonExpression(["'", simulate, "' == 'true' and ",
                                                     *_on('crane')]))),
        Node(package='cdpc_ros', executable='statics_node', name='statics', output='screen',
             parameters=[crane], condition=IfCondition(PythonExpression(_on('operator')))),
        *_kinematics([crane], 'false'),
        # simulated: at the simulated drives' rate (control_rate of drives_sim.yaml)
        *_kinematics([crane, {'control_rate': simulation_rate(sim_yaml)}], 'true'),
        *simulated,
        *hardware,
    ])
