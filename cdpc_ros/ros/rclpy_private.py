# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Every use of rclpy's private API, in one place.

A subscription waited on by a thread of its own (rclpy's ``_rclpy.WaitSet``, the subscription's
callback type) and the lifecycle change_state guard (``node._service_change_state``,
``node._state_machine``). An rclpy release that changes them breaks this module only.
"""

import threading

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription


class SideSubscription:
    """One topic of a node, received in a thread of its own that waits on it alone.

    Every wake of an rclpy executor walks all of its nodes' entities (parameter and lifecycle
    services, actions, timers, QoS event handlers) in Python and runs the callback as a task:
    measured on two loaded cores, 1.2 ms per message for a small node's SingleThreadedExecutor
    and several for a node with actions, at the rate of the topic. Here a hidden helper node
    (``name``: no parameter services, no rosout; a leading ``_`` hides it from ``ros2 node
    list``) holds the subscription, and the thread waits on one wait set (the subscription and a
    guard condition that wakes it to stop), made once, as rclpy's ``wait_for_message`` waits;
    every message waiting is taken at a wake. The callback gets the message, and the message
    info if it takes two arguments, as an executor would hand them. The topic is resolved by
    ``node``, so its namespace and remaps apply. The subscription's QoS events are not served
    (rclpy's incompatible-QoS warning is not logged for it). An exception of the callback is
    logged (throttled) and the thread goes on.
    """

    #: Longest wait (s) before the thread looks whether its context is still up.
    POLL_S = 0.25
    _ERRORS = (InvalidHandle, _rclpy.RCLError)

    def __init__(self, node, msg_type, topic, callback, qos, name, thread_name):
        self.topic = node.resolve_topic_name(topic)
        self.node = rclpy.create_node(
            name, namespace=node.get_namespace(), context=node.context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self.subscription = self.node.create_subscription(msg_type, self.topic, callback, qos)
        self._wake = self.node.create_guard_condition(lambda: None)
        self._logger = node.get_logger()
        self._running = True
        self.thread = threading.Thread(target=self._spin, name=thread_name, daemon=True)
        self.thread.start()

    def _spin(self):
        sub, wake, context = self.subscription, self._wake, self.node.context
        with_info = sub._callback_type is Subscription.CallbackType.WithMessageInfo
        timeout = int(self.POLL_S * 1e9)
        with context.handle:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, context.handle)
        while self._running and context.ok():
            try:
                with sub.handle, wake.handle, context.handle:
                    wait_set.clear_entities()
                    wait_set.add_subscription(sub.handle)
                    wait_set.add_guard_condition(wake.handle)
                    wait_set.wait(timeout)
                    while self._running:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is None:
                            break
                        try:
                            if with_info:
                                sub.callback(*taken)
                            else:
                                sub.callback(taken[0])
                        except Exception as err:  # noqa: B902 - a bad message must not end it
                            self._logger.error(f'{self.topic} handling failed: '
                                               f'{type(err).__name__}: {err}',
                                               throttle_duration_sec=1.0)
            except self._ERRORS:
                return          # the subscription or the context is going

    def destroy(self):
        """Stop the thread and destroy the helper node (once; again does nothing)."""
        if self.node is None:
            return
        self._running = False
        try:
            self._wake.trigger()
        except self._ERRORS:
            pass
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        self.node = None


def guard_lifecycle(node):
    """Make a LifecycleNode's change_state refuse, not crash on, a transition it cannot take.

    rclpy 7.1.6 raises out of its change_state service when the transition is not valid in the
    present state (``RCLError: ... Transition is not registered``), which ends the process
    (rclpy#1209, fixed upstream by rclpy PR #1319, not in this release). This wraps the service's
    callback: a transition that is not among the present state's available transitions (by id,
    or by label when one is given) answers ``success: false`` and logs one line, changing
    nothing; any other error of the transition also answers ``success: false``.
    """
    service = node._service_change_state
    original = service.callback
    machine = node._state_machine

    def change_state(request, response):
        state = machine.current_state[1]
        allowed = {t[0]: t[1] for t in machine.available_transitions}
        tid, label = request.transition.id, request.transition.label
        ok = label in allowed.values() if label else tid in allowed
        if not ok:
            names = ', '.join(f'{k} ({v})' for k, v in sorted(allowed.items())) or 'none'
            node.get_logger().warning(
                f"refused lifecycle transition {label or tid!r} in state '{state}': the "
                f'transitions from there are {names}', throttle_duration_sec=1.0)
            response.success = False
            return response
        try:
            return original(request, response)
        except Exception as err:  # noqa: B902 - a request must never end the node
            node.get_logger().error(f'lifecycle transition {label or tid!r} failed: '
                                    f'{type(err).__name__}: {err}')
            response.success = False
            return response

    service.callback = change_state
