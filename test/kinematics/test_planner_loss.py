# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node killed (SIGKILL) while the motor bridge plays its pick-and-place.

Both nodes run as ``ros2 run`` starts them (the bridge with its simulated drives behind the real
CANopen protocol on the mock backend). The winches are watched as the drives report them
(cdpc/winch_states, stamped with their SYNC): the bridge plays on while the planner's heartbeat
is younger than ``planner_timeout``, then stops the winches jerk-limited, and nothing moves after.
"""

import os
import signal
import time

from cdpc_interfaces.msg import BridgeState
from helpers.ros_fixtures import CONFIG
from helpers.sync_grid import grid_accelerations, planner_loss_window, PLANNER_TIMEOUT
import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cdpc_ros.client.commander import CraneCommander
from cdpc_ros.client.launching import NodeProcess
from cdpc_ros.ros.conversions import joint_positions, stamp_seconds, trajectory_arrays
from cdpc_ros.ros.conversions import WINCH_NAMES
from cdpc_ros.ros.qos import LATCHED_QOS

DEEP_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def crane_nodes(tmp_path):
    bridge = ['-p', 'can.interface:=virtual', '-p', 'simulate_drives:=true',
              '-p', f'can.channel:=planner_loss_{os.getpid()}',
              '-p', 'heartbeat_timeout:=0.5', '-p', 'master.consumer_time:=0.5']
    procs = [NodeProcess('kinematics_node', CONFIG, [], log_dir=str(tmp_path)),
             NodeProcess('motor_bridge_node', CONFIG, bridge, log_dir=str(tmp_path))]
    rclpy.init()
    commander = CraneCommander('planner_loss_client')
    try:
        yield commander, procs
    finally:
        commander.destroy_node()
        rclpy.try_shutdown()
        codes = [p.stop() for p in procs]
        # the kinematics node was killed; the bridge ends cleanly (its goodbye to the drives)
        assert codes[1] in (0, -2), f'motor_bridge_node exited with {codes[1]}:\n' \
            f'{procs[1].output()[-3000:]}'


def planned(msg):
    """The trajectory the bridge took: start (s, wall clock), times (s), angles (rad)."""
    names, t, q, _, start = trajectory_arrays(msg)
    return start, t, q[:, [names.index(n) for n in WINCH_NAMES]]


def test_a_killed_planner_stops_the_winches_jerk_limited_after_its_timeout(crane_nodes, crane):
    commander, (kinematics, bridge) = crane_nodes
    states, trajectories = [], []
    commander.create_subscription(JointState, 'cdpc/winch_states', states.append, DEEP_QOS)
    commander.create_subscription(JointTrajectory, 'cdpc/planned_trajectory',
                                  trajectories.append, LATCHED_QOS)
    for transition in ('configure', 'activate'):
        assert commander.bridge_transition(transition), bridge.output()[-2000:]
    assert commander.wait_for_state(('idle',), 30.0), kinematics.output()[-2000:]
    assert commander.pick_and_place((-0.5, 0.6), (0.45, 0.9), 2.0), kinematics.output()[-2000:]
    assert commander.spin_until(lambda: trajectories, 10.0)
    start, tp, qp = planned(trajectories[-1])
    # killed 0.3 s before the fastest moment of the traverse: the winches move fast all along
    speed_plan = np.max(np.abs(np.diff(qp, axis=0)), axis=1) / np.diff(tp)
    fastest = tp[np.argmax(np.where(tp[1:] > 3.0, speed_plan, 0.0))]
    commander.spin_until(lambda: time.time() >= start + fastest - 0.3, fastest + 10.0)
    os.kill(kinematics.proc.pid, signal.SIGKILL)
    killed = time.time()
    commander.spin_for(PLANNER_TIMEOUT + 4.0)
    assert kinematics.proc.wait(timeout=5) == -signal.SIGKILL

    t = np.array([stamp_seconds(m.header.stamp) for m in states])
    q = np.array([joint_positions(m, WINCH_NAMES) for m in states])
    period = np.median(np.diff(t))
    assert np.all(np.diff(t) > 0)
    # while the planner's heartbeat was younger than planner_timeout the bridge played on:
    # the drives followed the trajectory, behind it by one delay (their tracking, the report)
    on = (t > killed) & (t < killed + PLANNER_TIMEOUT - 0.1)
    assert on.sum() > 0.5 * (PLANNER_TIMEOUT - 0.1) / period

    def plan_at(when):
        return np.column_stack([np.interp(when - start, tp, qp[:, i]) for i in range(3)])
    lags = np.arange(0.0, 4.0 * period, 2e-4)
    off = [np.abs(q[on] - plan_at(t[on] - lag)).max() for lag in lags]
    travel = np.abs(plan_at(t[on][-1]) - plan_at(t[on][0])).max()
    assert travel > 1.0 and min(off) < 0.005 * travel, (min(off), travel)   # a stop: far off
    assert np.max(np.abs(np.diff(q[on], axis=0))) / period > 1.0      # and they moved
    # then stopped within planner_timeout and a jerk-limited stop from the speed they had
    moving = np.flatnonzero(np.max(np.abs(np.diff(q, axis=0)), axis=1) > 1e-7)
    rest = t[moving[-1] + 1]                                   # the last SYNC that moved them
    a_max = crane.winch_max_acceleration
    v, (earliest, latest) = planner_loss_window(t, q, period, killed, a_max)
    assert earliest < rest < latest, (rest - killed, v)
    # accelerations on the SYNC grid within the winches' limit, the stop's too
    accel = grid_accelerations(t, q, period)
    assert np.max(np.abs(accel)) <= 1.05 * a_max, np.max(np.abs(accel))
    # nothing moves afterwards, for seconds
    after = q[t > rest]
    assert t[-1] - rest > 2.0 and np.abs(after - after[0]).max() < 1e-7
    assert commander.bridge().state != BridgeState.PLAYING
    assert 'planner_timeout' in bridge.output(), bridge.output()[-2000:]
