# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Another tool on the drives' bus under the whole crane: what the goal's result says.

The simulated crane (its drives on udp_multicast, the MuJoCo plant behind them), the motor
bridge and the kinematics node as processes (bench/soak.start_crane); the test sends raw frames
on the same bus from a python-can bus of its own and hears the drives' position actual there
(bench/soak.WinchTap), as a third device on a real bus would.
"""

import time

import can
import numpy as np
import rclpy

from bench import soak
from helpers.drives_process import udp_channel
from cdpc_ros.canopen_master.backends import backend
from cdpc_ros.client.commander import CraneCommander, GoalStatus
from cdpc_ros.paths import config_path
from cdpc_ros.sim.crane import read_drives_yaml

#: How far a winch may move after the stop until a recover and a new goal (rad).
STILL = 0.05


def _nmt(bus, command):
    bus.send(can.Message(arbitration_id=0x000, data=bytes([command, 0x00]),
                         is_extended_id=False))


def _since(tap, t0):
    """The winch angles heard since wall time t0 (rad), one row per TPDO: (winch, angle)."""
    return np.array([(i, q) for t, i, q in list(tap.samples) if t >= t0]).reshape(-1, 2)


def test_a_foreign_nmt_stop_ends_the_goal_with_the_bridges_reason_and_moves_nothing(tmp_path):
    channel = udp_channel()
    tap = soak.WinchTap(channel, read_drives_yaml(config_path('drives_sim.yaml')))
    rogue = backend('udp_multicast').open(channel, 1_000_000)
    procs = soak.start_crane(str(tmp_path), channel)
    rclpy.init()
    crane = CraneCommander('cdpc_hostile_bus')
    try:
        soak.bring_up(crane, procs)
        assert crane.move_to(0.35, 0.8, 2.0)
        assert crane.spin_until(lambda: crane.status().state == 'moving', 5.0)
        crane.spin_for(1.0)
        _nmt(rogue, 0x02)                                   # NMT stop, all nodes
        result = crane.wait_until_done(20.0)
        assert result.status == GoalStatus.ABORTED, result
        assert 'the motor bridge stopped' in result.message, result.message
        assert 'an NMT command the master did not send' in result.message, result.message
        refused = crane.move_to(0.0, 1.0)
        assert not refused
        assert crane.status().state == 'aborted' and 'NMT' in crane.status().detail
        crane.spin_for(1.0)                                 # the drives held by SDO
        t0 = time.time()
        _nmt(rogue, 0x01)                                   # NMT start, all nodes
        crane.spin_for(1.5)
        heard = _since(tap, t0)
        assert len(heard) > 3 * 50, len(heard)              # the drives answer SYNC again
        # from their first position actual after the start on, no winch moves
        moved = max(np.ptp(heard[heard[:, 0] == i, 1]) for i in range(3))
        assert moved <= STILL, moved
        # recovered, the pose measured again where the drives are: a new goal arrives
        assert soak.make_ready(crane), (crane.status(), crane.bridge())
        assert crane.move_to(0.0, 1.0)
        done = crane.wait_until_done(60.0)
        assert done.status == GoalStatus.SUCCEEDED, done
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()
        codes = {p.name: p.stop() for p in reversed(procs)}
        rogue.shutdown()
        tap.close()
    assert all(code in (0, -2) for code in codes.values()), codes
