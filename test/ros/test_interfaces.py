# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc_interfaces: every service type served and called across two processes over DDS."""

import os
import subprocess
import sys
import time

from helpers.interface_roundtrip import diff, fill, SERVICES
import rclpy


def test_imports():
    from cdpc_interfaces.msg import MotionStatus
    from cdpc_interfaces.srv import (ComputeInclination, ComputeWorkspace,  # noqa: F401
                                     DistributeTensions, MoveTo, PickAndPlace)

    status = MotionStatus(state='idle', progress=1.0)
    assert status.state == 'idle'
    assert len(DistributeTensions.Response().stiffness) == 16
    assert len(DistributeTensions.Response().tensions) == 3


def test_every_service_round_trips_over_fastrtps(tmp_path):
    assert os.environ.get('RMW_IMPLEMENTATION') == 'rmw_fastrtps_cpp'
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    helper = os.path.join(root, 'test', 'helpers', 'interface_roundtrip.py')
    server = subprocess.Popen([sys.executable, helper, 'serve'],
                              cwd=root, stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout.readline().strip() == 'ready'
        import cdpc_interfaces.srv as srv

        rclpy.init()
        node = rclpy.create_node('interface_roundtrip_client')
        try:
            for seed, name in enumerate(SERVICES, start=3):
                kind = getattr(srv, name)
                client = node.create_client(kind, f'roundtrip/{name}')
                assert client.wait_for_service(timeout_sec=20.0), name
                future = client.call_async(fill(kind.Request(), seed))
                deadline = time.monotonic() + 20.0
                while not future.done() and time.monotonic() < deadline:
                    rclpy.spin_once(node, timeout_sec=0.05)
                response = future.result()
                assert response is not None, name
                assert response.message == 'request ok', (name, response.message)
                expected = fill(kind.Response(), seed)
                expected.message = 'request ok'
                assert diff(response, expected) == [], name
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    finally:
        server.terminate()
        server.wait(timeout=10)
