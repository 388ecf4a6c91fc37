# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Start installed nodes as separate processes and give the test a client node."""

import contextlib
import os

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy

from cdpc_ros.client.launching import NodeProcess
from cdpc_ros.client.calls import call

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, 'config', 'crane.yaml')


@contextlib.contextmanager
def running_nodes(log_dir, *specs):
    """Run (executable, ros_args[, args]) specs as processes; yield a client rclpy node.

    ``args``: the executable's own options, before ``--ros-args``.
    """
    procs = [NodeProcess(exe, CONFIG, ros_args, log_dir=str(log_dir),
                         args=rest[0] if rest else ()) for exe, ros_args, *rest in specs]
    rclpy.init()
    node = rclpy.create_node('cdpc_test_client')
    try:
        yield node, procs
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            code = p.stop()
            assert code in (0, -2), f'{p.name} exited with {code}:\n{p.output()[-3000:]}'


def set_parameter(node, client, name, value):
    """Set one string or float parameter through a node's set_parameters service (a client of
    ``SetParameters``); return its SetParametersResult."""
    if isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    res = call(node, client, SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    return res.results[0]
