# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Emergency stops from an operator's machine: ``python -m helpers.operator_estop N``.

N times: waits for the motor bridge READY, publishes cdpc/estop true (latched, as
CraneCommander.estop), waits for the bridge to say STOPPED, releases the stop and recovers the
drives (motor_bridge/recover). Prints one JSON line: ``{"published": [wall-clock s, ...]}``, the
time of each stop's publication, or ``{"error": ...}``.
"""

import json
import sys
import time


def main(argv=None):
    """Publish the stops, print the JSON line; exit 0."""
    from cdpc_interfaces.msg import BridgeState
    import rclpy

    from cdpc_ros.client.commander import CraneCommander

    n = int((sys.argv[1:] if argv is None else argv)[0])
    rclpy.init()
    node = CraneCommander('cdpc_operator_estop')

    def state_is(value):
        return lambda: node.bridge() is not None and node.bridge().state == value

    published = []
    out = {}
    try:
        node.estop(False)
        for k in range(n):
            if not node.spin_until(state_is(BridgeState.READY), 60.0):
                out['error'] = f'stop {k}: the bridge is not READY: {node.bridge()}'
                break
            node.spin_for(0.2)
            published.append(time.time())
            node.estop(True)
            if not node.spin_until(state_is(BridgeState.STOPPED), 10.0):
                out['error'] = f'stop {k}: the bridge did not stop: {node.bridge()}'
                break
            node.estop(False)
            node.spin_for(0.1)
            deadline = time.monotonic() + 20.0
            while not node.bridge_service('recover')[0] and time.monotonic() < deadline:
                node.spin_for(0.2)
        out['published'] = published
    finally:
        print(json.dumps(out), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
