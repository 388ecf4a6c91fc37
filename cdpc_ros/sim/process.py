# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated hardware as a process of its own: drives on the CAN bus, the plant behind them.

``python -m cdpc_ros.sim.drives --plant`` (or ``ros2 run cdpc_ros simulated_crane``). The
motor bridge drives it over the bus as it would drive hardware (``can.interface:
udp_multicast``). This process has no rclpy: nothing in it can be held by DDS. With ``--ros``
its instruments (cdpc_ros.sim.instruments, a process of their own that it starts) publish at
``--rate`` Hz what measuring instruments would: ``cdpc/payload_measured``,
``cdpc/platform_measured``, ``cdpc/cable_tensions_measured``; they take the payload on the hook
from ``cdpc/payload_mass`` (the gripper), and ``cdpc_plant/steady_payload`` stills the payload's
swing as a hand on the rope would (the demo's runs start from a still payload: the plant's
swing is undamped). ROS arguments (``--ros-args ...``) go to the instruments. Prints ``ready``
once the drives are on the bus.
"""

import argparse
import signal
import sys
import threading
import time

from cdpc_ros.model.workspace import check_max_payload
from cdpc_ros.model.params import load_yaml

#: SCHED_FIFO priority of the simulated hardware's threads: above the kinematics node's 50 and
#: the motor bridge node's 53, so that simulated hardware keeps its own time as drive firmware
#: on its own processor does; as high as the bridge's CAN process's other threads (54) and below
#: its SYNC thread (55). On two cores the simulation's threads running at once (the plant's
#: MuJoCo steps, the drives, the measured topics) would otherwise hold a SYNC back by more than
#: a cycle, and a real crane's drives take a late SYNC late; and the bridge's configuration
#: waits on the simulated drives' SDO answers, which nothing of the bridge but its SYNC thread
#: may hold back.
SIM_PRIORITY = 54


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
    p.add_argument('--realtime-priority', type=int, default=SIM_PRIORITY, metavar='P',
                   help='SCHED_FIFO priority of every thread (default %(default)s), 0 for '
                   'normal scheduling; where the kernel refuses, normal')
    p.add_argument('--plant', action='store_true', help=argparse.SUPPRESS)
    own, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    args = p.parse_args(own)
    args.ros_args = ros_args
    args.crane = args.crane or config_path('crane.yaml')
    args.drives = args.drives or config_path('drives.yaml')
    return args


def split_ros_args(argv):
    """Split argv into this program's and ROS's: each ``--ros-args`` up to a lone ``--``."""
    own, ros, inside = [], [], False
    for a in argv:
        if a == '--ros-args':
            inside = True
        elif a == '--' and inside:
            inside = False
        elif inside:
            ros.append(a)
        else:
            own.append(a)
    return own, ros


def build(args, on_event=None):
    """Build the SimulatedCrane of the command line."""
    from cdpc_ros.sim.crane import read_drives_yaml, SimulatedCrane
    from cdpc_ros.sim.plant_model import PlantConfig

    return SimulatedCrane(PlantConfig.from_yaml(args.crane), read_drives_yaml(args.drives),
                          args.channel, args.interface, tuple(args.home), args.payload_mass,
                          lockstep=args.lockstep, on_event=on_event)


class Instruments:
    """The simulated crane's instruments: a process of their own (cdpc_ros.sim.instruments).

    A thread of this process hands them a sample of the plant at ``rate``; they hand back the
    payload on the hook and the requests to still the payload. Nothing here waits for them.
    ``on_lost(exit status)`` runs if they end with an error before :meth:`close` (parameters
    they refused). A pipe that falls silent (a stalled machine) ends only them, as it ends the
    instruments' side on its own: the drives and the plant run on.
    """

    def __init__(self, crane, rate, ros_args=(), priority=0, on_lost=None):
        from cdpc_ros.ipc import spawn
        from cdpc_ros.timing.loop import PeriodicLoop

        self.crane = crane
        self._closing = False
        self._on_lost = on_lost
        extra = ['--priority', str(priority)] + (['--ros-args', *ros_args] if ros_args else [])
        self.proc, self.link = spawn('cdpc_ros.sim.instruments', extra, on_message=self._message,
                                     on_request=self._request, timeout=2.0, name='cdpc-plant',
                                     startup=20.0,      # it imports rclpy before its first word
                                     on_lost=self._lost)
        self.loop = PeriodicLoop(rate, self.publish, name='cdpc-plant-instruments').start()

    def _lost(self, why):
        if self._closing or self._on_lost is None:
            return
        try:
            status = self.proc.wait(5.0)
        except Exception:  # noqa: B902 - still running: the pipe fell silent, not an error
            return
        if status != 0:
            self._on_lost(status)

    def _message(self, name, args):
        if name == 'payload_mass':
            self.crane.set_payload_mass(args[0])

    def _request(self, name, args):
        if name == 'steady':
            return self.crane.steady_payload()
        if name == 'timing':
            return self.crane.timing.report(reset=True)
        raise ValueError(f'unknown request {name!r}')

    def publish(self):
        """Hand the instruments one sample of the plant."""
        _, payload, p, theta, tensions = self.crane.measured()
        self.link.send('sample', [float(v) for v in payload], [float(v) for v in p],
                       float(theta), [float(v) for v in tensions], time.time(), droppable=True)

    def close(self):
        """Stop the samples and end the instruments' process."""
        self._closing = True
        self.loop.stop()
        self.link.close()
        try:
            self.proc.wait(5.0)
        except Exception:  # noqa: B902 - a process that does not end is killed
            self.proc.kill()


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
    try:
        check_max_payload(load_yaml(args.crane))    # the crane's rules, as every node's
        crane = build(args, event if args.events else None)
    except (ValueError, TypeError, KeyError, OSError) as err:
        print(f'simulated_crane: cannot start: {type(err).__name__}: '
              f'{" ".join(str(err).split())}', file=sys.stderr, flush=True)
        return 1
    crane.boot()
    print('ready', flush=True)
    if not args.ros:
        stop.wait()
        _ignore_late_signals()
        _outlive_the_master(crane)
        crane.close()
        return 0
    failed = []

    def instruments_lost(status):
        failed.append(status)
        stop.set()
    # the instruments below the nodes (50, 55), as the demo's bag recorder (45)
    instruments = Instruments(crane, args.rate, args.ros_args,
                              max(args.realtime_priority - 15, 0), instruments_lost)
    try:
        stop.wait()
    finally:
        _ignore_late_signals()
        instruments.close()
        _outlive_the_master(crane)
        crane.close()
    if failed:
        print(f'simulated_crane: its instruments ended (exit {failed[0]})', file=sys.stderr,
              flush=True)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
