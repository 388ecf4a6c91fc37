# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Every ros2 command the README, docs/ and the YAML comments print is run by a test, or named
here with what it needs that no test machine has."""

from helpers.printed_commands import printed_commands
from test_ros2_cli import README_COMMANDS
from test_ros2_cli_bridge import BRIDGE_COMMANDS

TWO_HOSTS = ('(test/system/test_two_hosts.py launches both hosts with simulate:=true in two '
             'network namespaces)')
#: What these commands need that the test machines do not have.
NOT_RUN = {
    'ros2 bag record /cdpc/motor_commands_planned /cdpc/winch_states /cdpc/motion_status '
    '/cdpc/payload_measured': 'rosbag2 (C++, no wheel; the tests record with bag_recorder)',
    'ros2 run cdpc_ros motor_bridge_node --ros-args --params-file config/crane.yaml '
    '--params-file config/drives.yaml': 'drives on can0',
    'ros2 run cdpc_ros motor_bridge_node --ros-args --params-file $(ros2 pkg prefix --share '
    'cdpc_ros)/config/crane.yaml --params-file $(ros2 pkg prefix --share '
    'cdpc_ros)/config/drives.yaml': 'drives on can0',
    'ros2 launch cdpc_ros cdpc.launch.py': 'drives on can0 (simulate:=false)',
    'ros2 launch cdpc_ros cdpc.launch.py nodes:=crane': 'drives on can0 ' + TWO_HOSTS,
    'ros2 launch cdpc_ros cdpc.launch.py nodes:=operator': 'a crane host beside it ' + TWO_HOSTS,
    'ros2 run cdpc_ros calibrate --out out/calibration --drives config/drives.yaml':
        'a crane on can0 and a tracker (test/calibration/test_procedure.py runs the procedure '
        'on the simulated true crane)',
}


def test_every_printed_command_is_run_or_named_with_its_reason():
    printed = printed_commands()
    run = set(README_COMMANDS) | set(BRIDGE_COMMANDS)
    unclaimed = {c: f for c, f in printed.items() if c not in run and c not in NOT_RUN}
    assert not unclaimed, f'printed, and neither run by a test nor in NOT_RUN: {unclaimed}'
    stale = (run | set(NOT_RUN)) - set(printed)
    assert not stale, f'run or excused, but printed nowhere: {stale}'
    assert set(NOT_RUN).isdisjoint(run)
