# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Play a winch trajectory of your own on the motor bridge, as the kinematics node plays plans.

For scripts and benches that drive the winches directly (identification runs, calibration poses,
the bridge's benchmark): :func:`play` sends the whole trajectory to
``<bridge>/play_trajectory`` (cdpc_interfaces/action/PlayTrajectory) and keeps the bridge's
``planner_timeout`` satisfied by publishing ``cdpc/planner_alive`` (std_msgs/Header, frame_id
the node's name) at 20 Hz while it waits for the end. The bridge validates it whole: it must
start at the drives' present targets and keep to the winch limits.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

from builtin_interfaces.msg import Time
from cdpc_interfaces.action import PlayTrajectory
import numpy as np
from numpy.typing import ArrayLike
import rclpy
from rclpy.action import ActionClient
from std_msgs.msg import Header

from cdpc_ros.client.calls import DISCOVERY_SETTLE
from cdpc_ros.ros.conversions import joint_trajectory, stamp_seconds, WINCH_NAMES
from cdpc_ros.ros.qos import HEARTBEAT_QOS

#: Period of cdpc/planner_alive while a trajectory plays (s).
ALIVE_PERIOD = 0.05


@dataclass
class Played:
    """How a trajectory went: accepted and played to the end, or why not."""

    accepted: bool
    success: bool
    message: str
    start: float = float('nan')      # when the bridge started it (s, wall clock)
    played: float = 0.0              # seconds of it played


def play(node, t: ArrayLike, q: ArrayLike, qd: ArrayLike, bridge: str = 'motor_bridge',
         timeout: float | None = None) -> Played:
    """Play a winch trajectory on the bridge and wait for its end.

    Parameters
    ----------
    node : rclpy.node.Node
        Sends the goal and the heartbeat (not spun elsewhere meanwhile).
    t : array_like, shape (m,)
        Times from the start (s), strictly increasing, from 0.
    q, qd : array_like, shape (m, 3)
        Winch angles (rad) and velocities (rad/s) of winch_1..3.
    bridge : str
        The bridge node's name (its action ``<bridge>/play_trajectory``).
    timeout : float or None
        Longest wait for the end (s); default the trajectory's duration + 10 s.

    Returns
    -------
    Played
        ``accepted`` False with the bridge's reason when it refused the trajectory.

    Raises
    ------
    TimeoutError
        If the bridge offers no action, or the end does not come within ``timeout``.
    """
    t = np.asarray(t, dtype=float)
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    timeout = float(t[-1]) + 10.0 if timeout is None else timeout
    name = node.get_fully_qualified_name()
    client = ActionClient(node, PlayTrajectory, f'{bridge}/play_trajectory')
    alive = node.create_publisher(Header, 'cdpc/planner_alive', HEARTBEAT_QOS)
    box = {'start': float('nan'), 'beat': 0.0}

    def beat():
        now = time.monotonic()
        if now - box['beat'] >= ALIVE_PERIOD:
            box['beat'] = now
            alive.publish(Header(stamp=node.get_clock().now().to_msg(), frame_id=name))

    def spin_until(done, seconds):
        deadline = time.monotonic() + seconds
        while not done() and time.monotonic() < deadline:
            beat()
            rclpy.spin_once(node, timeout_sec=0.01)
        return done()

    def feedback(msg):
        if np.isnan(box['start']):
            box['start'] = stamp_seconds(msg.feedback.start)

    try:
        if not client.wait_for_server(timeout_sec=10.0):
            raise TimeoutError(f'{bridge}/play_trajectory is not available')
        spin_until(lambda: False, DISCOVERY_SETTLE)
        goal = PlayTrajectory.Goal(trajectory=joint_trajectory(Time(), WINCH_NAMES, t, q, qd),
                                   planner=name)
        sent = client.send_goal_async(goal, feedback_callback=feedback)
        if not spin_until(sent.done, 10.0):
            raise TimeoutError(f'{bridge}/play_trajectory did not answer the goal')
        result = sent.result().get_result_async()
        if not spin_until(result.done, timeout):
            raise TimeoutError(f'the trajectory did not end within {timeout:.1f} s')
        r = result.result().result
        refused = r.message.startswith('refused')
        return Played(not refused, bool(r.success), r.message, box['start'],
                      float(r.time_from_start))
    finally:
        node.destroy_publisher(alive)
        client.destroy()


__all__ = ['play', 'Played']
