# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's client of the motor bridge's trajectories (``play_trajectory``).

A hidden helper node (a leading ``_``: not in ``ros2 node list``) with its own executor thread
holds the action client, so that a goal callback of the node, which blocks while its request is
planned, can wait here for the bridge's answer. :meth:`BridgeClient.play` sends a checked plan's
winch trajectory whole and returns once the bridge accepted it (its start by the bridge's
clock) or refused it (the reason); the bridge's feedback (seconds played) and result (played to
the end, or stopped and why) go to the callbacks given, from the helper's thread. Each
trajectory the bridge started is also published, latched, on ``cdpc/planned_trajectory``
(``trajectory_msgs/JointTrajectory``, its stamp the start the bridge reported): the motion as
planned, for observers, bags and the bus analysis of what the drives were sent.
"""

from __future__ import annotations

from collections.abc import Callable
import threading
import time

from builtin_interfaces.msg import Time
from cdpc_interfaces.action import PlayTrajectory
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from trajectory_msgs.msg import JointTrajectory

from cdpc_ros.ros.conversions import joint_trajectory, stamp_seconds, WINCH_NAMES
from cdpc_ros.ros.qos import LATCHED_QOS

#: Silence of a trajectory's feedback after which it no longer plays (s): the bridge tells its
#: progress at 20 Hz while the winches follow it or stop from it.
FEEDBACK_SILENCE = 0.5


class BridgeClient:
    """Send trajectories to the motor bridge and hear how they go (see the module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        Resolves the action's name (namespace, remaps) and names the planner.
    action : str
        The bridge's action (``<bridge_node>/play_trajectory``).
    on_started, on_progress : callable(seconds, now)
        The bridge's start (its clock) and the seconds played, with this side's monotonic time.
    on_ended : callable(success, message, now)
    """

    def __init__(self, node, action: str, on_started: Callable[[float, float], None],
                 on_progress: Callable[[float, float], None],
                 on_ended: Callable[[bool, str, float], None]):
        self.planner = node.get_fully_qualified_name()
        self._helper = rclpy.create_node(
            '_kinematics_trajectories', namespace=node.get_namespace(), context=node.context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self._client = ActionClient(self._helper, PlayTrajectory,
                                    node.resolve_service_name(action))
        self._on_started, self._on_progress, self._on_ended = on_started, on_progress, on_ended
        self._planned = node.create_publisher(JointTrajectory, 'cdpc/planned_trajectory',
                                              LATCHED_QOS)
        self._goal = None
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(self._helper)
        self._thread = threading.Thread(target=self._spin, name='cdpc-trajectories',
                                        daemon=True)
        self._thread.start()
        self._handle = None
        self._started = None

    def _spin(self):
        try:
            self._executor.spin()
        except Exception:  # noqa: B902 - the context is shutting down
            pass

    def ready(self) -> bool:
        """Whether the bridge's action server is there."""
        return self._client.server_is_ready()

    @property
    def playing(self) -> bool:
        """Whether a trajectory sent still plays or stops on the bridge.

        Not ended by its result, and its feedback (20 Hz while it moves) heard within
        FEEDBACK_SILENCE: a result whose answer was lost does not hold this forever.
        """
        return self._handle is not None and time.monotonic() - self._fed < FEEDBACK_SILENCE

    def play(self, samples, timeout: float = 5.0) -> float:
        """Send the winch trajectory of a plan's samples; return its start (the bridge's s).

        Raises
        ------
        ValueError
            The bridge refused it (its reason), or did not answer within ``timeout``.
        """
        t, q, qd = samples.winch_trajectory()
        goal = PlayTrajectory.Goal(trajectory=joint_trajectory(Time(), WINCH_NAMES, t, q, qd),
                                   planner=self.planner)
        if not self._client.wait_for_server(timeout_sec=timeout):
            raise ValueError('the motor bridge offers no play_trajectory action')
        started, answered, box = threading.Event(), threading.Event(), {}
        self._started, self._goal = started, goal

        async def run():       # the action client's calls, all in the helper's thread
            handle = await self._client.send_goal_async(goal, feedback_callback=self._feedback)
            box['accepted'] = handle.accepted
            if not handle.accepted:
                answered.set()
                return
            self._handle, self._fed = handle, time.monotonic()
            res = await handle.get_result_async()
            box['result'] = res.result
            answered.set()
            self._result(handle, res)

        self._executor.create_task(run)
        deadline = time.monotonic() + timeout
        while not started.is_set() and not answered.is_set() and time.monotonic() < deadline:
            time.sleep(0.002)
        if started.is_set():
            return self._start
        if 'result' in box:
            raise ValueError(f'the motor bridge {box["result"].message}')
        if box.get('accepted') is False:
            raise ValueError('the motor bridge did not take the trajectory')
        raise ValueError('the motor bridge did not start the trajectory in time')

    _start = _fed = 0.0        # the bridge's start (its clock); when feedback was last heard

    def _feedback(self, msg):
        now = self._fed = time.monotonic()
        fb = msg.feedback
        started = self._started
        if started is not None and not started.is_set():
            self._start = stamp_seconds(fb.start)
            self._on_started(self._start, now)
            started.set()
            planned = self._goal.trajectory
            planned.header.stamp = fb.start
            self._planned.publish(planned)
        self._on_progress(fb.time_from_start, now)

    def _result(self, handle, res):
        if handle is self._handle:
            self._handle = None
        if self._started is None or not self._started.is_set():
            return                     # refused: play() says so
        self._on_ended(bool(res.result.success), res.result.message, time.monotonic())

    def cancel(self) -> None:
        """Ask the bridge to stop the trajectory playing (jerk-limited); returns at once."""
        handle = self._handle
        if handle is not None:
            self._executor.create_task(handle.cancel_goal_async)

    def destroy(self) -> None:
        """Stop the helper's thread and destroy its node."""
        self._executor.shutdown()
        self._thread.join(timeout=2.0)
        self._client.destroy()
        self._helper.destroy_node()


__all__ = ['BridgeClient']
