# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the motor bridge tells: its state on cdpc/bridge_state (latched) and /diagnostics."""

from cdpc_interfaces.msg import BridgeState

from cdpc_ros.ros.diagnostics import Diagnostics
from cdpc_ros.ros.qos import LATCHED_QOS

#: BridgeState of each bridge mode ('run' is READY until a command stream is captured).
_STATES = {'unconfigured': BridgeState.UNCONFIGURED, 'inactive': BridgeState.INACTIVE,
           'halted': BridgeState.HALTED, 'quick_stop': BridgeState.STOPPED,
           'busy': BridgeState.BUSY}
_LEVELS = {BridgeState.FOLLOWING: 'OK', BridgeState.READY: 'OK', BridgeState.PLAYING: 'OK',
           BridgeState.HALTED: 'WARN',
           BridgeState.STOPPED: 'ERROR', BridgeState.INACTIVE: 'STALE',
           BridgeState.UNCONFIGURED: 'STALE', BridgeState.BUSY: 'STALE'}


class BridgeStatus:
    """Publish a MotorBridgeNode's state (on change) and its diagnostics (on a timer)."""

    def __init__(self, node):
        self.node = node
        self._pub = node.create_publisher(BridgeState, 'cdpc/bridge_state', LATCHED_QOS)
        self._diagnostics = Diagnostics(node, 'cdpc_winch_drives')
        self._last = None

    def state(self):
        """(BridgeState constant, reason, watchdog) of the node now."""
        st = self.node.state
        if st['mode'] == 'run' and st.get('playing'):
            return BridgeState.PLAYING, '', False
        if st['mode'] == 'run':
            captured = st['captured']
            state = BridgeState.FOLLOWING if captured else BridgeState.READY
            reason = '' if captured else (
                'waiting for a command stream that starts at the drives' if st['waiting']
                else 'holding: no command yet')
            return state, reason, bool(st['watchdog'])
        return _STATES[st['mode']], st['reason'], False

    def publish_state(self, repeat=False):
        """Publish cdpc/bridge_state if it changed (or repeat it anyway)."""
        now = self.state()
        if now == self._last and not repeat:
            return
        self._last = now
        msg = BridgeState(state=now[0], reason=now[1], watchdog=now[2])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self._pub.publish(msg)

    def publish_diagnostics(self):
        """Publish the bridge and each drive on /diagnostics, and the state again.

        The state is repeated so that a subscriber that heard an impostor on cdpc/bridge_state
        (or missed a change) holds the bridge's true state again within one period.
        """
        self.publish_state(repeat=True)
        node = self.node
        st, can = node.state, node.can
        stats = can.stats if can is not None else {}
        state, reason, watchdog = self.state()
        level = 'WARN' if watchdog else _LEVELS[state]
        values = {'state': state, 'estop': node.estop, 'watchdog': watchdog,
                  'interface': node.get_parameter('can.interface').value,
                  'can_process': 'none' if can is None else
                  ('dead' if can.dead else f'pid {can.proc.pid}')}
        values.update({k: v for k, v in stats.items() if k not in ('drives', 'warnings')})
        text = f"{st['mode']}: {reason or st['reason']}"
        statuses = [('bridge', 'ERROR' if can is not None and can.dead else level, text,
                     values)]
        for drive in stats.get('drives', ()):
            d = dict(drive)
            fault, nid = d.pop('fault'), d.pop('node_id')
            d.pop('position', None)
            d['mode'] = 'cyclic synchronous position (8)'
            statuses.append((f'drive {nid}', 'ERROR' if fault else level,
                             fault or d['cia402_state'], d))
        self._diagnostics.publish(statuses)
