# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's goals: the services and actions move_to and pick_and_place.

A request is planned and checked whole in the control loop's idle time (cdpc_ros.planning.motion,
cdpc_ros.planning.trajectory.iter_check_plan) and its winch trajectory accepted by the motor bridge
before it is accepted; one goal runs at a time, and a
request that comes while another is being planned is refused. An action goal gets feedback at
10 Hz and its result when the motion ends; a cancel is the motion's jerk-limited stop
(:meth:`MotionController.stop`, played by the bridge).
"""

import math
import time

from cdpc_interfaces.action import MoveTo as MoveToAction, PickAndPlace as PickAndPlaceAction
from cdpc_interfaces.srv import MoveTo, PickAndPlace
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future

from cdpc_ros.bridge_core.trajectory import START_OFF
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.controller import start_pose
from cdpc_ros.ros.conversions import point_to_xy, xy_to_point
from cdpc_ros.ros.qos import REQUESTS_QOS
from cdpc_ros.timing.loop import IdleJob

#: The action type of each goal kind.
ACTIONS = {'move_to': MoveToAction, 'pick_and_place': PickAndPlaceAction}


class GoalInterface:
    """Serve ``cdpc/move_to`` and ``cdpc/pick_and_place`` (services and actions) for a node.

    Parameters
    ----------
    node : KinematicsNode
        Gives ``ctl`` (the MotionController), ``_lock``, ``planner()``, ``loop``, ``crane``,
        ``rate``, ``p(name)``, ``bridge`` and ``watch``.
    """

    def __init__(self, node):
        self.node = node
        self._reserved = False              # a request is being planned
        self._pending = self._active = None
        group = ReentrantCallbackGroup()
        node.create_service(MoveTo, 'cdpc/move_to', self._srv_move_to, callback_group=group,
                            qos_profile=REQUESTS_QOS)
        node.create_service(PickAndPlace, 'cdpc/pick_and_place', self._srv_pick_and_place,
                            callback_group=group, qos_profile=REQUESTS_QOS)
        self._actions = [ActionServer(
            node, kind, f'cdpc/{name}', self._execute, callback_group=group,
            goal_callback=lambda goal, n=name: self._on_goal(n, goal),
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel,
            goal_service_qos_profile=REQUESTS_QOS, cancel_service_qos_profile=REQUESTS_QOS,
            result_service_qos_profile=REQUESTS_QOS)
            for name, kind in ACTIONS.items()]
        node.create_timer(0.1, self._feedback)

    def destroy(self):
        """Destroy the action servers (before the node goes)."""
        for server in self._actions:
            server.destroy()

    # -- requests: planned and checked in the control loop's idle time ---------------------------
    def plan(self, kind, args):
        """Plan, check and start a request (:meth:`begin`); returns (plan, target, extra).

        Raises ValueError saying why it is refused.
        """
        node = self.node
        with node._lock:
            refusal = node.ctl.refusal() or ('refused: busy planning another request'
                                             if self._reserved else '')
            if refusal:
                raise ValueError(refusal)
            self._reserved = True
            planner, mass = node.planner(), node.ctl.payload_mass
            ctl = node.ctl      # the winches hold: the plan starts at their equilibrium
            start, start_q = start_pose(node.crane, ctl.task, ctl.held_q, ctl.ik, mass,
                                        args[1] if kind == 'move_to' and _finite(args[1])
                                        else mass)
            theta = node.ctl.ik.theta if node.ctl.ik else None
        try:
            build = planner.move(start, *args) if kind == 'move_to' else \
                planner.pick_and_place(start, mass, *args)

            def steps():
                made = yield from build
                plan, extra = made if isinstance(made, tuple) else (made, None)
                check = yield from tj.iter_check_plan(node.crane, plan, 1.0 / node.rate,
                                                      planner.mode, theta_guess=theta,
                                                      start_q=start_q)
                return plan, check.plan_samples, extra
            job = IdleJob(steps())
            try:
                plan, samples, extra = node.loop.submit(job).wait(node.p('plan_check_timeout'))
            except (RuntimeError, TimeoutError) as err:
                job.cancel(err)
                raise ValueError(f'the plan could not be checked: {err}') from None
            except ValueError:
                raise
            except Exception as err:  # noqa: B902 - a request must never end the node
                node.get_logger().error(f'{kind} request failed: {type(err).__name__}: {err}')
                raise ValueError(f'internal error: {type(err).__name__}: {err}') from None
            target = point_to_xy_any(args[0] if kind == 'move_to' else args[1])
            self.begin(kind, plan, samples, target)
            return plan, target, extra
        finally:
            self._reserved = False

    def begin(self, kind, plan, samples, target):
        """Start a checked plan: its trajectory sent whole to the bridge, which accepted it.

        Raises ValueError if the controller refuses it now or the bridge refuses it (nothing
        moved then).
        """
        node = self.node
        local = node.bridge is None or len(samples.t) < 2
        with node._lock:
            refusal = node.ctl.refusal()   # an estop may have come while the plan was checked
            if refusal:
                raise ValueError(refusal)
            node.ctl.begin(plan, samples, kind, target, time.monotonic(), local=local)
        if not local:
            try:
                node.bridge.play(samples)
            except ValueError as err:
                with node._lock:
                    node.ctl.refused(f'refused: {err}')
                    if START_OFF in str(err):    # the pose held is not the drives': measure it
                        node.ctl.lose_pose(f'the motor bridge refused the start ({err}): the '
                                           'pose is measured again')
                        node.watch.reset()
                raise ValueError(f'refused: {err}') from None
        node.get_logger().info(f'{kind} accepted: {plan.duration:.2f} s')

    def _srv_move_to(self, req, res):
        try:
            plan, target, ik = self.plan('move_to', (point_to_xy(req.target), req.payload_mass,
                                                     req.platform_height))
            res.accepted, res.duration = True, plan.duration
            res.platform_target, res.theta, res.hoist_length = xy_to_point(ik.p), ik.theta, \
                ik.hoist_length
        except ValueError as err:
            res = MoveTo.Response(accepted=False, message=str(err))
        return res

    def _srv_pick_and_place(self, req, res):
        try:
            plan, target, _ = self.plan('pick_and_place', (
                point_to_xy(req.pick), point_to_xy(req.place), req.payload_mass, req.clearance))
            res.accepted, res.duration = True, plan.duration
        except ValueError as err:
            res = PickAndPlace.Response(accepted=False, message=str(err))
        return res

    # -- actions ------------------------------------------------------------------------------
    def _on_goal(self, kind, goal):
        args = (point_to_xy(goal.target), goal.payload_mass, goal.platform_height) \
            if kind == 'move_to' else (point_to_xy(goal.pick), point_to_xy(goal.place),
                                       goal.payload_mass, goal.clearance)
        try:
            self.plan(kind, args)          # planned, checked and playing on the bridge
        except ValueError as err:
            self.node.get_logger().warning(f'{kind} goal rejected: {err}')
            return GoalResponse.REJECT
        self._pending = kind
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle):
        kind, self._pending = self._pending, None
        self._active = {'handle': handle, 'kind': kind, 'future': Future(), 'refused': ''}
        handle.execute()

    async def _execute(self, handle):
        return await self._active['future']

    def _on_cancel(self, handle):
        active = self._active
        if active is None or active['handle'] is not handle:
            return CancelResponse.REJECT
        with self.node._lock:
            stopping = self.node.ctl.stop()
        return CancelResponse.ACCEPT if stopping else CancelResponse.REJECT

    def _feedback(self):
        """Publish the active goal's feedback (10 Hz), and its result when the motion ends."""
        active = self._active
        if active is None:
            return
        handle, action = active['handle'], ACTIONS[active['kind']]
        ctl = self.node.ctl
        with self.node._lock:
            outcome = (False, active['refused']) if active['refused'] else ctl.result
            phase, progress, estimate = ctl.feedback()
            error = ctl.goal_error()
        if outcome is None:
            fb = action.Feedback(phase=phase, progress=float(progress))
            if estimate is not None:
                fb.payload = xy_to_point(estimate)
            handle.publish_feedback(fb)
            return
        success, message = outcome
        result = action.Result(success=success, message=message,
                               error=float('nan') if error is None else error)
        if estimate is not None:
            result.final_payload = xy_to_point(estimate)
        if handle.is_cancel_requested and not success:
            handle.canceled()
        elif success:
            handle.succeed()
        else:
            handle.abort()
        self._active = None
        active['future'].set_result(result)


def _finite(value):
    """Whether a request's number is a finite one (else the planner says what is wrong)."""
    try:
        return math.isfinite(float(value)) and float(value) >= 0.0
    except (TypeError, ValueError):
        return False


def point_to_xy_any(xy):
    """Return an (x, y) array from a Point or a sequence."""
    return point_to_xy(xy) if hasattr(xy, 'x') else xy
