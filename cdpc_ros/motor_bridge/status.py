# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the motor bridge tells: its state on cdpc/bridge_state (latched) and /diagnostics."""

import math

from cdpc_interfaces.msg import BridgeState

from cdpc_ros.ros.diagnostics import Diagnostics
from cdpc_ros.ros.qos import LATCHED_QOS

#: BridgeState of each bridge mode ('run' is READY until a command stream is captured).
_STATES = {'unconfigured': BridgeState.UNCONFIGURED, 'inactive': BridgeState.INACTIVE,
           'halted': BridgeState.HALTED, 'quick_stop': BridgeState.STOPPED,
           'busy': BridgeState.BUSY}
_LEVELS = {BridgeState.FOLLOWING: 'OK', BridgeState.READY: 'OK', BridgeState.HALTED: 'WARN',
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
        core = self.node.core
        f = core.follower
        if core.mode == 'run':
            captured = f is not None and f.captured
            state = BridgeState.FOLLOWING if captured else BridgeState.READY
            reason = '' if captured else (
                'waiting for a command stream that starts at the drives' if f and f.waiting
                else 'holding: no command yet')
            return state, reason, bool(f and f.watchdog)
        return _STATES[core.mode], core.reason, False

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
        node, core = self.node, self.node.core
        state, reason, watchdog = self.state()
        level = 'WARN' if watchdog else _LEVELS[state]
        f, drives = core.follower, core.drives
        values = {
            'state': state, 'cycles': core.cycles, 'stalls': core.stalls, 'watchdog': watchdog,
            'estop': core.estop,
            'missed_cycles': node.loop.missed if node.loop is not None else 0,
            'lag_rad': round(f.lag, 6) if f else 0.0,
            'max_lag_rad': round(f.max_lag_seen, 6) if f else 0.0,
            'catch_up_cycles': f.catch_up_cycles if f else 0,
            'lost_commands': f.lost if f else 0,
            'interface': node.get_parameter('can.interface').value,
            'simulated': core.sim is not None}
        if drives is not None:
            values.update({'controller_state': drives.controller_state,
                           'last_bus_error': drives.last_bus_error or 'none',
                           'master_heartbeats': drives.frames_sent['heartbeat']})
        text = f'{core.mode}: {reason or core.reason}'
        statuses = [('bridge', level, text, values)]
        if drives is not None and drives.nodes:
            snap = drives.snapshot()
            for cfg in core.configs:
                st = snap[cfg.node_id]
                age = drives.heartbeat_age(cfg.node_id)
                statuses.append((f'drive {cfg.node_id}', 'ERROR' if st.fault else level,
                                 st.fault or st.cia402_state, {
                                     'nmt_state': drives.nmt_state(cfg.node_id),
                                     'cia402_state': st.cia402_state,
                                     'mode': 'cyclic synchronous position (8)',
                                     'last_emcy': f'0x{st.emcy_code:04X}',
                                     'heartbeat_age_ms': 'none' if math.isinf(age)
                                     else f'{age * 1e3:.0f}',
                                     'statusword': f'0x{st.statusword:04X}'}))
        self._diagnostics.publish(statuses)
