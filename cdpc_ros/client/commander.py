# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A Python API for scripts, benches and tests: the crane through its actions and services.

In the manner of nav2_simple_commander's BasicNavigator::

    import rclpy
    from cdpc_ros.client.commander import CraneCommander

    rclpy.init()
    crane = CraneCommander()
    crane.wait_until_ready()
    crane.bridge_transition('configure') and crane.bridge_transition('activate')
    if crane.pick_and_place((-0.5, 0.6), (0.45, 0.9), payload_mass=5.0):
        result = crane.wait_until_done()
        print(result.status, result.error)
    crane.destroy_node()
    rclpy.shutdown()

Goals go through the actions ``cdpc/move_to`` and ``cdpc/pick_and_place`` (feedback, result,
cancel); the statics, the bridge's lifecycle and parameters through their services. Results are
fields and enums (:class:`GoalResult`, :class:`GoalStatus`), never log text. Waiting is done with
``spin_once`` (cdpc_ros.client.calls).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import enum
import math
import time
from typing import Any, Optional, Sequence, Tuple, Union

from action_msgs.msg import GoalStatus as ActionStatus
from cdpc_interfaces.action import MoveTo, PickAndPlace
from cdpc_interfaces.msg import BridgeState, MotionStatus
from cdpc_interfaces.srv import ComputeInclination, ComputeWorkspace, DistributeTensions
from geometry_msgs.msg import Point
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionClient
from rclpy.node import Node
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from cdpc_ros.client import calls
from cdpc_ros.ros.qos import ESTOP_QOS, LATCHED_QOS, REQUESTS_QOS

#: Lifecycle transitions of the motor bridge by label.
TRANSITIONS = {'configure': Transition.TRANSITION_CONFIGURE,
               'activate': Transition.TRANSITION_ACTIVATE,
               'deactivate': Transition.TRANSITION_DEACTIVATE,
               'cleanup': Transition.TRANSITION_CLEANUP,
               'shutdown': Transition.TRANSITION_ACTIVE_SHUTDOWN}
#: The lifecycle state each transition ends in.
TRANSITION_TARGETS = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
                      'cleanup': 'unconfigured', 'shutdown': 'finalized'}


class GoalStatus(enum.Enum):
    """How a goal ended (or that it did not yet)."""

    RUNNING = 'running'
    SUCCEEDED = 'succeeded'
    CANCELED = 'canceled'
    ABORTED = 'aborted'
    REJECTED = 'rejected'
    TIMED_OUT = 'timed out'


@dataclass(frozen=True)
class GoalResult:
    """The end of a goal.

    Attributes
    ----------
    status : GoalStatus
    message : str
        Why it did not succeed ('' when it did).
    final_payload : (float, float) or None
        Payload point from the measured winch angles at the end (m).
    error : float
        Its distance to the target (m); NaN when unknown.
    duration : float
        From acceptance to the end (s).
    """

    status: GoalStatus
    message: str = ''
    final_payload: Optional[Tuple[float, float]] = None
    error: float = math.nan
    duration: float = 0.0

    @property
    def success(self) -> bool:
        """Whether the goal succeeded."""
        return self.status == GoalStatus.SUCCEEDED


_STATUS = {ActionStatus.STATUS_SUCCEEDED: GoalStatus.SUCCEEDED,
           ActionStatus.STATUS_CANCELED: GoalStatus.CANCELED,
           ActionStatus.STATUS_ABORTED: GoalStatus.ABORTED}


class CraneCommander(Node):
    """A client node of the crane (see the module docstring).

    Parameters
    ----------
    node_name : str
    namespace : str
        The namespace the crane's nodes run in.
    """

    def __init__(self, node_name: str = 'cdpc_commander', namespace: str = ''):
        super().__init__(node_name, namespace=namespace)
        # every client of an action in a process reads every answer: the server's queue depths
        queues = dict(goal_service_qos_profile=REQUESTS_QOS,
                      cancel_service_qos_profile=REQUESTS_QOS,
                      result_service_qos_profile=REQUESTS_QOS)
        self._actions = {'move_to': ActionClient(self, MoveTo, 'cdpc/move_to', **queues),
                         'pick_and_place': ActionClient(self, PickAndPlace,
                                                        'cdpc/pick_and_place', **queues)}
        self._settled = set()      # actions used once: their server has matched our readers
        self._estop = self.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        self._status: Optional[MotionStatus] = None
        self._bridge: Optional[BridgeState] = None
        self.create_subscription(MotionStatus, 'cdpc/motion_status',
                                 lambda m: setattr(self, '_status', m), LATCHED_QOS)
        self.create_subscription(BridgeState, 'cdpc/bridge_state',
                                 lambda m: setattr(self, '_bridge', m), LATCHED_QOS)
        self._service_clients = {}
        self._goal = None            # (handle, result future, accepted time)
        self._feedback = None

    # -- waiting --------------------------------------------------------------------------------
    def spin_until(self, predicate: Callable[[], object], timeout: float,
                   step: float = 0.01) -> bool:
        """Spin this node until predicate() or timeout (s); return predicate()."""
        return bool(calls.spin_until(self, predicate, timeout, step))

    def spin_for(self, seconds: float) -> None:
        """Spin this node for a while (messages arrive)."""
        self.spin_until(lambda: False, seconds)

    def wait_until_ready(self, timeout: float = 30.0) -> bool:
        """Wait for both action servers and the kinematics' first status."""
        return self.spin_until(lambda: all(a.server_is_ready() for a in self._actions.values())
                               and self._status is not None, timeout)

    def _call(self, kind, name, request, timeout=20.0):
        client = self._service_clients.get(name)
        if client is None:
            client = self._service_clients[name] = self.create_client(
                kind, name, qos_profile=REQUESTS_QOS)
        return calls.call(self, client, request, timeout)

    # -- goals ----------------------------------------------------------------------------------
    def move_to(self, x: float, y: float, payload_mass: float = 0.0,
                platform_height: float = math.nan, timeout: float = 30.0) -> bool:
        """Send a move_to goal; True if it was accepted (the planner checked it whole)."""
        goal = MoveTo.Goal(target=Point(x=float(x), y=float(y)), payload_mass=float(payload_mass),
                           platform_height=float(platform_height))
        return self._send('move_to', goal, timeout)

    def pick_and_place(self, pick: Sequence[float], place: Sequence[float],
                       payload_mass: float, clearance: float = 0.0,
                       timeout: float = 30.0) -> bool:
        """Send a pick_and_place goal; True if it was accepted."""
        goal = PickAndPlace.Goal(pick=Point(x=float(pick[0]), y=float(pick[1])),
                                 place=Point(x=float(place[0]), y=float(place[1])),
                                 payload_mass=float(payload_mass), clearance=float(clearance))
        return self._send('pick_and_place', goal, timeout)

    def _send(self, kind, goal, timeout):
        client = self._actions[kind]
        if not client.wait_for_server(timeout_sec=timeout):
            raise TimeoutError(f'action cdpc/{kind} is not available')
        if kind not in self._settled:                  # the server matches our readers
            self.spin_for(calls.DISCOVERY_SETTLE)
            self._settled.add(kind)
        self._feedback = None
        future = client.send_goal_async(goal, feedback_callback=lambda m: setattr(
            self, '_feedback', m.feedback))
        if not self.spin_until(future.done, timeout):
            raise TimeoutError(f'cdpc/{kind} did not answer the goal within {timeout} s')
        handle = future.result()
        if not handle.accepted:
            self._goal = None
            return False
        self._goal = (handle, handle.get_result_async(), time.monotonic())
        return True

    def feedback(self) -> Union[MoveTo.Feedback, PickAndPlace.Feedback, None]:
        """Return the last feedback of the running goal (phase, progress, payload), or None."""
        return self._feedback

    def is_done(self) -> bool:
        """Whether no goal runs (the last one ended, or none was sent)."""
        return self._goal is None or self._goal[1].done()

    def wait_until_done(self, timeout: float = 120.0) -> GoalResult:
        """Wait for the running goal's end; its GoalResult (TIMED_OUT after timeout)."""
        if self._goal is None:
            return GoalResult(GoalStatus.REJECTED, 'no goal was accepted')
        handle, future, t0 = self._goal
        if not self.spin_until(future.done, timeout):
            return GoalResult(GoalStatus.TIMED_OUT, f'no result within {timeout} s',
                              duration=time.monotonic() - t0)
        res = future.result()
        r = res.result
        payload = None if math.isnan(r.error) else (r.final_payload.x, r.final_payload.y)
        return GoalResult(_STATUS.get(res.status, GoalStatus.ABORTED), r.message, payload,
                          r.error, time.monotonic() - t0)

    def cancel(self, timeout: float = 10.0) -> bool:
        """Cancel the running goal (a jerk-limited stop); True if the cancel was accepted."""
        if self._goal is None or self._goal[1].done():
            return False
        future = self._goal[0].cancel_goal_async()
        if not self.spin_until(future.done, timeout):
            return False
        return len(future.result().goals_canceling) > 0

    def estop(self, active: bool = True) -> None:
        """Publish the emergency stop (latched): True aborts and refuses, False releases."""
        self._estop.publish(Bool(data=bool(active)))

    def status(self) -> Optional[MotionStatus]:
        """Return the kinematics node's last cdpc/motion_status."""
        return self._status

    def bridge(self) -> Optional[BridgeState]:
        """Return the motor bridge's last cdpc/bridge_state."""
        return self._bridge

    def wait_for_state(self, states: Sequence[str], timeout: float, detail: str = '') -> bool:
        """Wait until the motion status is one of states (and its detail contains detail)."""
        return self.spin_until(lambda: self._status is not None and self._status.state in states
                               and detail in self._status.detail, timeout)

    # -- statics --------------------------------------------------------------------------------
    def distribute_tensions(self, x: float, y: float,
                            payload_mass: float) -> DistributeTensions.Response:
        """cdpc/distribute_tensions at P = (x, y): its DistributeTensions response."""
        return self._call(DistributeTensions, 'cdpc/distribute_tensions',
                          DistributeTensions.Request(x=float(x), y=float(y),
                                                     payload_mass=float(payload_mass)))

    def compute_inclination(self, x: float, y: float, payload_mass: float, hoist_length: float,
                            method: str = '') -> ComputeInclination.Response:
        """cdpc/compute_inclination: its ComputeInclination response."""
        return self._call(ComputeInclination, 'cdpc/compute_inclination',
                          ComputeInclination.Request(x=float(x), y=float(y),
                                                     payload_mass=float(payload_mass),
                                                     hoist_length=float(hoist_length),
                                                     method=method))

    def compute_workspace(self, total_mass: float, max_payload_height: float,
                          resolution: float) -> ComputeWorkspace.Response:
        """cdpc/compute_workspace: its ComputeWorkspace response."""
        return self._call(ComputeWorkspace, 'cdpc/compute_workspace', ComputeWorkspace.Request(
            total_mass=float(total_mass), max_payload_height=float(max_payload_height),
            resolution=float(resolution)), timeout=60.0)

    # -- the other nodes ------------------------------------------------------------------------
    def set_node_parameters(self, node: str, **values: object) -> list:
        """Set parameters of another node, e.g. ``compensation='icr'`` on ``kinematics``.

        Returns the SetParametersResult of each, in order. (Not ``set_parameters``: that is
        rclpy's Node method for this node's own parameters.)
        """
        params = []
        for name, value in values.items():
            if isinstance(value, bool):
                pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
            elif isinstance(value, str):
                pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            elif isinstance(value, int):
                pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
            else:
                pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                    double_value=float(value))
            params.append(Parameter(name=name, value=pv))
        return list(self._call(SetParameters, f'{node}/set_parameters',
                               SetParameters.Request(parameters=params)).results)

    def bridge_transition(self, label: str, timeout: float = 30.0) -> bool:
        """Run a lifecycle transition of the motor bridge (configure, activate, ...).

        A request can be lost while DDS still matches a new client to the service (the server
        was discovered, its reader not yet matched): without an answer within 10 s the bridge's
        state is asked, and the request sent again only if the bridge is still where it was.
        """
        req = ChangeState.Request(transition=Transition(id=TRANSITIONS[label]))
        deadline = time.monotonic() + timeout
        before = None
        while True:
            left = deadline - time.monotonic()
            try:
                return bool(self._call(ChangeState, 'motor_bridge/change_state', req,
                                       min(10.0, max(left, 0.1))).success)
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise
            state = self._settled_state(deadline)
            if state is None:
                raise TimeoutError(f'the motor bridge did not finish {label} within {timeout} s')
            if before is None:
                before = state
            if state == TRANSITION_TARGETS[label]:
                return True
            if state != before:
                return False

    def _settled_state(self, deadline):
        """Return the bridge's lifecycle state once no transition runs (None at the deadline)."""
        while time.monotonic() < deadline:
            try:
                state = self.bridge_lifecycle_state()
            except TimeoutError:
                continue
            if state in TRANSITION_TARGETS.values() or state == 'unconfigured':
                return state
            self.spin_for(0.1)
        return None

    def bridge_lifecycle_state(self) -> str:
        """Return the motor bridge's lifecycle state label."""
        return self._call(GetState, 'motor_bridge/get_state',
                          GetState.Request()).current_state.label

    def call_service(self, kind: type, name: str, request: Any, timeout: float = 20.0) -> Any:
        """Call a service of the crane's processes by type and name; its response.

        For what has no method here, e.g. the simulated crane's ``cdpc_plant/steady_payload``
        (std_srvs/Trigger). Raises TimeoutError when it is not there or does not answer.
        """
        return self._call(kind, name, request, timeout)

    def bridge_service(self, name: str) -> Tuple[bool, str]:
        """Call motor_bridge/enable, halt or recover: (success, message)."""
        res = self._call(Trigger, f'motor_bridge/{name}', Trigger.Request())
        return res.success, res.message


__all__ = ['CraneCommander', 'GoalResult', 'GoalStatus']
