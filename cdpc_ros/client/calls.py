# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Waiting on ROS from a client: spin a node until something holds, call a service.

Both spin with ``spin_once``: ``spin_until_future_complete`` costs 15 to 30 ms per call on these
machines, a ``spin_once`` loop under a millisecond.
"""

import time

import rclpy


def spin_until(node, predicate, timeout, step=0.01):
    """Spin a node until predicate() or timeout (s); return predicate()."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=step)
    return predicate()


#: Time a client waits after it first finds its server (s). wait_for_service and
#: wait_for_server see the server from the client's side only; Fast DDS's server drops an answer
#: when it has not matched the client's reader within 100 ms of the request (rmw_fastrtps,
#: rmw_send_response), which a busy machine's discovery may take: the request would go
#: unanswered (seen with 0.5 s on a loaded 2-core machine: a winch trajectory's goal answer lost
#: in 4 of 5 runs of the motor-bridge tests).
DISCOVERY_SETTLE = 1.0


def call(node, client, request, timeout=10.0):
    """Call a service and wait for the answer with :func:`spin_until`.

    Raises
    ------
    TimeoutError
        If the service is not there or does not answer in time.
    """
    if not client.service_is_ready():
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {client.srv_name} is not available')
        spin_until(node, lambda: False, DISCOVERY_SETTLE)    # the server matches our reader
    future = client.call_async(request)
    if not spin_until(node, future.done, timeout, step=0.005):
        client.remove_pending_request(future)
        raise TimeoutError(f'service {client.srv_name} did not answer within {timeout} s')
    return future.result()
