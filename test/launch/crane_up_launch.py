# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc.launch.py simulate:=true under launch_testing, ROS's own integration-test framework.

Run by ``launch_test test/launch/crane_up_launch.py`` (test/system/test_launch_testing.py does, in
a ROS domain of its own): the motor bridge reaches active by itself, the kinematics node starts
from the measured winch angles, and at shutdown every process has ended with exit code 0.
"""

import unittest

from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare
import launch_testing
import launch_testing.actions
import launch_testing.asserts


def generate_test_description():
    source = PythonLaunchDescriptionSource(PathJoinSubstitution(
        [FindPackageShare('cdpc_ros'), 'launch', 'cdpc.launch.py']))
    return LaunchDescription([
        IncludeLaunchDescription(source, launch_arguments={'simulate': 'true'}.items()),
        launch_testing.actions.ReadyToTest(),
    ]), {}


class TestTheCraneComesUp(unittest.TestCase):

    def test_the_bridge_activates_and_the_kinematics_starts_from_the_drives(self, proc_output):
        proc_output.assertWaitFor('drives in OPERATION ENABLED, holding the present position',
                                  timeout=90)
        proc_output.assertWaitFor('started from the measured winch angles', timeout=30)


@launch_testing.post_shutdown_test()
class TestEveryProcessEndsCleanly(unittest.TestCase):

    def test_exit_codes(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info)
