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


def call(node, client, request, timeout=10.0):
    """Call a service and wait for the answer with :func:`spin_until`.

    Raises
    ------
    TimeoutError
        If the service is not there or does not answer in time.
    """
    if not client.service_is_ready() and not client.wait_for_service(timeout_sec=timeout):
        raise TimeoutError(f'service {client.srv_name} is not available')
    future = client.call_async(request)
    if not spin_until(node, future.done, timeout, step=0.005):
        client.remove_pending_request(future)
        raise TimeoutError(f'service {client.srv_name} did not answer within {timeout} s')
    return future.result()
