# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What an operator's machine sees of the crane: ``python -m helpers.operator_watch SECONDS``.

Spins a CraneCommander for up to SECONDS and prints one JSON line: the seconds from its creation
to the first latched cdpc/bridge_state (and its state), the first cdpc/winch_states (the crane
host's drives) and the first cdpc/payload_estimate (the kinematics node's pose of the payload).
"""

import json
import sys
import time


def main(argv=None):
    """Watch, print the JSON line; exit 0."""
    from cdpc_interfaces.msg import BridgeState
    from geometry_msgs.msg import PointStamped
    import rclpy
    from sensor_msgs.msg import JointState

    from cdpc_ros.client.commander import CraneCommander
    from cdpc_ros.ros.qos import CONTROL_QOS

    seconds = float((sys.argv[1:] if argv is None else argv)[0])
    rclpy.init()
    node = CraneCommander('cdpc_operator_watch')
    t0 = time.monotonic()           # the participant exists: discovery starts here
    first = {}

    def seen(name):
        return lambda _m: first.setdefault(name, time.monotonic() - t0)

    node.create_subscription(JointState, 'cdpc/winch_states', seen('winch_states'), CONTROL_QOS)
    node.create_subscription(PointStamped, 'cdpc/payload_estimate', seen('payload_estimate'),
                             CONTROL_QOS)
    state = None
    while time.monotonic() - t0 < seconds:
        node.spin_for(0.05)
        if node.bridge() is not None and 'bridge_state' not in first:
            first['bridge_state'] = time.monotonic() - t0
            names = {getattr(BridgeState, n): n for n in dir(BridgeState)
                     if n.isupper() and isinstance(getattr(BridgeState, n), int)}
            state = names.get(node.bridge().state, node.bridge().state)
        if len(first) == 3:
            break
    print(json.dumps({**first, 'state': state}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
