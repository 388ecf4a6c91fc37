# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge's trajectories: ``motor_bridge/play_trajectory``, ``cdpc/planner_alive``.

A goal's trajectory (trajectory_msgs/JointTrajectory, winch_1..3, positions and velocities at
every point) goes whole to the CAN process, which validates it and plays it at every SYNC on its
own clock (cdpc_ros.bridge_core.motion); a refused one ends at once, aborted, with the reason.
Feedback at 20 Hz: when it started (the bridge's clock), the seconds played, whether it is being
stopped. A cancel is a jerk-limited stop; the goal ends canceled once the winches are at rest.
"""

import time

from cdpc_interfaces.action import PlayTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from std_msgs.msg import Header

from cdpc_ros.ros.conversions import stamp_msg, trajectory_arrays
from cdpc_ros.ros.qos import HEARTBEAT_QOS


class TrajectoryServer:
    """Serve ``motor_bridge/play_trajectory`` for a MotorBridgeNode (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        self._plays = {}            # goal id -> {'future', 'handle', 'start'}
        self._server = ActionServer(
            node, PlayTrajectory, 'motor_bridge/play_trajectory', self._execute,
            goal_callback=lambda goal: GoalResponse.ACCEPT, cancel_callback=self._cancel,
            callback_group=ReentrantCallbackGroup())
        node.create_subscription(Header, 'cdpc/planner_alive', self._on_alive, HEARTBEAT_QOS)

    async def _execute(self, handle):
        """Hand a trajectory to the CAN process; the result when it ends there."""
        node = self.node
        ident = bytes(handle.goal_id.uuid).hex()
        goal, result = handle.request, PlayTrajectory.Result()
        g = node.get_parameter
        try:
            if node.can is None:
                raise RuntimeError(f'not configured ({node.state["reason"]})')
            names, t, q, qd, start = trajectory_arrays(goal.trajectory)
            # the executor is woken when the CAN process's reader thread sets it
            future = Future(executor=node.executor)
            future.add_done_callback(lambda _: None)
            done = self._plays[ident] = {'future': future, 'handle': handle}
            begun = node.can.request(
                'play', ident, names, t, q, qd, start, goal.planner,
                g('planner_timeout').value, g('trajectory.start_tolerance').value, timeout=5.0)
        except (RuntimeError, ValueError) as err:
            self._plays.pop(ident, None)
            node.get_logger().warning(f'trajectory from {goal.planner!r} refused: {err}')
            handle.abort()
            result.success, result.message = False, f'refused: {err}'
            return result
        done['start'] = stamp_msg(begun)
        node.get_logger().info(f'playing a trajectory of {t[-1]:.2f} s from {goal.planner!r}')
        success, message, played = await done['future']
        self._plays.pop(ident, None)
        result.success, result.message, result.time_from_start = success, message, played
        if success:
            handle.succeed()
        elif handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result

    def _cancel(self, handle):
        node = self.node
        ident = bytes(handle.goal_id.uuid).hex()
        if ident not in self._plays or node.can is None:
            return CancelResponse.REJECT
        try:
            node.can.request('stop_trajectory', 'canceled', ident, timeout=2.0)
        except RuntimeError:
            return CancelResponse.REJECT
        return CancelResponse.ACCEPT

    def on_event(self, ident, event, *args):
        """Take a trajectory's start, progress or end, told by the CAN process."""
        play = self._plays.get(ident)
        if play is None:
            return
        if event == 'progress' and 'start' in play:
            t, duration, stopping = args
            play['handle'].publish_feedback(PlayTrajectory.Feedback(
                start=play['start'], time_from_start=float(t),
                progress=min(1.0, t / duration) if duration > 0 else 1.0,
                stopping=bool(stopping)))
        elif event == 'ended' and not play['future'].done():
            play['future'].set_result(tuple(args))

    def end_all(self, reason):
        """End every trajectory not successful (the CAN process is gone)."""
        for ident in list(self._plays):
            self.on_event(ident, 'ended', False, reason, 0.0)

    def _on_alive(self, msg):
        can = self.node.can
        if can is not None:
            can.send('alive', msg.frame_id, time.monotonic())
