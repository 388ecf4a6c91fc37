# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""motor_bridge_node: the three CiA 402 winch drives over CAN, as a managed lifecycle node.

The drives are driven by a process of its own, the CAN process
(cdpc_ros.bridge_core.can_process: SYNC, PDOs, heartbeats, EMCY and the command follower, no
ROS), which this node starts at configure and ends at cleanup; this node is its lifecycle face
(parameters, topics, services, state, diagnostics) and talks to it through a pipe
(cdpc_ros.bridge_core.can_link). configure: the drives' EDS checked, the bus opened, the master's
heartbeat started, every drive found and configured by SDO. activate: OPERATION ENABLED at the
present position, SYNC at ``control_rate``. deactivate: quick stop, disable (the heartbeat goes
on). cleanup, shutdown and every exit of the process: the goodbye (quick stop, disable, the
drives' master supervision cleared, NMT pre-operational, the heartbeat ends), then the CAN
process ends. Either side gone, the other stops the drives: the CAN process quick-stops when
this node is gone or silent for ``node_timeout``; a CAN process that ended or hangs is reported
(its drives stop by their heartbeat consumers) and the bridge needs cleanup and configure.
"""

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from cdpc_ros.bridge_core.can_link import CanLink, IDLE, MODULE
from cdpc_ros.canopen_master.errors import DriveError
from cdpc_ros.motor_bridge import parameters as bp
from cdpc_ros.motor_bridge.status import BridgeStatus
from cdpc_ros.motor_bridge.trajectories import TrajectoryServer
from cdpc_ros.ros.conversions import joint_command, joint_state, stamp_seconds, WINCH_NAMES
from cdpc_ros.ros.estop import subscribe_estop
from cdpc_ros.ros.parameters import declare_crane_parameters
from cdpc_ros.ros.qos import CONTROL_QOS
from cdpc_ros.ros.rclpy_private import guard_lifecycle, SideSubscription
from cdpc_ros.ros.spin import run
from cdpc_ros.timing.loop import raise_process

OK, FAIL = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class MotorBridgeNode(LifecycleNode):
    """Bridge between cdpc/motor_commands and the winch drives (see the module docstring).

    ``can`` is its CanLink (None before configure); ``state`` what the CAN process last told.
    """

    #: The CAN process of ``simulate_drives``: the same, with simulated drives booted in it.
    SIMULATED = 'cdpc_ros.sim.can_process'

    def __init__(self, **kwargs):
        super().__init__('motor_bridge', **kwargs)
        guard_lifecycle(self)
        self.crane = declare_crane_parameters(self)
        bp.declare(self)
        self.configs = self._values()[0]   # refuse a start with parameters that make no drives
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.can = None
        self._dead = ''             # why the last CAN process died ('' if it did not)
        self.estop = False
        self._seq = None            # DDS publication sequence number of the last command
        self.pub_states = self.create_lifecycle_publisher(JointState, 'cdpc/winch_states',
                                                          CONTROL_QOS)
        self.status = BridgeStatus(self)
        subscribe_estop(self, self._on_estop)
        for name in ('enable', 'halt', 'recover'):
            self.create_service(Trigger, f'motor_bridge/{name}', getattr(self, f'_srv_{name}'))
        self.trajectories = TrajectoryServer(self)
        self.create_timer(0.5, self.status.publish_diagnostics)
        self.create_timer(0.2, self._check_commanders)
        self._start_command_thread()

    @property
    def state(self):
        """What the CAN process last told of the drives (mode, reason, the follower's flags)."""
        if self.can is not None:
            return self.can.state
        return dict(IDLE, reason=self._dead) if self._dead else IDLE

    @property
    def mode(self):
        """The drives' mode: unconfigured, inactive, busy, run, halted or quick_stop."""
        return self.state['mode']

    def _log(self, level, text):
        logger = self.get_logger()       # one call site per severity: rclpy requires it
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    def _values(self):
        """(drive configs, master config, follower limits) of the parameters in force."""
        names = [n for n, *_ in bp.PARAMETERS]
        values = {n: self.get_parameter(n).value for n in names}
        return bp.validate(values, self.crane)

    def _on_set_parameters(self, params):
        changed = {p.name for p in params}
        locked = sorted(changed & set(bp.AT_CONFIGURE))
        if locked and self.can is not None:
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(locked)}: taken when the bridge configures, and it is configured '
                '(deactivate and clean it up first, set, then configure again)'))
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
        """Start the CAN process: it checks the EDS, opens the bus and configures the drives."""
        g = self.get_parameter
        try:
            self.configs, master, limits = self._values()
            simulation = None
            if g('simulate_drives').value:
                if not g('can.interface').value == 'virtual':
                    raise DriveError('simulate_drives needs can.interface virtual (the simulated '
                                     'drives live in the CAN process)')
                simulation = {'crane': self.crane, 'channel': g('can.channel').value,
                              'initial_angles': g('simulation.initial_angles').value,
                              'home': g('simulation.home').value}
            self._start_can(self.SIMULATED if simulation else MODULE)
            warnings = self.can.request('configure', {
                'configs': self.configs, 'master': master, 'limits': limits,
                'priority': g('realtime_priority').value, 'simulation': simulation},
                timeout=30.0 + 4.0 * master.boot_timeout)
            self.can.send('estop', self.estop)      # before any enable: a stop sent earlier
        except (DriveError, RuntimeError, OSError, ValueError) as err:
            self.get_logger().error(f'configure failed: {err}')
            self._stop_can()
            self._dead = f'configure failed: {err}'
            self.status.publish_state()
            return FAIL
        for text in warnings:
            self.get_logger().warning(text)
        self.get_logger().info(
            f"configured {len(self.configs)} drives on {g('can.interface').value}:"
            f"{g('can.channel').value}" + (' (simulated)' if simulation else ''))
        return OK

    def _start_can(self, module):
        self._stop_can()
        self._dead = ''
        priority = self.get_parameter('realtime_priority').value
        # the threads that talk to the CAN process (and every later one) just below it: a
        # node starved for node_timeout would see its drives stopped
        raise_process(priority - 2)
        self.can = CanLink(lambda state: self.status.publish_state(), self._publish_states,
                           self._log, self._on_can_dead, module, self.trajectories.on_event,
                           node_timeout=self.get_parameter('node_timeout').value,
                           priority=priority)
        if self.can.dead:
            raise RuntimeError(self.can.dead)

    def _on_can_dead(self, reason):
        self.get_logger().error(reason)
        self.trajectories.end_all(reason)
        self.status.publish_state()

    def _stop_can(self):
        if self.can is not None:
            can, self.can = self.can, None
            self._dead = can.dead
            can.close()

    def on_activate(self, state):
        """OPERATION ENABLED holding the present position, then SYNC and commands."""
        try:
            self.can.request('enable', 'activated', timeout=15.0)
        except RuntimeError as err:
            self.get_logger().error(f'activate failed: {err}')
            return FAIL
        self.get_logger().info('drives in OPERATION ENABLED, holding the present position')
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Quick stop, then disable voltage; the heartbeat goes on."""
        try:
            self.can.request('disable', timeout=10.0)
        except RuntimeError as err:
            self.get_logger().error(f'deactivate: {err}')
        return super().on_deactivate(state)

    def _goodbye(self):
        """Say goodbye to the drives (every exit), then end the CAN process."""
        if self.can is None:
            return
        try:
            self.can.request('goodbye', timeout=10.0)
        except RuntimeError as err:
            self.get_logger().error(f'goodbye: {err}')
        self._stop_can()
        self._dead = ''
        self.status.publish_state()

    def on_cleanup(self, state):
        """Say goodbye to the drives, then end the CAN process."""
        self._goodbye()
        return OK

    def on_shutdown(self, state):
        """Say goodbye to the drives from any state."""
        self._goodbye()
        return OK

    def on_error(self, state):
        """Say goodbye to the drives; the node can be configured again."""
        self._goodbye()
        return OK

    def close_on_exit(self):
        """SIGINT, SIGTERM: the goodbye before the process ends (cdpc_ros.ros.spin.run)."""
        self._goodbye()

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

    def _on_estop(self, msg):
        self.estop = bool(msg.data)
        if self.can is not None:
            self.can.send('estop', self.estop)

    def _on_command(self, msg, info):
        now = time.monotonic()
        seq = info.get('publication_sequence_number')
        lost = 0 if seq is None or self._seq is None or seq <= self._seq else seq - self._seq - 1
        self._seq = seq
        try:
            q, qd = joint_command(msg, WINCH_NAMES)
        except ValueError as err:
            self.get_logger().warning(f'ignoring motor command: {err}',
                                      throttle_duration_sec=2.0)
            return
        if self.can is not None and self.mode == 'run':
            self.can.send('command', now, q, qd, lost, stamp_seconds(msg.header.stamp))

    def _check_commanders(self):
        """Halt on a second publisher on cdpc/motor_commands (two commanders)."""
        if self.mode != 'run':
            return
        pubs = self._command_node.get_publishers_info_by_topic(self.command_topic)
        who = ', '.join(sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs))
        if self.state.get('playing') and pubs:
            self._request('stop_trajectory', f'{len(pubs)} publisher(s) on {self.command_topic} '
                          f'({who}) while a trajectory plays: one commander at a time')
        elif len(pubs) > 1:
            self._request('halt', f'{len(pubs)} publishers on {self.command_topic} ({who}): '
                          'only one commander may drive the winches')

    # -- services -----------------------------------------------------------------------------
    def _request(self, name, *args):
        """(success, message) of a request to the CAN process."""
        if self.can is None:
            return False, f'not configured ({self.state["reason"]}): configure and activate'
        try:
            return self.can.request(name, *args, timeout=10.0)
        except RuntimeError as err:
            return False, str(err)

    def _srv_enable(self, req, res):
        res.success, res.message = self._request('resume')
        return res

    def _srv_halt(self, req, res):
        halted = self._request('halt', 'halt requested (motor_bridge/halt)')
        if halted is True:
            res.success, res.message = True, 'stopping at the acceleration limit, then holding'
        else:
            res.success = False
            res.message = halted[1] if isinstance(halted, tuple) else \
                f'not following commands ({self.mode})'
        return res

    def _srv_recover(self, req, res):
        res.success, res.message = self._request('recover')
        return res


def main(args=None):
    """Run the motor bridge (``ros2 run cdpc_ros motor_bridge_node``); it starts unconfigured."""
    raise SystemExit(run(MotorBridgeNode, args))


if __name__ == '__main__':
    main()
