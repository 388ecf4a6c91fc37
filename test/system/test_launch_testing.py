# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Run the launch_testing description test/launch/crane_up_launch.py with ``launch_test``."""

from helpers.ros2cli import needs_ros2, Workspace

pytestmark = needs_ros2


def test_launch_test_of_the_simulated_crane_passes(tmp_path):
    ws = Workspace(tmp_path)
    try:
        done = ws.run('launch_test src/cdpc_ros/test/launch/crane_up_launch.py', timeout=240)
        out = done.stdout + done.stderr
        assert done.returncode == 0, out[-4000:]
        assert 'test_the_bridge_activates_and_the_kinematics_starts_from_the_drives' in out, out
        assert 'test_exit_codes' in out and 'OK' in out, out[-4000:]
    finally:
        ws.close()
