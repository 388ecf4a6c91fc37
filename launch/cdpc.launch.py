# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Start the crane on a ROS 2 Jazzy installation: ``ros2 launch cdpc_ros cdpc.launch.py``.

Arguments: ``simulate:=true`` runs the motor bridge on the mock CAN backend (simulated drives);
``simulate:=false`` (default) talks to the drives on ``can0``. ``crane_config`` and
``drives_config`` name other parameter files. The motor bridge is a lifecycle node: this file
configures it once it is up and activates it once configured.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition


def generate_launch_description():
    """Statics, kinematics and the motor bridge with the shipped parameter files."""
    share = get_package_share_directory('cdpc_ros')
    crane = LaunchConfiguration('crane_config')
    drives = LaunchConfiguration('drives_config')
    simulate = LaunchConfiguration('simulate')
    sim_yaml = os.path.join(share, 'config', 'drives_sim.yaml')
    bridge_params = [crane, drives]
    bridge = LifecycleNode(
        package='cdpc_ros', executable='motor_bridge_node', name='motor_bridge', namespace='',
        output='screen',
        parameters=bridge_params + [PythonExpression(
            ["'", sim_yaml, "' if '", simulate, "' == 'true' else '", drives, "'"])])
    configure = EmitEvent(
        event=ChangeState(lifecycle_node_matcher=matches_action(bridge),
                          transition_id=Transition.TRANSITION_CONFIGURE),
        condition=IfCondition(LaunchConfiguration('autostart')))
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=bridge, start_state='configuring', goal_state='inactive',
        entities=[EmitEvent(event=ChangeState(
            lifecycle_node_matcher=matches_action(bridge),
            transition_id=Transition.TRANSITION_ACTIVATE))]))
    return LaunchDescription([
        DeclareLaunchArgument('crane_config',
                              default_value=os.path.join(share, 'config', 'crane.yaml')),
        DeclareLaunchArgument('drives_config',
                              default_value=os.path.join(share, 'config', 'drives.yaml')),
        DeclareLaunchArgument('simulate', default_value='false',
                              description='mock CAN backend with simulated drives'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='configure and activate the motor bridge'),
        Node(package='cdpc_ros', executable='statics_node', name='statics', output='screen',
             parameters=[crane]),
        Node(package='cdpc_ros', executable='kinematics_node', name='kinematics',
             output='screen', parameters=[crane]),
        bridge,
        activate,
        configure,
    ])
