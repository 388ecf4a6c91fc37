# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""motor_bridge_node: the three CiA 402 winch drives over CAN, as a managed lifecycle node.

configure: the drives' EDS checked, the bus opened, the master's heartbeat started, every drive
found and configured by SDO (cdpc_ros.drives). activate: OPERATION ENABLED at the present
position, SYNC at ``control_rate``. deactivate: quick stop, disable (the heartbeat goes on).
cleanup, shutdown and every exit of the process: the goodbye (quick stop, disable, the drives'
master supervision cleared, NMT pre-operational, the heartbeat ends), then the bus is closed.

Commands on ``cdpc/motor_commands`` are judged by the command follower (cdpc_ros.drives.follower)
by the bridge's own clock and limits; the drive group quick-stops on every fault. This node wires
them to ROS: parameters (cdpc_ros.bridge_parameters), topics, services, the state topic.
"""

import math
import threading
import time

import can
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException, ShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from . import bridge_parameters as bp
from .bridge_status import BridgeStatus
from .conversions import joint_command, joint_state, stamp_seconds, WINCH_NAMES
from .drives import cia402 as c
from .drives.errors import DriveError
from .drives.follower import CommandFollower
from .drives.master import WinchDrives
from .drives.simulated import SimulatedDrives
from .loop import PeriodicLoop
from .node_common import declare_crane_parameters, descriptor, guard_lifecycle
from .node_common import report_loop_error, run, subscribe_estop, warn_if_not_realtime
from .node_common import REALTIME_PRIORITY_DOC
from .qos import CONTROL_QOS

OK, FAIL = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
ENABLED = ('run', 'halted', 'quick_stop')


class MotorBridgeNode(LifecycleNode):
    """Bridge between cdpc/motor_commands and the winch drives (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('motor_bridge', **kwargs)
        guard_lifecycle(self)
        self.crane = declare_crane_parameters(self)
        bp.declare(self)
        self.declare_parameter('realtime_priority', 50, descriptor(
            REALTIME_PRIORITY_DOC, read_only=True, low=0, high=99, integer=True))
        self._values()   # refuse a start with parameters that make no drive chain
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.drives = self.sim = self.loop = self.follower = None
        self.configs = []
        self.mode, self.reason = 'unconfigured', 'not configured'
        self.estop = False
        self.cycles = 0
        self.stalls = 0             # SYNC cycles held up by more than half the consumer time
        self.emcy_since = time.monotonic()
        self._last_cycle = None
        self._published = 0.0       # SYNC stamp of the last cdpc/winch_states
        self._seq = None            # DDS publication sequence number of the last command
        self._lock = threading.RLock()     # mode, follower, targets: every change holds it
        self.pub_states = self.create_lifecycle_publisher(JointState, 'cdpc/winch_states',
                                                          CONTROL_QOS)
        self.status = BridgeStatus(self)
        subscribe_estop(self, self._on_estop)
        for name in ('enable', 'halt', 'recover'):
            self.create_service(Trigger, f'motor_bridge/{name}', getattr(self, f'_srv_{name}'))
        self.create_timer(0.5, self.status.publish_diagnostics)
        self.create_timer(0.2, self._check_commanders)
        self._start_command_thread()

    def _values(self):
        names = [n for n, *_ in bp.PARAMETERS]
        values = {n: self.get_parameter(n).value for n in names}
        return bp.validate(values, self.crane)

    def _on_set_parameters(self, params):
        changed = {p.name for p in params}
        locked = sorted(changed & set(bp.SAFETY))
        if locked and self.mode in ENABLED:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(locked)}: safety parameters cannot change while the drives are '
                'enabled (deactivate the bridge first)'))
        names = [n for n, *_ in bp.PARAMETERS]
        values = {n: self.get_parameter(n).value for n in names}
        values.update({p.name: p.value for p in params if p.name in values})
        try:
            bp.validate(values, self.crane)
        except (DriveError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def set_mode(self, mode, reason):
        """Change the bridge's mode (under the lock) and publish the state."""
        with self._lock:
            self.mode, self.reason = mode, reason
        self.status.publish_state()

    # -- lifecycle ----------------------------------------------------------------------------
    def on_configure(self, state):
        """Check the EDS, open the bus, start the heartbeat, find and configure the drives."""
        g = self.get_parameter
        try:
            self.configs, master, self.limits = self._values()
            self.drives = WinchDrives(self.configs, master, self.get_logger().warning)
            self.drives.open()
            self._start_loop()
            if g('simulate_drives').value:
                if not g('can.interface').value == 'virtual':
                    raise DriveError('simulate_drives needs can.interface virtual (the simulated '
                                     'drives live in this process)')
                self.sim = SimulatedDrives.for_crane(
                    self.crane, self.configs, g('can.channel').value,
                    g('simulation.initial_angles').value, g('simulation.home').value)
                self.sim.boot()
            self.drives.wait_for_drives()
            self.drives.configure()
        except (DriveError, can.CanError, OSError, ValueError) as err:
            self.get_logger().error(f'configure failed: {err}')
            self._close()
            self.set_mode('unconfigured', f'configure failed: {err}')
            return FAIL
        self.set_mode('inactive', 'configured')
        self.get_logger().info(
            f"configured {len(self.configs)} drives on {g('can.interface').value}:"
            f"{g('can.channel').value}" + (' (simulated)' if self.sim else ''))
        return OK

    def _enable(self, why):
        """OPERATION ENABLED at the present position; the follower holds there."""
        self.set_mode('busy', why)
        self.drives.clear_faults()
        held = self.drives.enable()
        with self._lock:
            self.follower = CommandFollower(self.limits, self._to_rad(held))
            self.emcy_since = time.monotonic()
            self._last_cycle = None
        if self.estop:
            self._quick_stop('emergency stop (cdpc/estop)')
        else:
            self.set_mode('run', why)

    def on_activate(self, state):
        """OPERATION ENABLED holding the present position, then SYNC and commands."""
        try:
            self._enable('activated')
        except (DriveError, can.CanError) as err:
            self.get_logger().error(f'activate failed: {err}')
            self._disable()
            self.set_mode('inactive', f'activate failed: {err}')
            return FAIL
        self.get_logger().info('drives in OPERATION ENABLED, holding the present position')
        return super().on_activate(state)

    def _disable(self):
        self.set_mode('busy', 'stopping')
        with self._lock:
            targets = self._counts(self.follower.targets) if self.follower else None
        left = self.drives.quick_stop(targets)
        left += self.drives.disable(targets)
        if left:
            self.get_logger().error(f'drive(s) {sorted(set(left))} did not stop and disable')

    def on_deactivate(self, state):
        """Quick stop, then disable voltage; the heartbeat goes on."""
        self._disable()
        self.set_mode('inactive', 'deactivated')
        return super().on_deactivate(state)

    def _goodbye(self):
        """Say goodbye to the drives, then close the bus (every exit).

        Quick stop, disable, clear 0x1016, NMT pre-operational, end the heartbeat.
        """
        if self.drives is not None and self.drives.network is not None:
            self.set_mode('busy', 'goodbye')
            targets = self._counts(self.follower.targets) if self.follower else None
            problems = self.drives.goodbye(targets)
            for problem in problems:
                self.get_logger().error(f'goodbye: {problem}')
            if not problems:
                self.get_logger().info('goodbye: drives quick-stopped, disabled and '
                                       'pre-operational')
        self._close()

    def _close(self):
        if self.loop is not None:
            self.loop.stop()
            self.loop = None
        if self.drives is not None:
            self.drives.close()
            self.drives = None
        if self.sim is not None:
            self.sim.close()
            self.sim = None
        self.follower = None

    def on_cleanup(self, state):
        """Say goodbye to the drives, then close the bus."""
        self._goodbye()
        self.set_mode('unconfigured', 'cleaned up')
        return OK

    def on_shutdown(self, state):
        """Say goodbye to the drives from any state."""
        self._goodbye()
        self.set_mode('unconfigured', 'shut down')
        return OK

    def on_error(self, state):
        """Say goodbye to the drives; the node can be configured again."""
        self._goodbye()
        self.set_mode('unconfigured', 'error')
        return OK

    def close_on_exit(self):
        """SIGINT, SIGTERM: the goodbye before the process ends (node_common.run)."""
        self._goodbye()

    # -- the cycle (its own thread, from configure to the goodbye) -------------------------------
    def _start_loop(self):
        self.loop = PeriodicLoop(self.drives.rate, self._cycle, 'cdpc-sync',
                                 on_error=lambda err: report_loop_error(
                                     self, self.loop, 'SYNC cycle', err),
                                 priority=self.get_parameter('realtime_priority').value).start()
        warn_if_not_realtime(self, self.loop)

    def _cycle(self):
        drives = self.drives
        if drives is None:
            return
        with drives.bus_lock:
            drives.heartbeat()
        with self._lock:
            if self.mode not in ENABLED or self.follower is None:
                return
            now = time.monotonic()
            late, self._last_cycle = (now - self._last_cycle if self._last_cycle else 0.0), now
            snap = drives.snapshot()
            answered = min(st.tpdo_sync for st in snap.values())
            if answered > self._published:      # every drive answered a SYNC not yet told
                self._published = answered
                self._publish_states(answered, snap)
            master = drives.master
            if late + master.master_heartbeat_period >= master.consumer_time \
                    and self.mode != 'quick_stop':
                self._quick_stop(f'the bridge stalled for {late * 1e3:.0f} ms: with a heartbeat '
                                 f'period before it, master.consumer_time '
                                 f'({master.consumer_time * 1e3:.0f} ms) may have run out and the '
                                 'drives stopped by themselves')
            elif late > 0.5 * master.consumer_time:
                self.stalls += 1        # the drives still heard the master: go on, caught up
                self.get_logger().warning(
                    f'the SYNC cycle stalled for {late * 1e3:.0f} ms (the drives hold their '
                    'targets; the commands are caught up at the winch limits)',
                    throttle_duration_sec=5.0)
            if self._check_faults():
                return
            self.cycles += 1
            if self.mode == 'quick_stop':
                cw, targets, fresh = c.CW_QUICK_STOP, self.follower.targets, True
            else:
                watchdog = self.follower.watchdog
                targets, fresh = self.follower.sync(now)
                if watchdog != self.follower.watchdog:
                    self.status.publish_state()
                cw = c.CW_ENABLE_OPERATION
                if self.follower.halted and self.follower.stopped:
                    cw |= c.CW_HALT_BIT
            try:
                with drives.bus_lock:
                    if fresh:
                        drives.send_rpdos({n: cw for n in drives.nodes}, self._counts(targets))
                    drives.send_sync()
            except can.CanError as err:
                drives.report_bus_error(f'CAN bus error on send: {err}')

    def _check_faults(self):
        """Quick-stop on a new fault (heartbeat, EMCY, FAULT, left OE, bus error)."""
        new = self.drives.check(self.emcy_since, enabled=self.mode in ('run', 'halted'))
        if new and self.mode != 'quick_stop':
            self._quick_stop('; '.join(f'drive {n}: {why}' for n, why in sorted(new.items())),
                             fault=True)
            return True
        return False

    def _quick_stop(self, reason, fault=False):
        with self._lock:
            snap = self.drives.snapshot()
            self.follower.hold(self._to_rad({n: st.position for n, st in snap.items()}))
            self.mode, self.reason = 'quick_stop', reason
            try:   # now, not at the next cycle
                with self.drives.bus_lock:
                    self.drives.send_cycle({n: c.CW_QUICK_STOP for n in snap},
                                           self._counts(self.follower.targets))
            except can.CanError as err:
                self.get_logger().error(f'quick stop not sent: {err}')
        (self.get_logger().error if fault else self.get_logger().warning)(f'quick stop: {reason}')
        self.status.publish_state()

    def _halted(self, reason):
        self.mode, self.reason = 'halted', reason
        self.get_logger().error(f'halted: {reason}', throttle_duration_sec=1.0)
        self.status.publish_state()

    # -- units ----------------------------------------------------------------------------------
    def _to_rad(self, counts):
        return np.array([cfg.to_rad(counts[cfg.node_id]) for cfg in self.configs])

    def _counts(self, q):
        return {cfg.node_id: cfg.to_counts(qi) for cfg, qi in zip(self.configs, q)}

    def _publish_states(self, stamp, snap):
        q, qd, eff = [], [], []
        for cfg in self.configs:
            st = snap[cfg.node_id]
            q.append(cfg.to_rad(st.position))
            qd.append(st.velocity / cfg.counts_per_rad if self.drives.has_velocity[cfg.node_id]
                      else math.nan)
            eff.append(cfg.effort(st.torque))
        if not all(self.drives.has_torque.values()):
            eff = None
        self.pub_states.publish(joint_state(Time(seconds=stamp).to_msg(), WINCH_NAMES, q, qd,
                                            eff))

    # -- inputs ---------------------------------------------------------------------------------
    def _start_command_thread(self):
        """Receive cdpc/motor_commands in a thread and executor of their own.

        Every wake of a node's executor walks all of the node's entities (the lifecycle and
        parameter services, timers, QoS event handlers): 0.1 to 0.4 ms of Python per message, at
        the command rate. The commands arrive instead through a hidden helper node
        (``_motor_bridge_commands``: no parameter services, no rosout) whose executor waits on
        this one subscription; the topic is resolved by this node, so its namespace and remaps
        apply.
        """
        self.command_topic = self.resolve_topic_name('cdpc/motor_commands')
        self._command_node = rclpy.create_node(
            '_motor_bridge_commands', namespace=self.get_namespace(), context=self.context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self._command_node.create_subscription(JointState, self.command_topic, self._on_command,
                                               CONTROL_QOS)
        self._command_executor = SingleThreadedExecutor(context=self.context)
        self._command_executor.add_node(self._command_node)
        self._command_thread = threading.Thread(target=self._spin_commands,
                                                name='cdpc-commands', daemon=True)
        self._command_thread.start()

    def _spin_commands(self):
        while True:
            try:
                self._command_executor.spin()
                return
            except (ExternalShutdownException, ShutdownException):
                return
            except Exception as err:  # noqa: B902 - a bad message must not end the thread
                self.get_logger().error(f'motor command handling failed: '
                                        f'{type(err).__name__}: {err}', throttle_duration_sec=1.0)

    def destroy_node(self):
        """Stop the command thread and its helper node, then destroy this node."""
        self._command_executor.shutdown(timeout_sec=1.0)
        self._command_thread.join(timeout=2.0)
        self._command_node.destroy_node()
        return super().destroy_node()

    def _on_command(self, msg, info):
        now = time.monotonic()
        seq = info.get('publication_sequence_number')
        lost = 0 if seq is None or self._seq is None or seq <= self._seq else seq - self._seq - 1
        self._seq = seq
        try:
            q, qd = joint_command(msg, WINCH_NAMES)
        except ValueError as err:
            self.get_logger().warning(f'ignoring motor command: {err}', throttle_duration_sec=2.0)
            return
        with self._lock:
            follower, drives = self.follower, self.drives
            if self.mode != 'run' or follower is None or drives is None:
                return
            seen = (follower.captured, follower.waiting, follower.watchdog)
            reason = follower.on_command(now, q, qd, lost, stamp_seconds(msg.header.stamp))
            if reason:
                self._halted(reason)
            elif seen != (follower.captured, follower.waiting, follower.watchdog):
                self.status.publish_state()
            targets = follower.next_targets(now)
            try:   # the RPDOs go out now; the drives apply them at the next SYNC
                with drives.bus_lock:
                    drives.send_rpdos({n: c.CW_ENABLE_OPERATION for n in drives.nodes},
                                      self._counts(targets))
            except can.CanError as err:
                drives.report_bus_error(f'CAN bus error on send: {err}')

    def _check_commanders(self):
        """Halt on a second publisher on cdpc/motor_commands (two commanders)."""
        if self.mode != 'run':
            return
        pubs = self._command_node.get_publishers_info_by_topic(self.command_topic)
        if len(pubs) > 1:
            who = ', '.join(sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs))
            with self._lock:
                if self.follower is not None:
                    self.follower.halt(f'{len(pubs)} publishers on {self.command_topic} ({who}): '
                                       'only one commander may drive the winches')
                    self._halted(self.follower.halted)

    def _on_estop(self, msg):
        if msg.data and not self.estop:
            self.estop = True
            if self.mode in ('run', 'halted'):
                self._quick_stop('emergency stop (cdpc/estop)')
        elif not msg.data:
            self.estop = False
        self.status.publish_state()

    # -- services -----------------------------------------------------------------------------
    def _srv_enable(self, req, res):
        with self._lock:
            if self.mode not in ('run', 'halted'):
                res.success = False
                res.message = (f'stopped ({self.reason}): call motor_bridge/recover'
                               if self.mode == 'quick_stop' else
                               f'not active ({self.mode}): configure and activate the bridge')
                return res
            self.follower.reset(self.follower.targets)   # a fresh stream must start here
            self.mode, self.reason = 'run', 'enabled'
        self.status.publish_state()
        res.success, res.message = True, 'following motor commands that start at the drives'
        return res

    def _srv_halt(self, req, res):
        with self._lock:
            if self.mode not in ('run', 'halted'):
                res.success, res.message = False, f'not following commands ({self.mode})'
                return res
            self.follower.halt('halt requested (motor_bridge/halt)')
            self._halted(self.follower.halted)
        res.success, res.message = True, 'stopping at the acceleration limit, then holding'
        return res

    def _srv_recover(self, req, res):
        if self.mode not in ENABLED:
            res.success, res.message = False, f'not active ({self.mode}): configure and activate'
        elif self.estop:
            res.success, res.message = False, 'emergency stop is still active'
        elif len(self.drives.alive()) < len(self.configs):
            lost = sorted(set(self.drives.nodes) - set(self.drives.alive()))
            res.success, res.message = False, f'drive(s) {lost} still send no heartbeat'
        else:
            try:
                self._enable('recovered')
                res.success, res.message = True, 'drives re-enabled at the present position'
            except (DriveError, can.CanError) as err:
                self._quick_stop(f'recovery failed: {err}', fault=True)
                res.success, res.message = False, f'recovery failed: {err}'
        return res


def main(args=None):
    """Run the motor bridge (``ros2 run cdpc_ros motor_bridge_node``); it starts unconfigured."""
    raise SystemExit(run(MotorBridgeNode, args))


if __name__ == '__main__':
    main()
