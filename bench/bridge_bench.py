# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge on a udp_multicast bus: SYNC timing, trajectories, streams, and its stops.

``python -m bench.bridge_bench [--quick] [--master-loss RUNS]``. The bridge runs as under ``ros2
run`` (motor_bridge_node, its CAN process a child of it), three simulated CiA 402 drives in a
process of their own (cdpc_ros.sim.drives), and a sniffer process records the bus
(cdpc_ros.client.sniffer: the kernel's receive time of every frame). At 200 and 500 Hz:

- a trajectory played whole (cdpc_ros.client.winch_trajectory): each SYNC's lateness after the
  time it was due and the SYNCs whose targets were off the trajectory (held back), against one
  SYNC period; the CAN process's share of a core while it plays;
- a command stream (bench/commander.py, in its own process, as another commander is): the time
  from a command's publish to the RPDO that carries its target, against one SYNC period;
- the frames on the bus per SYNC: 3 RPDOs and 6 TPDOs expected;
- where the ros2 command line is installed, the 200 Hz trajectory again (at least 20 s) while a
  ``ros2`` command starts every second (topic echo --once, node list, service list: each a new
  DDS participant beside the bridge); the quiet run above is its baseline.

Then the drives' stops, each ``--master-loss`` times (default 20, 5 with --quick): the CAN
process killed (SIGKILL: the drives stop by themselves when its heartbeat ends, 0x1016), and the
node killed (its CAN process quick-stops the drives), from the signal to the last drive out of
OPERATION ENABLED, as the drives' own events report it; the baseline is the consumer time.
"""

import argparse
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from cdpc_ros.client.launching import child_pids

HERE = os.path.dirname(os.path.abspath(__file__))
CHANNEL = '239.74.163.2:43190'
CONSUMER_MS = 150.0            # master.consumer_time: 3 x master.heartbeat_period (50 ms)
#: The storm: one of these a second, round robin (each a new DDS participant beside the bridge).
STORM = ('ros2 topic echo --once /cdpc/winch_states', 'ros2 node list', 'ros2 service list')


class Storm:
    """One ros2 command a second, round robin, while the ``with`` block runs."""

    def __init__(self):
        self.started = 0
        self._stop = threading.Event()
        self._procs = []
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def _run(self):
        while not self._stop.is_set():
            self._procs.append(subprocess.Popen(
                STORM[self.started % len(STORM)], shell=True, start_new_session=True,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            self.started += 1
            self._stop.wait(1.0)

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        for proc in self._procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def cpu_seconds(pid):
    """User + system CPU time of a process so far (s)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Drives:
    """Simulated drives in a process of their own; their state changes with their times."""

    def __init__(self, channel):
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'cdpc_ros.sim.drives', '--interface', 'udp_multicast',
             '--channel', channel, '--events'], stdout=subprocess.PIPE, text=True)
        self.events = []
        for line in self.proc.stdout:       # their power-on events, then 'ready'
            if line.strip() == 'ready':
                break
            self.events.append(line.split())
        else:
            self.proc.kill()
            raise RuntimeError('the simulated drives did not start')
        threading.Thread(target=lambda: [self.events.append(line.split())
                                         for line in self.proc.stdout], daemon=True).start()

    def stopped_after(self, t0, timeout=3.0):
        """Seconds from ``t0`` (monotonic) until all three drives left OPERATION ENABLED."""
        from cdpc_ros.canopen_master import cia402 as c

        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            stops = {e[2]: float(e[1]) for e in list(self.events)
                     if len(e) >= 4 and float(e[1]) >= t0 and ' '.join(e[3:]) in (
                         c.QUICK_STOP_ACTIVE, c.FAULT, c.SWITCH_ON_DISABLED)}
            if len(stops) == 3:
                return max(stops.values()) - t0
            time.sleep(0.005)
        raise RuntimeError('the drives did not all stop')

    def close(self):
        """End the process."""
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(timeout=10)


class Bus:
    """A sniffer process recording the bus to a file."""

    def __init__(self, channel, path):
        self.path = path
        self.proc = subprocess.Popen([sys.executable, '-m', 'cdpc_ros.client.sniffer',
                                      '--channel', channel, '--out', path],
                                     stdout=subprocess.PIPE, text=True)
        if self.proc.stdout.readline().strip() != 'ready':
            self.proc.kill()
            raise RuntimeError('the sniffer did not start')

    def close(self):
        """Stop recording (nothing if it stopped already)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            self.proc.wait(timeout=10)

    def frames(self):
        """Stop recording; return the frames as (wall clock s, COB-ID, data) tuples."""
        from cdpc_ros.client.sniffer import read_frames

        self.close()
        return read_frames(self.path)


def bridge_process(channel, rate, logs, namespace=''):
    """Start motor_bridge_node on the bus, and a commander in its namespace; both configured."""
    from cdpc_ros.client.commander import CraneCommander
    from cdpc_ros.client.launching import NodeProcess
    from cdpc_ros.paths import config_path

    ros = ['-p', 'can.interface:=udp_multicast', '-p', f'can.channel:={channel}',
           '-p', f'control_rate:={rate}', '-p', 'boot_timeout:=5.0']
    if namespace:
        ros += ['-r', f'__ns:={namespace}']
    bridge = NodeProcess('motor_bridge_node', config_path('crane.yaml'), ros, log_dir=logs)
    crane = CraneCommander(f'bridge_bench{namespace.replace("/", "_")}', namespace=namespace)
    for transition in ('configure', 'activate'):
        if not crane.bridge_transition(transition, 30.0):
            crane.destroy_node()
            bridge.stop()
            raise RuntimeError(f'the bridge did not {transition}:\n{bridge.output()[-2000:]}')
    return bridge, crane


def winch_angles(crane, timeout=5.0):
    """Wait for the next cdpc/winch_states the commander hears; return its angles (rad)."""
    from sensor_msgs.msg import JointState

    from cdpc_ros.ros.conversions import joint_positions, WINCH_NAMES
    from cdpc_ros.ros.qos import CONTROL_QOS

    box = []
    sub = crane.create_subscription(JointState, 'cdpc/winch_states', box.append, CONTROL_QOS)
    crane.spin_until(lambda: box, timeout)
    crane.destroy_subscription(sub)
    if not box:
        raise RuntimeError('no cdpc/winch_states')
    return np.array(joint_positions(box[-1], WINCH_NAMES))


def run(rate, seconds, logs, storm=False):
    """One rate: a trajectory played whole, then a command stream; returns the figures.

    ``storm``: a ros2 command started every second while the trajectory plays.
    """
    import contextlib

    from cdpc_ros.canopen_master.config import DriveConfig
    from cdpc_ros.client.sniffer import held_back
    from cdpc_ros.client.winch_trajectory import play

    drives = Drives(CHANNEL)
    bridge = crane = bus = None
    cycle = 1.0 / rate
    try:
        bus = Bus(CHANNEL, os.path.join(logs, f'bus_{rate:.0f}.txt'))
        bridge, crane = bridge_process(CHANNEL, rate, logs)
        can_pid = child_pids(bridge.proc.pid)[0]
        q0 = winch_angles(crane)
        t = np.arange(0.0, seconds + 1e-9, cycle)     # a sample per SYNC, as the planner sends
        w, a = np.pi / seconds, np.array([20.0, -15.0, 5.0])
        q = q0 + 0.5 * a * (1 - np.cos(w * t))[:, None]
        qd = 0.5 * a * w * np.sin(w * t)[:, None]
        qd[0] = qd[-1] = 0.0
        cpu0, wall0 = cpu_seconds(can_pid), time.monotonic()
        with Storm() if storm else contextlib.nullcontext() as commands:
            done = play(crane, t, q, qd)
        cpu = (cpu_seconds(can_pid) - cpu0) / (time.monotonic() - wall0)
        if not done.success:
            raise RuntimeError(f'the trajectory did not play: {done.message}')
        q1 = winch_angles(crane)
        commander = subprocess.run(
            [sys.executable, os.path.join(HERE, 'commander.py'), str(rate), str(min(seconds, 10)),
             *(repr(float(v)) for v in q1)], capture_output=True, text=True,
            timeout=seconds + 60)
        frames = bus.frames()
    finally:
        if crane is not None:
            crane.destroy_node()
        if bridge is not None:
            bridge.stop()
        if bus is not None:
            bus.close()
        drives.close()
    configs = [DriveConfig(n, 4096, 10.0, 1, 0, 1.0) for n in (1, 2, 3)]
    held, played, late = held_back(frames, configs, t, q, qd, done.start, cycle)
    syncs = np.array([ts for ts, cob, _ in frames if cob == 0x80
                      and done.start - 1e-3 <= ts <= done.start + seconds])
    lateness = ((syncs - done.start) / cycle - np.round((syncs - done.start) / cycle)) * cycle
    lateness = np.where(lateness < -0.25 * cycle, lateness + cycle, lateness)
    span = [(ts, cob) for ts, cob, _ in frames if done.start <= ts <= done.start + seconds]
    n_sync = sum(1 for _, cob in span if cob == 0x80)
    rpdo = sum(1 for _, cob in span if 0x201 <= cob <= 0x203)
    tpdo = sum(1 for _, cob in span if 0x181 <= cob <= 0x183 or 0x281 <= cob <= 0x283)
    # the stream: publish time -> the first RPDO of drive 1 with that target
    sent = {}
    for line in commander.stdout.splitlines()[:-1]:
        ts, qs = line.split()
        sent.setdefault(configs[0].to_counts(float(qs)), float(ts))
    latencies, seen = [], set()
    for ts, cob, data in frames:
        if cob == 0x201:
            target = struct.unpack_from('<Hi', data)[1]
            if target in sent and target not in seen:
                seen.add(target)
                latencies.append(ts - sent[target])
    lat = np.array(latencies) * 1e3
    return {'rate': rate, 'storm': commands.started if storm else 0,
            'gap_max_ms': float(np.diff(syncs).max() * 1e3),
            'expected': int(round(seconds * rate)) + 1, 'played': played,
            'held': held, 'late': late, 'lateness_ms': np.percentile(lateness * 1e3, [50, 99]),
            'lateness_max_ms': float(lateness.max() * 1e3),
            'per_sync': (rpdo / n_sync, tpdo / n_sync),
            'cpu': cpu, 'commands': len(sent), 'followed': len(seen),
            'latency_ms': np.percentile(lat, [50, 99]) if len(lat) else (np.nan, np.nan)}


def stops(runs, logs):
    """Measure the drives' stop times (s) after SIGKILL of the CAN process, and of the node."""
    channel = '239.74.163.2:43191'
    drives = Drives(channel)
    out = {'CAN process': [], 'node': []}
    try:
        for k in range(runs):
            for who in out:
                # a namespace per run: a killed bridge's services linger in discovery a while
                ns = f'/loss_{k}_{"can" if who == "CAN process" else "node"}'
                bridge, crane = bridge_process(channel, 200.0, logs, ns)
                try:
                    time.sleep(0.3 + 0.05 * np.random.default_rng(k).random())   # any phase
                    pid = child_pids(bridge.proc.pid)[0] if who == 'CAN process' \
                        else bridge.proc.pid
                    t0 = time.monotonic()
                    os.kill(pid, signal.SIGKILL)
                    out[who].append(drives.stopped_after(t0))
                finally:
                    crane.destroy_node()
                    bridge.stop()
    finally:
        drives.close()
    return out


def main(argv=None):
    """Run both rates and the stop runs, and print the figures."""
    import rclpy

    p = argparse.ArgumentParser()
    p.add_argument('--quick', action='store_true')
    p.add_argument('--master-loss', type=int, default=None, metavar='RUNS',
                   help='only the stop runs (default 20, 5 with --quick)')
    args = p.parse_args(argv)
    runs = args.master_loss or (5 if args.quick else 20)
    seconds = 5.0 if args.quick else 30.0
    rclpy.init()
    try:
        with tempfile.TemporaryDirectory() as logs:
            results = [] if args.master_loss else [run(rate, seconds, logs)
                                                   for rate in (200.0, 500.0)]
            if results and shutil.which('ros2'):
                results.append(run(200.0, max(seconds, 20.0), logs, storm=True))
            elif results:
                print('no ros2 command line here (make setup installs it): no storm row')
            loss = stops(runs, logs)
    finally:
        rclpy.try_shutdown()
    if results:
        print('\n== motor bridge, drives in another process on udp_multicast '
              '(bench/bridge_bench.py) ==')
    for r in results:
        period = 1e3 / r['rate']
        storm = f" with a ros2 command a second ({r['storm']} started)" if r['storm'] else ''
        print(f"{r['rate']:4.0f} Hz{storm}, a {(r['expected'] - 1) / r['rate']:.0f} s "
              f"trajectory played whole: {r['played']} SYNCs of {r['expected']}, held back "
              f"{r['held']} (targets off the trajectory); "
              f"SYNC lateness p50 {r['lateness_ms'][0]:.3f} / p99 {r['lateness_ms'][1]:.3f} / "
              f"max {r['lateness_max_ms']:.3f} ms, longest gap {r['gap_max_ms']:.2f} ms, "
              f"{r['late']} later than 3/4 of the period "
              f"{period:.1f} ms (baseline); frames per SYNC: RPDO {r['per_sync'][0]:.2f} (3), "
              f"TPDO {r['per_sync'][1]:.2f} (6); CAN process {100 * r['cpu']:.0f} % of a core")
        print(f"{r['rate']:4.0f} Hz, a command stream: {r['commands']} commands, "
              f"{r['followed']} targets on the bus; command-to-RPDO latency p50 "
              f"{r['latency_ms'][0]:.3f} / p99 {r['latency_ms'][1]:.3f} ms (one period "
              f"{period:.1f} ms)")
    for who, times in loss.items():
        t = np.array(times) * 1e3
        print(f'SIGKILL of the {who}, {len(t)} runs: last drive out of OPERATION ENABLED after '
              f'min {t.min():.0f} / median {np.median(t):.0f} / max {t.max():.0f} ms; '
              f'the drives\' consumer time {CONSUMER_MS:.0f} ms (baseline): max/consumer '
              f'{t.max() / CONSUMER_MS:.2f}')


if __name__ == '__main__':
    main()
