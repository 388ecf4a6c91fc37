# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Baseline servers in their own process: an empty std_srvs/Trigger, or an empty tensions call.

``python bench/trigger_server.py`` serves ``bench/trigger`` (Trigger: the baseline of a service
call). With ``--tensions`` it serves ``bench/distribute_tensions`` instead, a DistributeTensions
server that does no work and answers a fixed response of the real one's sizes: what the larger
messages alone cost. Both spin rclpy's SingleThreadedExecutor (as ``rclpy.spin`` does); with
``--events`` the Trigger server spins rclpy's EventsExecutor, as the statics node does, and
serves ``bench/trigger_events``.
"""

import sys

from cdpc_interfaces.srv import DistributeTensions
import numpy as np
import rclpy
from std_srvs.srv import Trigger

from cdpc_ros.ros.parameters import declare_table
from cdpc_ros.ros.spin import executor_row, run

#: The fixed answer of the empty tensions server (the sizes of a real one).
TENSIONS = np.array([100.0, 120.0, 90.0])
STIFFNESS = np.zeros(16)


def main(argv=None):
    """Serve bench/trigger (or bench/distribute_tensions with --tensions) until interrupted."""
    flags = sys.argv[1:] if argv is None else argv
    tensions, events = '--tensions' in flags, '--events' in flags

    def node_factory():
        node = rclpy.create_node('bench_tensions' if tensions else 'bench_trigger'
                                 + ('_events' if events else ''))
        declare_table(node, [executor_row('events' if events else 'single')])

        def trigger(req, res):
            res.success = True
            return res

        def distribute(req, res):
            res.tensions, res.theta, res.delta_t = TENSIONS, 0.1, 20.0
            res.feasible, res.margin, res.stiffness, res.stable = True, 50.0, STIFFNESS, True
            res.success = True
            return res

        if tensions:
            node.create_service(DistributeTensions, 'bench/distribute_tensions', distribute)
        else:
            node.create_service(Trigger, 'bench/trigger_events' if events else 'bench/trigger',
                                trigger)
        print('ready', flush=True)
        return node

    run(node_factory)


if __name__ == '__main__':
    main()
