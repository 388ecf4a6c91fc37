# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The emergency stop as every node hears it (cdpc/estop, latched and volatile)."""

import threading

from rclpy.event_handler import SubscriptionEventCallbacks
from std_msgs.msg import Bool

from cdpc_ros.ros.qos import ESTOP_LISTEN_QOS


def subscribe_estop(node, callback, callback_group=None):
    """Hear cdpc/estop from any publisher: callback(msg) once per message, in send order.

    A latched (transient local) subscription gets a stop sent before this node started; a volatile
    best-effort one matches every other publisher (``ros2 topic pub`` without QoS options, a button
    node), which the latched one alone would silently not match. A latched publisher reaches both:
    a message older (by its source timestamp) than the last one handed on is dropped, so that the
    second copy of a stop cannot follow its release. The node's executor must hand message
    info to callbacks: rclpy's SingleThreadedExecutor or MultiThreadedExecutor (the EventsExecutor
    of rclpy 7.1.6 raises SystemError on such a callback).
    """
    lock = threading.Lock()
    last = [-1]

    def on_estop(msg, info):
        stamp = info['source_timestamp']
        with lock:
            if stamp < last[0]:
                return
            last[0] = stamp
        callback(msg)

    # each publisher matches one of the two: rclpy's warning about the other is noise
    quiet = SubscriptionEventCallbacks(incompatible_qos=lambda event: None)
    return [node.create_subscription(Bool, 'cdpc/estop', on_estop, qos,
                                     callback_group=callback_group, event_callbacks=quiet)
            for qos in ESTOP_LISTEN_QOS]
