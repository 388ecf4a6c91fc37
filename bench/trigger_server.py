# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""An empty std_srvs/Trigger service in its own process: the baseline of a service call."""

import rclpy
from rclpy.executors import ExternalShutdownException
from std_srvs.srv import Trigger


def main():
    """Serve bench/trigger until interrupted."""
    rclpy.init()
    node = rclpy.create_node('bench_trigger')

    def cb(req, res):
        res.success = True
        return res

    node.create_service(Trigger, 'bench/trigger', cb)
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
