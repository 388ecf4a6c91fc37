# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated hardware as a process of its own: drives on the CAN bus, the plant behind them.

``python -m cdpc_ros.sim.drives --plant`` (or ``ros2 run cdpc_ros simulated_crane``). The
motor bridge drives it over the bus as it would drive hardware (``can.interface:
udp_multicast``). With ``--ros`` it also publishes what measuring instruments would, at
``--rate`` Hz: ``cdpc/payload_measured`` (geometry_msgs/PointStamped, a motion-capture system),
``cdpc/platform_measured`` (geometry_msgs/PoseStamped) and ``cdpc/cable_tensions_measured``
(sensor_msgs/JointState efforts, load cells), in frame ``cdpc_base``; it takes the payload on the
hook from ``cdpc/payload_mass`` (the gripper), and ``cdpc_plant/steady_payload``
(std_srvs/Trigger) stills the payload's swing as a hand on the rope would (the demo's runs start
from a still payload: the plant's swing is undamped). Prints ``ready`` once the drives are on
the bus.
"""

import argparse
import math
import signal
import sys
import threading
import time


def parse(argv=None):
    """Parse the command line."""
    from cdpc_ros.paths import config_path

    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel', default='239.74.163.2')
    p.add_argument('--crane', default=None, help='crane.yaml (default: the shipped one)')
    p.add_argument('--drives', default=None, help='drives.yaml (default: the shipped one)')
    p.add_argument('--home', type=float, nargs=3, default=[0.0, 1.4, 2.4],
                   metavar=('X', 'Y', 'PY'), help='payload x, y and platform height at power-on')
    p.add_argument('--payload-mass', type=float, default=0.0)
    p.add_argument('--lockstep', action='store_true',
                   help='advance the plant one CSP cycle per SYNC frame (not in real time)')
    p.add_argument('--ros', action='store_true', help='publish the measured topics')
    p.add_argument('--rate', type=float, default=100.0, help='Hz of the measured topics')
    p.add_argument('--events', action='store_true', help='print the drives\' state changes')
    p.add_argument('--realtime-priority', type=int, default=60, metavar='P',
                   help='SCHED_FIFO priority of every thread, above the nodes\' 50 (simulated '
                   'hardware keeps its own time, as drive firmware on its own processor does), '
                   '0 for normal scheduling; where the kernel refuses, normal')
    p.add_argument('--plant', action='store_true', help=argparse.SUPPRESS)
    from rclpy.utilities import remove_ros_args

    argv = remove_ros_args(sys.argv if argv is None else ['simulated_crane', *argv])[1:]
    args = p.parse_args(argv)
    args.crane = args.crane or config_path('crane.yaml')
    args.drives = args.drives or config_path('drives.yaml')
    return args


def build(args, on_event=None):
    """Build the SimulatedCrane of the command line."""
    from cdpc_ros.sim.crane import read_drives_yaml, SimulatedCrane
    from cdpc_ros.sim.plant_model import PlantConfig

    return SimulatedCrane(PlantConfig.from_yaml(args.crane), read_drives_yaml(args.drives),
                          args.channel, args.interface, tuple(args.home), args.payload_mass,
                          lockstep=args.lockstep, on_event=on_event)


class Instruments:
    """The measured topics of a SimulatedCrane (an rclpy node)."""

    def __init__(self, crane, rate):
        from geometry_msgs.msg import PointStamped, PoseStamped
        import rclpy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from cdpc_ros.ros.conversions import CABLE_NAMES, joint_state, planar_pose, xy_to_point
        from cdpc_ros.ros.qos import CONTROL_QOS, LATCHED_QOS

        self.crane = crane
        self.node = rclpy.create_node('cdpc_plant')
        pub = self.node.create_publisher
        self.payload = pub(PointStamped, 'cdpc/payload_measured', CONTROL_QOS)
        self.platform = pub(PoseStamped, 'cdpc/platform_measured', CONTROL_QOS)
        self.tensions = pub(JointState, 'cdpc/cable_tensions_measured', CONTROL_QOS)
        self.node.create_subscription(Float64, 'cdpc/payload_mass',
                                      lambda m: crane.set_payload_mass(m.data), LATCHED_QOS)
        self._make = (PointStamped, xy_to_point, planar_pose, joint_state, CABLE_NAMES)
        from std_srvs.srv import Trigger

        from cdpc_ros.timing.loop import PeriodicLoop

        self.node.create_service(Trigger, 'cdpc_plant/steady_payload', self._steady)
        # a thread of its own, not an rclpy timer: each wake of the executor costs more than
        # the three samples it publishes, on the machine that runs the whole simulated crane
        self.loop = PeriodicLoop(rate, self.publish, name='cdpc-plant-instruments',
                                 on_error=self._failed)

    def _failed(self, err):
        self.node.get_logger().error(f'instruments: {err}', throttle_duration_sec=1.0)

    def _steady(self, req, res):
        """Still the simulated payload's swing (cdpc_plant/steady_payload, simulation only)."""
        swing, rate = self.crane.steady_payload()
        res.success = True
        res.message = (f'payload steadied: swing {math.degrees(swing):.3f} deg, '
                       f'{math.degrees(rate):.3f} deg/s taken away')
        return res

    def publish(self):
        """One sample of every instrument."""
        PointStamped, xy_to_point, planar_pose, joint_state, names = self._make
        _, payload, p, theta, tensions = self.crane.measured()
        stamp = self.node.get_clock().now().to_msg()
        msg = PointStamped()
        msg.header.stamp, msg.header.frame_id = stamp, 'cdpc_base'
        msg.point = xy_to_point(payload)
        self.payload.publish(msg)
        self.platform.publish(planar_pose(stamp, 'cdpc_base', p, theta))
        self.tensions.publish(joint_state(stamp, names, [0.0] * 3, None, tensions))


#: Longest wait, after SIGINT or SIGTERM, for the master to go quiet (s).
OUTLIVE_TIMEOUT = 3.0


def _outlive_the_master(crane, quiet=0.25, timeout=OUTLIVE_TIMEOUT):
    """Keep the drives up until the master's heartbeat has stopped (or timeout).

    Drives do not vanish with a terminal's Ctrl-C, which reaches the simulated crane and the bridge
    at once: the bridge's goodbye (quick stop, disable, 0x1016 cleared, pre-operational, then its
    heartbeat ends) needs drives that answer.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        seen = [d.master_seen for d in crane.drives.drives.values() if d.master_seen is not None]
        if not seen or time.monotonic() - max(seen) > quiet:
            return
        time.sleep(0.05)


def _ignore_late_signals():
    """Ignore SIGINT and SIGTERM from here to the exit.

    A terminal's Ctrl-C reaches the whole process group and ros2 launch then forwards its own
    SIGINT: the second one can arrive while the interpreter finalizes, which puts back the
    default action for signals it handled (a death by SIGINT, exit code -2); ignored ones stay
    ignored.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def main(argv=None):
    """Run until SIGINT or SIGTERM."""
    args = parse(argv)
    lock = threading.Lock()

    def event(t, nid, what):
        with lock:
            print(f'event {t:.6f} {nid} {what}', flush=True)

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if args.realtime_priority > 0:      # before any thread starts: they inherit it
        from cdpc_ros.timing.loop import lock_memory, raise_threads

        raise_threads(args.realtime_priority)
        lock_memory()
    crane = build(args, event if args.events else None)
    crane.boot()
    print('ready', flush=True)
    if not args.ros:
        stop.wait()
        _ignore_late_signals()
        _outlive_the_master(crane)
        crane.close()
        return 0
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=sys.argv if argv is None else None,
               signal_handler_options=SignalHandlerOptions.NO)
    instruments = Instruments(crane, args.rate)
    executor = SingleThreadedExecutor()
    executor.add_node(instruments.node)
    instruments.loop.start()
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        _ignore_late_signals()
        instruments.loop.stop()
        executor.shutdown()
        instruments.node.destroy_node()
        rclpy.try_shutdown()
        _outlive_the_master(crane)
        crane.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
