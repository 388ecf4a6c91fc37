# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""motor_bridge_node: the three CiA 402 winch drives over CAN, as a managed lifecycle node.

configure: the drives' EDS checked, the bus opened, the master's heartbeat started, every drive
found and configured by SDO (cdpc_ros.canopen_master). activate: OPERATION ENABLED at the present
position, SYNC at ``control_rate``. deactivate: quick stop, disable (the heartbeat goes on).
cleanup, shutdown and every exit of the process: the goodbye (quick stop, disable, the drives'
master supervision cleared, NMT pre-operational, the heartbeat ends), then the bus is closed.

Commands on ``cdpc/motor_commands`` are judged by the command follower
(cdpc_ros.bridge_core.follower) by the bridge's own clock and limits; the drive group quick-stops
on every fault; both are driven by cdpc_ros.bridge_core.core.DriveBridge. This node wires it to
ROS: parameters (cdpc_ros.motor_bridge.parameters), topics, services, the state topic, the SYNC
loop.
"""

import importlib
import time

import can
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from cdpc_ros.motor_bridge import parameters as bp
from cdpc_ros.motor_bridge.status import BridgeStatus
from cdpc_ros.ros.conversions import joint_command, joint_state, stamp_seconds, WINCH_NAMES
from cdpc_ros.bridge_core.core import DriveBridge, ENABLED
from cdpc_ros.canopen_master.errors import DriveError
from cdpc_ros.timing.loop import PeriodicLoop
from cdpc_ros.ros.parameters import declare_crane_parameters, descriptor
from cdpc_ros.ros.rclpy_private import guard_lifecycle
from cdpc_ros.ros.estop import subscribe_estop
from cdpc_ros.ros.rclpy_private import SideSubscription
from cdpc_ros.ros.spin import report_loop_error, run
from cdpc_ros.ros.spin import warn_if_not_realtime
from cdpc_ros.ros.spin import REALTIME_PRIORITY_DOC
from cdpc_ros.ros.qos import CONTROL_QOS

OK, FAIL = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class MotorBridgeNode(LifecycleNode):
    """Bridge between cdpc/motor_commands and the winch drives (see the module docstring).

    ``core`` is its DriveBridge: the drives, the follower, the mode and the reason.
    """

    def __init__(self, **kwargs):
        super().__init__('motor_bridge', **kwargs)
        guard_lifecycle(self)
        self.crane = declare_crane_parameters(self)
        bp.declare(self)
        self.declare_parameter('realtime_priority', 55, descriptor(
            REALTIME_PRIORITY_DOC, read_only=True, low=0, high=99, integer=True))
        self._values()   # refuse a start with parameters that make no drive chain
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.loop = None
        self._throttled = {}        # kind of a repeated log line -> when it last went out
        self._seq = None            # DDS publication sequence number of the last command
        self.pub_states = self.create_lifecycle_publisher(JointState, 'cdpc/winch_states',
                                                          CONTROL_QOS)
        self.core = DriveBridge(self._log, lambda: self.status.publish_state(),
                                self._publish_states)
        self.status = BridgeStatus(self)
        subscribe_estop(self, lambda msg: self.core.set_estop(msg.data))
        for name in ('enable', 'halt', 'recover'):
            self.create_service(Trigger, f'motor_bridge/{name}', getattr(self, f'_srv_{name}'))
        self.create_timer(0.5, self.status.publish_diagnostics)
        self.create_timer(0.2, self._check_commanders)
        self._start_command_thread()

    def _log(self, level, text, every=0.0):
        if every > 0.0:
            kind, now = (level, text[:24]), time.monotonic()
            if now - self._throttled.get(kind, -every) < every:
                return
            self._throttled[kind] = now
        logger = self.get_logger()       # one call site per severity: rclpy requires it
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    def _values(self):
        names = [n for n, *_ in bp.PARAMETERS]
        values = {n: self.get_parameter(n).value for n in names}
        return bp.validate(values, self.crane)

    def _on_set_parameters(self, params):
        changed = {p.name for p in params}
        locked = sorted(changed & set(bp.SAFETY))
        if locked and self.core.mode in ENABLED:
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

    # -- lifecycle ----------------------------------------------------------------------------
    def on_configure(self, state):
        """Check the EDS, open the bus, start the heartbeat, find and configure the drives."""
        g = self.get_parameter
        try:
            self.core.open(*self._values())
            self._start_loop()
            simulate = None
            if g('simulate_drives').value:
                if not g('can.interface').value == 'virtual':
                    raise DriveError('simulate_drives needs can.interface virtual (the simulated '
                                     'drives live in this process)')
                simulate = self._simulator()
            self.core.configure(simulate)
        except (DriveError, can.CanError, OSError, ValueError) as err:
            self.get_logger().error(f'configure failed: {err}')
            self._close()
            self.core.set_mode('unconfigured', f'configure failed: {err}')
            return FAIL
        self.core.set_mode('inactive', 'configured')
        self.get_logger().info(
            f"configured {len(self.core.configs)} drives on {g('can.interface').value}:"
            f"{g('can.channel').value}" + (' (simulated)' if self.core.sim else ''))
        return OK

    #: The module of the simulated drives (``simulate_drives``): named, never imported by the
    #: bridge's own code, as a python-can interface is chosen by name.
    SIMULATOR = 'cdpc_ros.sim.drives'

    def _simulator(self):
        """Return the factory of the simulated drives of ``simulate_drives``."""
        sim = importlib.import_module(self.SIMULATOR).SimulatedDrives
        g = self.get_parameter
        crane, channel = self.crane, g('can.channel').value
        angles, home = g('simulation.initial_angles').value, g('simulation.home').value
        return lambda configs: sim.for_crane(crane, configs, channel, angles, home)

    def on_activate(self, state):
        """OPERATION ENABLED holding the present position, then SYNC and commands."""
        try:
            self.core.enable('activated')
        except (DriveError, can.CanError) as err:
            self.get_logger().error(f'activate failed: {err}')
            self.core.disable()
            self.core.set_mode('inactive', f'activate failed: {err}')
            return FAIL
        self.get_logger().info('drives in OPERATION ENABLED, holding the present position')
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Quick stop, then disable voltage; the heartbeat goes on."""
        self.core.disable()
        self.core.set_mode('inactive', 'deactivated')
        return super().on_deactivate(state)

    def _goodbye(self):
        """Say goodbye to the drives (every exit), stop the loop, close the bus."""
        self.core.goodbye()
        self._close()

    def _close(self):
        if self.loop is not None:
            self.loop.stop()
            self.loop = None
        self.core.close()

    def on_cleanup(self, state):
        """Say goodbye to the drives, then close the bus."""
        self._goodbye()
        self.core.set_mode('unconfigured', 'cleaned up')
        return OK

    def on_shutdown(self, state):
        """Say goodbye to the drives from any state."""
        self._goodbye()
        self.core.set_mode('unconfigured', 'shut down')
        return OK

    def on_error(self, state):
        """Say goodbye to the drives; the node can be configured again."""
        self._goodbye()
        self.core.set_mode('unconfigured', 'error')
        return OK

    def close_on_exit(self):
        """SIGINT, SIGTERM: the goodbye before the process ends (cdpc_ros.ros.spin.run)."""
        self._goodbye()

    # -- the SYNC loop (its own thread, from configure to the goodbye) ----------------------------
    def _start_loop(self):
        self.loop = PeriodicLoop(self.core.drives.rate, self.core.cycle,
                                 'cdpc-sync', on_error=lambda err: report_loop_error(
                                     self, self.loop, 'SYNC cycle', err),
                                 priority=self.get_parameter('realtime_priority').value).start()
        warn_if_not_realtime(self, self.loop)

    def _publish_states(self, stamp, q, qd, effort):
        self.pub_states.publish(joint_state(Time(seconds=stamp).to_msg(), WINCH_NAMES, q, qd,
                                            effort))

    # -- inputs ---------------------------------------------------------------------------------
    def _start_command_thread(self):
        """Receive cdpc/motor_commands in a thread of their own.

        A :class:`~cdpc_ros.ros.rclpy_private.SideSubscription` (``_motor_bridge_commands``,
        hidden): this node's executor would walk every lifecycle and parameter service at each
        command. It hands _on_command the message info (the publication sequence numbers).
        """
        self._commands = SideSubscription(self, JointState, 'cdpc/motor_commands',
                                          self._on_command, CONTROL_QOS,
                                          '_motor_bridge_commands', 'cdpc-commands')
        self.command_topic = self._commands.topic
        self._command_node, self._command_thread = self._commands.node, self._commands.thread

    def destroy_node(self):
        """Stop the command thread and its helper node, then destroy this node."""
        self._commands.destroy()
        return super().destroy_node()

    def _on_command(self, msg, info):
        now = time.monotonic()
        seq = info.get('publication_sequence_number')
        lost = 0 if seq is None or self._seq is None or seq <= self._seq else seq - self._seq - 1
        self._seq = seq
        try:
            q, qd = joint_command(msg, WINCH_NAMES)
        except ValueError as err:
            self._log('warning', f'ignoring motor command: {err}', 2.0)
            return
        self.core.on_command(now, q, qd, lost, stamp_seconds(msg.header.stamp))

    def _check_commanders(self):
        """Halt on a second publisher on cdpc/motor_commands (two commanders)."""
        if self.core.mode != 'run':
            return
        pubs = self._command_node.get_publishers_info_by_topic(self.command_topic)
        if len(pubs) > 1:
            who = ', '.join(sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs))
            self.core.halt(f'{len(pubs)} publishers on {self.command_topic} ({who}): only one '
                           'commander may drive the winches')

    # -- services -----------------------------------------------------------------------------
    def _srv_enable(self, req, res):
        res.success, res.message = self.core.resume()
        return res

    def _srv_halt(self, req, res):
        if self.core.halt('halt requested (motor_bridge/halt)'):
            res.success, res.message = True, 'stopping at the acceleration limit, then holding'
        else:
            res.success = False
            res.message = f'not following commands ({self.core.mode})'
        return res

    def _srv_recover(self, req, res):
        res.success, res.message = self.core.recover()
        return res


def main(args=None):
    """Run the motor bridge (``ros2 run cdpc_ros motor_bridge_node``); it starts unconfigured."""
    raise SystemExit(run(MotorBridgeNode, args))


if __name__ == '__main__':
    main()
