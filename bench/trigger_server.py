# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""An empty std_srvs/Trigger service in its own process: the baseline of a service call."""

import rclpy
from std_srvs.srv import Trigger

from cdpc_ros.node_common import run


def main():
    """Serve bench/trigger until interrupted."""
    def node_factory():
        node = rclpy.create_node('bench_trigger')

        def cb(req, res):
            res.success = True
            return res

        node.create_service(Trigger, 'bench/trigger', cb)
        print('ready', flush=True)
        return node

    run(node_factory)


if __name__ == '__main__':
    main()
