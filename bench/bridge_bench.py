# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motor bridge on the virtual bus: frames, losses, command-to-RPDO latency, CPU share.

``python -m bench.bridge_bench [--quick]``. A MotorBridgeNode with three simulated drives runs in
this process (as the bridge executable runs them with ``simulate_drives``); a commander in its own
process (bench/commander.py, as the kinematics node is) publishes cdpc/motor_commands at the SYNC
rate, a slow ramp so that every command carries a new target. The latency is from publishing a
command to the arrival of the RPDO that carries its target at drive 1; the baseline is one SYNC
period. The CPU share is this process's: the bridge and its simulated drives.
"""

import argparse
import os
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from cdpc_ros.canopen_master.cia402 import TARGET_POSITION
from cdpc_ros.client.sniffer import Sniffer
from cdpc_ros.motor_bridge.node import MotorBridgeNode

UDP_GROUP = '239.74.163.2:43190'   # python-can's default IPv4 group, a port of the bench's


def _drives_process(crane_counts):
    """Start simulated drives in a second process on udp_multicast (--drives-process)."""
    cmd = [sys.executable, '-m', 'cdpc_ros.sim.drives', '--interface', 'udp_multicast',
           '--channel', UDP_GROUP, '--counts', *map(str, crane_counts)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    if proc.stdout.readline().strip() != 'ready':
        raise RuntimeError('the simulated drives did not start')
    return proc


def run(rate, seconds, drives_process=False):
    """One run at rate for seconds; returns a dict of measurements.

    With the drives in this process, the frames are counted where they are sent and received
    (master and simulated drives) and a command's latency ends when drive 1 receives its RPDO.
    With the drives in another process, a listening device on the bus (Sniffer) counts and
    timestamps the frames.
    """
    channel = UDP_GROUP if drives_process else f'bench_{int(rate)}'
    interface = 'udp_multicast' if drives_process else 'virtual'
    sim = sniffer = None
    if drives_process:
        from cdpc_ros.canopen_master.master import DriveConfig
        from cdpc_ros.paths import default_crane
        from cdpc_ros.model.kinematics import inverse_kinematics

        q0 = inverse_kinematics(default_crane(), (0.0, 1.4), 0.0, 2.4).motor_angles
        sim = _drives_process([DriveConfig(1, 4096, 10.0, 1, 0, 1.0).to_counts(q) for q in q0])
        sniffer = Sniffer(channel, interface)
    node = MotorBridgeNode(parameter_overrides=[
        Parameter('can.interface', value=interface), Parameter('can.channel', value=channel),
        Parameter('simulate_drives', value=not drives_process),
        Parameter('control_rate', value=rate)])
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    commander = None
    try:
        from rclpy.lifecycle import TransitionCallbackReturn as R

        if node.trigger_configure() != R.SUCCESS or node.trigger_activate() != R.SUCCESS:
            raise RuntimeError(f'bridge did not come up: {node.core.reason}')
        cfg = node.core.configs
        first = cfg[0].node_id
        received = []                    # (arrival time.time(), target counts) of drive 1
        if node.core.sim:
            node.core.sim[first].rpdo_listeners.append(
                lambda t, values: received.append((time.time(), values[TARGET_POSITION])))
        q0 = [cfg_i.to_rad(node.core.drives.snapshot()[cfg_i.node_id].position) for cfg_i in cfg]
        here = os.path.dirname(os.path.abspath(__file__))
        commander = subprocess.Popen(
            [sys.executable, os.path.join(here, 'commander.py'), str(rate), str(seconds),
             *(repr(float(v)) for v in q0)], stdout=subprocess.PIPE, text=True)
        t_end = time.monotonic() + 30.0
        core = node.core
        while not (core.follower and core.follower.captured) and time.monotonic() < t_end:
            time.sleep(0.001)            # until the bridge follows the commander
        cpu0, wall0 = time.process_time(), time.monotonic()
        count1 = _counts(node, sniffer)
        out, _ = commander.communicate(timeout=seconds + 60)
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        wall = time.monotonic() - wall0
        syncs = _counts(node, sniffer)['sync_sent'] - count1['sync_sent']
        mode = node.core.mode
        node.trigger_deactivate()        # SYNC stops: every frame sent is now in a queue
        time.sleep(0.5)                  # ... and reaches its receiver
        counts = _counts(node, sniffer)
        if sniffer is not None:   # its arrival times are time.monotonic()
            to_wall = time.time() - time.monotonic()
            received = [(t + to_wall, struct.unpack_from('<Hi', bytes(m.data))[1])
                        for t, m in list(sniffer.frames) if m.arbitration_id == 0x200 + first]
        sent = {}                        # target counts of drive 1 -> publish time
        for line in out.splitlines()[:-1]:
            t, q = line.split()
            sent.setdefault(cfg[0].to_counts(float(q)), float(t))
        latencies = []
        seen = set()
        for t, target in received:
            if target in sent and target not in seen:
                seen.add(target)
                latencies.append(t - sent[target])
        n = len(sent)
        node.trigger_cleanup()
    finally:
        if commander is not None and commander.poll() is None:
            commander.kill()
        executor.shutdown()
        spin.join(timeout=5)
        node.destroy_node()
        if sniffer is not None:
            sniffer.close()
        if sim is not None:
            sim.terminate()
            sim.wait(timeout=10)
    lat = np.array(latencies) * 1e3
    return {'rate': rate, **counts, 'sync_rate': syncs / wall, 'commands': n,
            'followed': len(seen),
            'latency_p50': float(np.median(lat)), 'latency_p99': float(np.percentile(lat, 99)),
            'cpu': cpu, 'mode': mode}


def _counts(node, sniffer):
    """Count the frames so far at both ends.

    At the master's end its own counters; at the drives' end the simulated drives' counters
    (drives in this process) or what a listening device saw on the bus (another process).
    """
    counts = {'sync_sent': node.core.drives.frames_sent['sync'],
              'rpdo_sent': node.core.drives.frames_sent['rpdo'],
              'tpdo_seen': sum(st.tpdos for st in node.core.drives.snapshot().values())}
    if sniffer is None:
        drives = node.core.sim.drives.values()
        counts.update(sync_seen=sum(d.syncs for d in drives),
                      rpdo_seen=sum(d.rpdos for d in drives),
                      tpdo_sent=sum(d.tpdos for d in drives))
    else:
        cobs = [m.arbitration_id for _, m in list(sniffer.frames)]
        counts.update(
            sync_seen=3 * sum(1 for cob in cobs if cob == 0x80),
            rpdo_seen=sum(1 for cob in cobs if 0x201 <= cob <= 0x27F or 0x301 <= cob <= 0x37F),
            tpdo_sent=sum(1 for cob in cobs if 0x181 <= cob <= 0x1FF or 0x281 <= cob <= 0x2FF))
    return counts


def master_loss(runs, log_dir):
    """SIGKILL the bridge process while its drives (another process) are enabled, runs times.

    Returns the times (s) from the signal to the last drive out of OPERATION ENABLED, as the
    drives' own events (their monotonic clock, shared with this process) report them, and the
    consumer time the drives were given.
    """
    import random
    import signal

    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    from cdpc_ros.canopen_master import cia402 as c
    from cdpc_ros.client.launching import NodeProcess
    from cdpc_ros.client.calls import call
    from cdpc_ros.paths import config_path

    channel = '239.74.163.2:43191'
    drives = subprocess.Popen([sys.executable, '-m', 'cdpc_ros.sim.drives', '--interface',
                               'udp_multicast', '--channel', channel, '--events'],
                              stdout=subprocess.PIPE, text=True)
    events = []
    threading.Thread(target=lambda: [events.append(line.split()) for line in drives.stdout],
                     daemon=True).start()
    client = rclpy.create_node('master_loss_bench')
    times = []
    try:
        for k in range(runs):
            # a namespace per run: a killed bridge's services linger in discovery for a while
            bridge = NodeProcess('motor_bridge_node', config_path(), [
                '-r', f'__ns:=/loss_{k}', '-p', 'can.interface:=udp_multicast',
                '-p', f'can.channel:={channel}', '-p', 'boot_timeout:=5.0'], log_dir=log_dir)
            cli = client.create_client(ChangeState, f'/loss_{k}/motor_bridge/change_state')
            for tid in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
                if not call(client, cli, ChangeState.Request(transition=Transition(id=tid)),
                            30.0).success:
                    raise RuntimeError(f'the bridge did not come up:\n{bridge.output()[-2000:]}')
            time.sleep(0.3 + random.uniform(0.0, 0.05))     # any phase of the heartbeat
            t0 = time.monotonic()
            bridge.proc.send_signal(signal.SIGKILL)
            bridge.stop()
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                stops = {e[2]: float(e[1]) for e in list(events)
                         if len(e) >= 4 and float(e[1]) >= t0 and ' '.join(e[3:]) in (
                             c.QUICK_STOP_ACTIVE, c.FAULT, c.SWITCH_ON_DISABLED)}
                if len(stops) == 3:
                    times.append(max(stops.values()) - t0)
                    break
                time.sleep(0.005)
            else:
                raise RuntimeError(f'run {k}: the drives did not all stop by themselves')
    finally:
        client.destroy_node()
        drives.send_signal(signal.SIGINT)
        drives.wait(timeout=10)
    return times


def main(argv=None):
    """Run at 200 and 500 Hz and the master-loss runs, and print the tables."""
    import tempfile

    p = argparse.ArgumentParser()
    p.add_argument('--quick', action='store_true')
    p.add_argument('--drives-process', action='store_true',
                   help='simulated drives in a second process over udp_multicast')
    p.add_argument('--master-loss', type=int, default=None, metavar='RUNS',
                   help='only the master-loss runs (default 20, 5 with --quick)')
    args = p.parse_args(argv)
    runs = args.master_loss or (5 if args.quick else 20)
    rclpy.init()
    try:
        seconds = 5.0 if args.quick else 60.0
        results = [] if args.master_loss else \
            [run(rate, seconds, args.drives_process) for rate in (200.0, 500.0)]
        with tempfile.TemporaryDirectory() as logs:
            loss = master_loss(runs, logs)
    finally:
        rclpy.try_shutdown()
    where = 'udp_multicast, drives in a second process' if args.drives_process else \
        'the virtual bus, drives in this process'
    if results:
        print(f'\n== motor bridge on {where} (bench/bridge_bench.py) ==')
    who = 'the bridge' if args.drives_process else 'the bridge and three simulated drives'
    for r in results:
        lost = (3 * r['sync_sent'] - r['sync_seen']) + (r['rpdo_sent'] - r['rpdo_seen']) + \
            (r['tpdo_sent'] - r['tpdo_seen'])
        print(f"{r['rate']:4.0f} Hz: sent/received SYNC {r['sync_sent']}/{r['sync_seen'] // 3} "
              f"(each by 3 drives), RPDO {r['rpdo_sent']}/{r['rpdo_seen']}, TPDO "
              f"{r['tpdo_sent']}/{r['tpdo_seen']} ({r['tpdo_sent'] / max(r['sync_sent'], 1):.2f}"
              f" per SYNC, 6 expected): lost {lost}; SYNC rate {r['sync_rate']:.0f} Hz; commands "
              f"{r['commands']}, distinct targets on the bus {r['followed']}; command-to-RPDO "
              f"latency p50 {r['latency_p50']:.3f} ms p99 {r['latency_p99']:.3f} ms (one period "
              f"{1e3 / r['rate']:.1f} ms" + ('; goal p99 <= 2 ms' if r['rate'] == 500 else '')
              + f"); process CPU {100 * r['cpu']:.0f} % of a core ({who}); bridge state "
              f"{r['mode']}")
    consumer, sync = 150.0, 5.0      # ms
    t = np.array(loss) * 1e3
    goal = consumer + 2 * sync
    print(f'master loss, SIGKILL of the bridge process, {len(t)} runs: last drive out of '
          f'OPERATION ENABLED after min {t.min():.0f} / median {np.median(t):.0f} / max '
          f'{t.max():.0f} ms; consumer time {consumer:.0f} ms (baseline): max/consumer '
          f'{t.max() / consumer:.2f} (goal max <= consumer + 2 SYNC periods = {goal:.0f} ms: '
          f'{"met" if t.max() <= goal else "NOT met"})')


if __name__ == '__main__':
    main()
