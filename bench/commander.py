# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A motor commander in its own process, as the kinematics node is: a slow ramp at a fixed rate.

``python bench/commander.py RATE SECONDS Q1 Q2 Q3``: waits for a subscriber of
cdpc/motor_commands, publishes ``q0 + 0.5 rad/s * t * [1, -1, 0.5]`` every 1/RATE s for SECONDS
and prints one line per command, ``<time.time() at publish> <winch 1 angle>``, then ``done``.
"""

import sys
import time

import numpy as np
import rclpy

from cdpc_ros.ros.conversions import joint_state, WINCH_NAMES
from cdpc_ros.ros.qos import CONTROL_QOS
from sensor_msgs.msg import JointState


def main(argv=None):
    """Publish the ramp and print the publish times."""
    argv = sys.argv[1:] if argv is None else argv
    rate, seconds = float(argv[0]), float(argv[1])
    q0 = np.array([float(v) for v in argv[2:5]])
    rclpy.init()
    node = rclpy.create_node('bench_commander')
    try:
        pub = node.create_publisher(JointState, 'cdpc/motor_commands', CONTROL_QOS)
        t_end = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            time.sleep(0.01)
        time.sleep(0.2)   # discovery settles on both sides
        period = 1.0 / rate
        log = []
        deadline = time.monotonic()
        for k in range(int(seconds * rate)):
            q = q0 + 0.5 * k * period * np.array([1.0, -1.0, 0.5])   # 0.5 rad/s: new targets
            log.append((time.time(), q[0]))
            pub.publish(joint_state(node.get_clock().now().to_msg(), WINCH_NAMES, q))
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))
        print('\n'.join(f'{t:.6f} {float(q)!r}' for t, q in log), flush=True)
        print('done', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
