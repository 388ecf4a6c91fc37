# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""motor_bridge_node: the three CiA 402 winch drives over CAN, as a managed lifecycle node.

configure: open the bus (``can.interface``, ``can.channel``, ``can.bitrate``), start the simulated
drives when ``simulate_drives`` (virtual bus only), wait for boot-up or heartbeat, configure every
drive by SDO. activate: NMT start, SYNC at ``control_rate``, CiA 402 to OPERATION ENABLED at the
present position. deactivate: quick stop, then disable. cleanup / shutdown: close the bus.

Topics: subscribes ``cdpc/motor_commands`` (through a hidden helper node with its own thread, see
_start_command_thread) and ``cdpc/estop``; publishes ``cdpc/winch_states``
(stamped with the SYNC whose TPDOs they carry) and ``/diagnostics``. Services (std_srvs/Trigger):
``motor_bridge/enable``, ``motor_bridge/halt``, ``motor_bridge/recover``.

Safety: the command watchdog holds position after ``command_timeout``; a command above the winch
velocity, or faster than ``jump_tolerance`` x that velocity from the one before (their stamps), is
not sent and the bridge halts; the drive targets move at most one cycle at the winch velocity per
SYNC, and the bridge halts when they trail the commands by more than ``max_lag`` (see
_follow_command); heartbeat loss, EMCY, FAULT, CAN error frames and bus errors quick-stop all
drives and latch until ``recover``.
"""

import math
import threading
import time

import can
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, ShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from .conversions import joint_positions, joint_state, WINCH_NAMES
from .drives import backend, cia402 as c
from .drives.errors import DriveError
from .drives.master import DriveConfig, WinchDrives
from .drives.simulated import SimulatedDrives
from .loop import PeriodicLoop
from .model.kinematics import inverse_kinematics
from .node_common import declare_crane_parameters, descriptor, Diagnostics, report_loop_error
from .node_common import REALTIME_PRIORITY_DOC, run, warn_if_not_realtime
from .qos import CONTROL_QOS, ESTOP_QOS

OK, FAIL = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class MotorBridgeNode(LifecycleNode):
    """Bridge between cdpc/motor_commands and the winch drives (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('motor_bridge', **kwargs)
        self.crane = declare_crane_parameters(self)
        dp = self.declare_parameter
        dp('can.interface', 'socketcan', descriptor(
            'python-can interface: socketcan (hardware), virtual (simulation), udp_multicast'))
        dp('can.channel', 'can0', descriptor('CAN channel'))
        dp('can.bitrate', 1000000, descriptor('CAN bitrate (bit/s)', low=10000, high=1000000,
                                              integer=True))
        dp('simulate_drives', False, descriptor(
            'run simulated CiA 402 drives on the virtual bus inside this process'))
        dp('control_rate', 200.0, descriptor('SYNC and command rate (Hz)', low=1.0, high=1000.0))
        dp('heartbeat_period', 0.05, descriptor('drive heartbeat producer time (s)', low=0.01,
                                                high=10.0))
        dp('heartbeat_timeout', 0.15, descriptor(
            'heartbeat consumer time: a drive silent this long is lost (s)', low=0.01, high=30.0))
        dp('boot_timeout', 2.0, descriptor('wait for boot-up or heartbeat (s)', low=0.1,
                                           high=60.0))
        dp('command_timeout', 0.1, descriptor('command watchdog (s)', low=0.005, high=10.0))
        dp('realtime_priority', 50, descriptor(
            REALTIME_PRIORITY_DOC, read_only=True, low=0, high=99, integer=True))
        dp('jump_tolerance', 1.5, descriptor(
            'largest command rate between two commands, by their stamps (at least one cycle '
            'apart), as a multiple of winches.max_velocity; a faster command halts',
            low=1.0, high=100.0))
        dp('max_lag', 0.25, descriptor(
            'farthest the drive targets may trail the commands, in seconds of motion at '
            'winches.max_velocity; further halts', low=0.0, high=10.0))
        dp('drives.node_ids', [1, 2, 3], descriptor('CANopen node ids of winch 1, 2, 3'))
        dp('drives.counts_per_revolution', [4096, 4096, 4096], descriptor(
            'encoder counts per motor revolution'))
        dp('drives.gear_ratio', [10.0, 10.0, 10.0], descriptor('motor revolutions per winch '
                                                               'revolution'))
        dp('drives.sign', [1, 1, 1], descriptor('+1 or -1: direction of a positive winch angle'))
        dp('drives.offset', [0, 0, 0], descriptor('drive counts at zero winch angle'))
        dp('drives.rated_torque', [1.0, 1.0, 1.0], descriptor('motor rated torque (N m)'))
        dp('simulation.initial_angles', [0.0], descriptor(
            'winch angles of the simulated drives at power-on (rad); [0.0]: the pose of '
            'simulation.home'))
        dp('simulation.home', [0.0, 1.4, 2.4], descriptor(
            'payload x, y and platform height of the simulated crane at power-on (m)'))
        self.drives = None
        self.sim = None
        self.configs = []
        self.loop = None
        self.pub_states = self.create_lifecycle_publisher(JointState, 'cdpc/winch_states',
                                                          CONTROL_QOS)
        self.diagnostics = Diagnostics(self, 'cdpc_winch_drives')
        self.create_subscription(Bool, 'cdpc/estop', self._on_estop, ESTOP_QOS)
        self.create_service(Trigger, 'motor_bridge/enable', self._srv_enable)
        self.create_service(Trigger, 'motor_bridge/halt', self._srv_halt)
        self.create_service(Trigger, 'motor_bridge/recover', self._srv_recover)
        self.create_timer(0.5, self._publish_diagnostics)
        self._lock = threading.Lock()          # the latest command
        self._cycle_lock = threading.RLock()   # one cycle (or quick stop) on the bus at a time
        self._reset_runtime()
        self._start_command_thread()           # last: its callback uses all of the above

    def _reset_runtime(self):
        self.mode = 'inactive'          # inactive, run, halted, quick_stop
        self.reason = 'not active'
        self.estop = False
        self.command = None             # (time.monotonic(), q rad, qd rad/s, header stamp s)
        self.followed = None            # (q rad, header stamp s) of the last command followed
        self.targets = {}               # counts last sent per node id
        self.synced = {}                # counts the drives took at the last SYNC
        self.lag = 0.0                  # rad the targets trail the last command (largest winch)
        self.max_lag_seen = 0.0
        self.catch_up_cycles = 0        # SYNC cycles whose target step was limited
        self._rpdos_sent = False        # a command's RPDOs went out since the last SYNC
        self.watchdog = False
        self.captured = False           # following a command stream that began at the hold
        self.waiting = False            # commands arrive but do not start at the hold
        self.cycles = 0
        self.emcy_since = time.monotonic()

    # -- lifecycle ----------------------------------------------------------------------------
    def _drive_configs(self):
        g = lambda name: list(self.get_parameter(name).value)  # noqa: E731
        ids = g('drives.node_ids')
        keys = ('counts_per_revolution', 'gear_ratio', 'sign', 'offset', 'rated_torque')
        lists = {k: g(f'drives.{k}') for k in keys}
        if len(ids) != 3:
            raise DriveError(f'drives.node_ids must name 3 drives, got {ids}')
        for k, v in lists.items():
            if len(v) != 3:
                raise DriveError(f'drives.{k} must have 3 values, got {v}')
        return [DriveConfig(int(ids[i]), int(lists['counts_per_revolution'][i]),
                            float(lists['gear_ratio'][i]), int(lists['sign'][i]),
                            int(lists['offset'][i]), float(lists['rated_torque'][i]))
                for i in range(3)]

    def _initial_angles(self):
        q = list(self.get_parameter('simulation.initial_angles').value)
        if len(q) == 3:
            return np.array(q, dtype=float)
        ex, ey, py = self.get_parameter('simulation.home').value
        return inverse_kinematics(self.crane, (ex, ey), 0.0, py).motor_angles

    def on_configure(self, state):
        """Open the bus, find and configure the drives; FAILURE with the reason otherwise."""
        g = self.get_parameter
        try:
            self.configs = self._drive_configs()
            rate = float(g('control_rate').value)
            self.drives = WinchDrives(
                self.configs, g('can.interface').value, g('can.channel').value,
                int(g('can.bitrate').value), rate, g('heartbeat_period').value,
                g('heartbeat_timeout').value, g('boot_timeout').value)
            self.drives.open()
            if g('simulate_drives').value:
                if not backend(g('can.interface').value).can_simulate:
                    raise DriveError('simulate_drives needs can.interface virtual (the simulated '
                                     'drives live in this process)')
                q0 = self._initial_angles()
                vmax = self.crane.winch_max_velocity * 1.05
                amax = self.crane.winch_max_acceleration
                self.sim = SimulatedDrives(
                    g('can.channel').value, [cfg.node_id for cfg in self.configs],
                    [cfg.to_counts(q) for cfg, q in zip(self.configs, q0)],
                    max_velocity=abs(self.configs[0].counts_per_rad) * vmax,
                    max_acceleration=abs(self.configs[0].counts_per_rad) * amax)
                self.sim.boot()
            self.drives.wait_for_drives()
            self.drives.configure()
        except (DriveError, can.CanError, OSError, ValueError) as err:
            self.get_logger().error(f'configure failed: {err}')
            self.reason = f'configure failed: {err}'
            self._close()
            return FAIL
        self.reason = 'configured'
        self.get_logger().info(
            f"configured {len(self.configs)} drives on {g('can.interface').value}:"
            f"{g('can.channel').value}" + (' (simulated)' if self.sim else ''))
        return OK

    def _run_cycles(self, controlword, until=None, timeout=1.0, targets=None):
        """Send cycles synchronously (outside the timer) until predicate(snapshot) or timeout."""
        period = 1.0 / self.drives.rate
        deadline = time.monotonic() + timeout
        while True:
            snap = self.drives.snapshot()
            if until is not None and until(snap):
                return True
            if time.monotonic() > deadline:
                return until is None
            tg = targets or {nid: st.position for nid, st in snap.items()}
            self.drives.send_cycle({nid: controlword for nid in tg}, tg)
            time.sleep(period)

    def _enable_sequence(self):
        """Fault reset, disable, shutdown, switch on, enable operation at the present position."""
        def all_in(*states):
            return lambda snap: all(st.cia402_state in states for st in snap.values())

        hold = {nid: st.position for nid, st in self.drives.snapshot().items()}
        reset = all_in(c.SWITCH_ON_DISABLED, c.READY, c.SWITCHED_ON, c.OPERATION_ENABLED)
        self._run_cycles(c.CW_FAULT_RESET, reset, 0.5, hold)
        self._run_cycles(c.CW_DISABLE_VOLTAGE, all_in(c.SWITCH_ON_DISABLED), 0.5, hold)
        steps = ((c.CW_SHUTDOWN, c.READY), (c.CW_SWITCH_ON, c.SWITCHED_ON),
                 (c.CW_ENABLE_OPERATION, c.OPERATION_ENABLED))
        for cw, want in steps:
            hold = {nid: st.position for nid, st in self.drives.snapshot().items()}
            if not self._run_cycles(cw, all_in(want), 1.0, hold):
                snap = self.drives.snapshot()
                bad = {nid: st.cia402_state for nid, st in snap.items() if st.cia402_state != want}
                raise DriveError(f'drives did not reach {want}: {bad}')
        self.targets = {nid: st.position for nid, st in self.drives.snapshot().items()}
        self.synced, self.lag = self.targets, 0.0

    def on_activate(self, state):
        """NMT start, CiA 402 to OPERATION ENABLED holding the present position, start SYNC."""
        try:
            self.drives.start()
            self._run_cycles(c.CW_DISABLE_VOLTAGE, timeout=0.05)   # first TPDOs
            self._enable_sequence()
        except (DriveError, can.CanError) as err:
            self.get_logger().error(f'activate failed: {err}')
            self.reason = f'activate failed: {err}'
            return FAIL
        self.drives.clear_faults()
        self.command = None
        self.captured = self.waiting = False
        self.mode, self.reason = 'run', 'operation enabled'
        self.emcy_since = time.monotonic()
        self._start_loop()
        self.get_logger().info('drives in OPERATION ENABLED, holding the present position')
        return super().on_activate(state)

    def on_deactivate(self, state):
        """Quick stop, then disable voltage."""
        self._stop_timer()
        try:
            self._run_cycles(c.CW_QUICK_STOP, lambda s: all(
                st.cia402_state != c.OPERATION_ENABLED and abs(st.velocity) == 0
                for st in s.values()), 1.0, self.targets or None)
            self._run_cycles(c.CW_DISABLE_VOLTAGE, timeout=0.05, targets=self.targets or None)
        except can.CanError as err:
            self.get_logger().error(f'deactivate: bus error {err}')
        self.mode, self.reason = 'inactive', 'deactivated'
        return super().on_deactivate(state)

    def _start_loop(self):
        """Run the SYNC cycle in its own thread (cdpc_ros.loop), beside the executor."""
        self.loop = PeriodicLoop(self.drives.rate, self._locked_cycle, 'cdpc-sync',
                                 on_error=self._loop_error,
                                 priority=self.get_parameter('realtime_priority').value).start()
        warn_if_not_realtime(self, self.loop)

    def _locked_cycle(self):
        with self._cycle_lock:
            self._cycle()

    def _loop_error(self, err):
        report_loop_error(self, self.loop, 'SYNC cycle', err)

    def _stop_timer(self):
        if self.loop is not None:
            self.loop.stop()
            self.loop = None

    def _close(self):
        self._stop_timer()
        if self.drives is not None:
            self.drives.close()
            self.drives = None
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def on_cleanup(self, state):
        """Stop SYNC and close the bus."""
        self._close()
        self._reset_runtime()
        return OK

    def on_shutdown(self, state):
        """Close the bus from any state."""
        if self.loop is not None and self.drives is not None:
            try:
                self._run_cycles(c.CW_QUICK_STOP, timeout=0.05, targets=self.targets or None)
            except can.CanError:
                pass
        self._close()
        return OK

    def close_on_exit(self):
        """Quick-stop the drives and close the bus when the process ends (Ctrl-C, SIGTERM)."""
        self.on_shutdown(None)

    def on_error(self, state):
        """Close the bus; the node can be configured again."""
        self._close()
        return OK

    # -- inputs -------------------------------------------------------------------------------
    def _start_command_thread(self):
        """Receive cdpc/motor_commands in a thread and executor of their own.

        Every wake of a node's executor walks all of the node's entities (the lifecycle and
        parameter services, timers, QoS event handlers): 0.1 to 0.4 ms of Python per message, at
        the command rate. The commands arrive instead through a hidden helper node
        (``_motor_bridge_commands``: no parameter services, no rosout) whose executor waits on
        this one subscription; the topic is resolved by this node, so its namespace and remaps
        apply.
        """
        topic = self.resolve_topic_name('cdpc/motor_commands')
        self._command_node = rclpy.create_node(
            '_motor_bridge_commands', namespace=self.get_namespace(), context=self.context,
            use_global_arguments=False, start_parameter_services=False, enable_rosout=False)
        self._command_node.create_subscription(JointState, topic, self._on_command, CONTROL_QOS)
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
                                        f'{type(err).__name__}: {err}')

    def destroy_node(self):
        """Stop the command thread and its helper node, then destroy this node."""
        self._command_executor.shutdown(timeout_sec=1.0)
        self._command_thread.join(timeout=2.0)
        self._command_node.destroy_node()
        return super().destroy_node()

    def _on_command(self, msg):
        try:
            q = joint_positions(msg, WINCH_NAMES)
        except ValueError as err:
            self.get_logger().warn(f'ignoring motor command: {err}', throttle_duration_sec=2.0)
            return
        qd = np.zeros(3)
        if len(msg.velocity) == len(msg.name):
            index = {n: i for i, n in enumerate(msg.name)}
            qd = np.array([msg.velocity[index[n]] for n in WINCH_NAMES])
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        with self._lock:
            self.command = (time.monotonic(), q, qd, stamp)
        if self.mode == 'run' and self.drives is not None:
            with self._cycle_lock:
                self._send_command_now()

    def _send_command_now(self):
        """Follow a new command at once: its RPDOs go out now and apply at the next SYNC.

        The same checks and limits as in the cycle (faults, capture, overspeed, jump, one
        cycle's step, max_lag); the cycle then sends only SYNC, or re-follows the last command
        (a catch-up goes on, the watchdog holds) when no command came.
        """
        drives = self.drives
        if drives is None or self.mode != 'run' or self._check_faults(drives):
            return
        before = self.targets
        self._follow_command()
        if self.mode == 'run' and self.targets is not before:
            try:
                drives.send_rpdos({nid: c.CW_ENABLE_OPERATION for nid in self.targets},
                                  self.targets)
                self._rpdos_sent = True
            except can.CanError as err:
                with drives._lock:
                    drives.bus_error = f'CAN bus error on send: {err}'

    def _on_estop(self, msg):
        if msg.data and not self.estop:
            self.estop = True
            if self.mode in ('run', 'halted'):
                self._quick_stop('emergency stop (cdpc/estop)')
        elif not msg.data:
            self.estop = False

    def _quick_stop(self, reason, fault=False):
        self.mode = 'quick_stop'
        self.reason = reason
        self.lag = 0.0
        (self.get_logger().error if fault else self.get_logger().warn)(f'quick stop: {reason}')
        if self.drives is not None:
            # send the quick stop now, not at the next tick
            with self._cycle_lock:
                snap = self.drives.snapshot()
                try:
                    self.drives.send_cycle({nid: c.CW_QUICK_STOP for nid in snap},
                                           {nid: self.targets.get(nid, st.position)
                                            for nid, st in snap.items()})
                except can.CanError as err:
                    self.get_logger().error(f'quick stop not sent: {err}')

    def _halt(self, reason):
        self.mode, self.reason = 'halted', reason
        self.get_logger().error(f'halted: {reason}')
        self.targets = {nid: st.position for nid, st in self.drives.snapshot().items()}
        self.lag = 0.0

    # -- the cycle ----------------------------------------------------------------------------
    def _cycle(self):
        drives = self.drives
        if drives is None:
            return
        stamp = drives.sync_stamp
        snap = drives.snapshot()
        if stamp is not None:
            self._publish_states(stamp, snap)
        if self._check_faults(drives):
            return
        self.cycles += 1
        sent, self._rpdos_sent = self._rpdos_sent, False
        if self.mode == 'quick_stop':
            cw = c.CW_QUICK_STOP
        elif self.mode == 'halted':
            cw = c.CW_ENABLE_OPERATION | c.CW_HALT_BIT
        else:
            cw = c.CW_ENABLE_OPERATION
            if not sent:            # no command since the last SYNC: watchdog, hold
                self._follow_command()
        try:
            if self.mode != 'run' or not sent:
                drives.send_rpdos({nid: cw for nid in self.targets}, self.targets)
            drives.send_sync()
        except can.CanError as err:
            with drives._lock:
                drives.bus_error = f'CAN bus error on send: {err}'
            return
        self.synced = self.targets     # what the drives now track: the next step starts here
        if self.lag > 0.0 and self.mode == 'run':
            self.catch_up_cycles += 1

    def _check_faults(self, drives):
        """Quick-stop on a new fault (heartbeat, EMCY, FAULT, bus error); True if it did."""
        new = drives.check(self.emcy_since)
        if new and self.mode != 'quick_stop':
            causes = '; '.join(f'drive {nid}: {cause}' for nid, cause in sorted(new.items()))
            self._quick_stop(causes, fault=True)
            return True
        return False

    def _follow_command(self):
        """Move the drive targets toward the latest command (one SYNC's step; see below).

        Two checks and one limit, all in winch radians:

        - a command must not move faster than ``jump_tolerance`` x winches.max_velocity from the
          last one, over the commander's own time between them (its stamps, at least one
          cycle): a commander that publishes late, or whose commands were lost or delayed, moves
          further per message, not faster. A faster command is a jump and halts.
        - the targets move from where the drives were at the last SYNC toward the command by at
          most one cycle at winches.max_velocity, the three winches scaled together (along the
          joint-space chord). Commands that arrive in a burst, or after a gap in the stream (a
          stalled process, dropped messages), are caught up at the winch limit instead of
          reaching the drives as one step.
        - the targets may trail the command by at most ``max_lag`` s at winches.max_velocity;
          further halts. This bounds every catch-up, also after the watchdog held the drives
          while the commander went on, and a commander faster than the winches.
        """
        with self._lock:
            command = self.command
        timeout = self.get_parameter('command_timeout').value
        if command is None or time.monotonic() - command[0] > timeout:
            if not self.watchdog and command is not None:
                self.get_logger().warn(f'no motor command for {timeout * 1e3:.0f} ms: holding')
            self.watchdog = command is not None
            self.lag = 0.0
            return   # hold the last targets
        self.watchdog = False
        _, q, qd, stamp = command
        vmax = self.crane.winch_max_velocity
        cycle = 1.0 / self.drives.rate
        tolerance = self.get_parameter('jump_tolerance').value
        held = np.array([cfg.to_rad(self.synced[cfg.node_id]) for cfg in self.configs])
        if not self.captured:
            # after activate, enable or recover the bridge follows only a command stream that
            # starts at the held position; a far command is ignored (never approached)
            far = [cfg.node_id for cfg, qi, hi in zip(self.configs, q, held)
                   if abs(qi - hi) > tolerance * vmax * cycle]
            if far:
                if not self.waiting:
                    self.get_logger().warn(f'ignoring motor commands that do not start at the '
                                           f'present position (winch {far}); holding')
                self.waiting = True
                return
            self.captured, self.waiting = True, False
            self.followed = None
        for cfg, qdi in zip(self.configs, qd):
            if abs(qdi) > vmax * 1.001:
                self._halt(f'winch {cfg.node_id}: commanded velocity {qdi:.2f} rad/s exceeds '
                           f'winches.max_velocity {vmax} rad/s')
                return
        if self.followed is not None:
            last_q, last_stamp = self.followed
            span = max(cycle, stamp - last_stamp)
            reach = tolerance * vmax * span
            for cfg, qi, li in zip(self.configs, q, last_q):
                if abs(qi - li) > reach:
                    self._halt(f'winch {cfg.node_id}: command jumps {qi - li:+.4f} rad in '
                               f'{span * 1e3:.1f} ms of the commander\'s time, more than '
                               f'jump_tolerance x winches.max_velocity allows ({reach:.4f} rad)')
                    return
        delta = q - held
        farthest = float(np.max(np.abs(delta)))
        step = vmax * cycle
        scale = 1.0 if farthest <= step else step / farthest
        lag = max(0.0, farthest - step)
        limit = self.get_parameter('max_lag').value * vmax
        if lag > limit:
            self._halt(f'the drive targets trail the commands by {lag:.3f} rad, more than '
                       f'max_lag x winches.max_velocity ({limit:.3f} rad): a gap in the command '
                       f'stream, or a commander faster than the winches')
            return
        if lag > 3 * step and self.lag <= 3 * step:   # more than two commands' jitter
            self.get_logger().warn(f'the drive targets trail the commands by {lag:.3f} rad (a '
                                   f'gap in the command stream): catching up at '
                                   f'winches.max_velocity', throttle_duration_sec=2.0)
        self.lag = lag
        self.max_lag_seen = max(self.max_lag_seen, lag)
        self.targets = {cfg.node_id: cfg.to_counts(hi + scale * di)
                        for cfg, hi, di in zip(self.configs, held, delta)}
        self.followed = (q, stamp)

    def _publish_states(self, stamp, snap):
        q, qd, eff = [], [], []
        for cfg in self.configs:
            st = snap[cfg.node_id]
            q.append(cfg.to_rad(st.position))
            qd.append(st.velocity / cfg.counts_per_rad)
            eff.append(cfg.effort(st.torque))
        self.pub_states.publish(joint_state(Time(seconds=stamp).to_msg(), WINCH_NAMES, q, qd,
                                            eff))

    # -- services -----------------------------------------------------------------------------
    def _srv_enable(self, req, res):
        if self.drives is None or self.loop is None:
            res.success, res.message = False, 'not active: configure and activate the bridge'
        elif self.mode == 'quick_stop':
            res.success, res.message = False, f'stopped ({self.reason}): call motor_bridge/recover'
        else:
            with self._lock:
                self.command = None   # a fresh command must start from the held position
            self.captured = self.waiting = False
            self.mode, self.reason = 'run', 'enabled'
            res.success, res.message = True, 'following motor commands'
        return res

    def _srv_halt(self, req, res):
        if self.drives is None or self.loop is None:
            res.success, res.message = False, 'not active'
        else:
            self._halt('halt requested (motor_bridge/halt)')
            res.success, res.message = True, 'holding the present position'
        return res

    def _srv_recover(self, req, res):
        if self.drives is None or self.loop is None:
            res.success, res.message = False, 'not active: configure and activate the bridge'
            return res
        if self.estop:
            res.success, res.message = False, 'emergency stop is still active'
            return res
        lost = [nid for nid in self.drives.nodes
                if self.drives.heartbeat_age(nid) > self.drives.heartbeat_timeout]
        if lost:
            res.success, res.message = False, f'drive(s) {lost} still send no heartbeat'
            return res
        self._stop_timer()
        try:
            self.drives.clear_faults()
            self._enable_sequence()
            new = self.drives.check(time.monotonic())
            if new:
                raise DriveError(f'faults persist: {new}')
        except (DriveError, can.CanError) as err:
            res.success, res.message = False, f'recovery failed: {err}'
            self._start_loop()
            return res
        self.emcy_since = time.monotonic()
        with self._lock:
            self.command = None
        self.captured = self.waiting = False
        self.mode, self.reason = 'run', 'recovered'
        self._start_loop()
        res.success, res.message = True, 'drives re-enabled at the present position'
        return res

    # -- diagnostics --------------------------------------------------------------------------
    def _publish_diagnostics(self):
        statuses = []
        level = {'run': 'WARN' if self.watchdog or self.waiting else 'OK', 'halted': 'WARN',
                 'quick_stop': 'ERROR', 'inactive': 'STALE'}[self.mode]
        statuses.append(('bridge', level, f'{self.mode}: {self.reason}', {
            'cycles': self.cycles, 'watchdog': self.watchdog, 'estop': self.estop,
            'missed_cycles': self.loop.missed if self.loop is not None else 0,
            'waiting_for_command_at_hold': self.waiting,
            'lag_rad': round(self.lag, 6), 'max_lag_rad': round(self.max_lag_seen, 6),
            'catch_up_cycles': self.catch_up_cycles,
            'interface': self.get_parameter('can.interface').value,
            'simulated': self.sim is not None}))
        if self.drives is not None and self.drives.nodes:
            snap = self.drives.snapshot()
            for cfg in self.configs:
                st = snap[cfg.node_id]
                age = self.drives.heartbeat_age(cfg.node_id)
                lvl = 'ERROR' if st.fault else level
                statuses.append((f'drive {cfg.node_id}', lvl, st.fault or st.cia402_state, {
                    'nmt_state': self.drives.nmt_state(cfg.node_id),
                    'cia402_state': st.cia402_state,
                    'mode': 'cyclic synchronous position (8), verified at configure',
                    'last_emcy': f'0x{st.emcy_code:04X}',
                    'heartbeat_age_ms': 'none' if math.isinf(age) else f'{age * 1e3:.0f}',
                    'statusword': f'0x{st.statusword:04X}'}))
        self.diagnostics.publish(statuses)


def main(args=None):
    """Run the motor bridge (``ros2 run cdpc_ros motor_bridge_node``); it starts unconfigured."""
    run(MotorBridgeNode, args)


if __name__ == '__main__':
    main()
