# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motor bridge on the virtual bus: frames, losses, command-to-RPDO latency, CPU share.

``python -m bench.bridge_bench [--quick]``. A MotorBridgeNode with three simulated drives runs in
this process; a commander publishes cdpc/motor_commands at the SYNC rate (a slow ramp, so every
command carries a new target) and a third device on the bus timestamps every frame. The latency is
from publishing a command to the RPDO that carries its target; the baseline is one SYNC period.
"""

import argparse
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from cdpc_ros.conversions import joint_state, WINCH_NAMES
from cdpc_ros.drives.sniffer import Sniffer
from cdpc_ros.motor_bridge_node import MotorBridgeNode
from cdpc_ros.qos import CONTROL_QOS

UDP_GROUP = '239.74.163.2'   # python-can's default IPv4 group, on loopback here


def _drives_process(crane_counts):
    """Start simulated drives in a second process on udp_multicast (--drives-process)."""
    cmd = [sys.executable, '-m', 'cdpc_ros.drives.simulated', '--interface', 'udp_multicast',
           '--channel', UDP_GROUP, '--counts', *map(str, crane_counts)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    if proc.stdout.readline().strip() != 'ready':
        raise RuntimeError('the simulated drives did not start')
    return proc


def run(rate, seconds, drives_process=False):
    """One run at rate for seconds; returns a dict of measurements."""
    channel = UDP_GROUP if drives_process else f'bench_{int(rate)}'
    interface = 'udp_multicast' if drives_process else 'virtual'
    sim = None
    if drives_process:
        from cdpc_ros.drives.master import DriveConfig
        from cdpc_ros.model import default_crane
        from cdpc_ros.model.kinematics import inverse_kinematics

        q0 = inverse_kinematics(default_crane(), (0.0, 1.4), 0.0, 2.4).motor_angles
        sim = _drives_process([DriveConfig(1, 4096, 10.0, 1, 0, 1.0).to_counts(q) for q in q0])
    sniffer = Sniffer(channel, interface)
    node = MotorBridgeNode(parameter_overrides=[
        Parameter('can.interface', value=interface), Parameter('can.channel', value=channel),
        Parameter('simulate_drives', value=not drives_process),
        Parameter('control_rate', value=rate)])
    client = rclpy.create_node(f'bench_commander_{int(rate)}')
    pub = client.create_publisher(JointState, 'cdpc/motor_commands', CONTROL_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(client)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        from rclpy.lifecycle import TransitionCallbackReturn as R

        if node.trigger_configure() != R.SUCCESS or node.trigger_activate() != R.SUCCESS:
            raise RuntimeError(f'bridge did not come up: {node.reason}')
        cfg = node.configs
        q0 = np.array([c.to_rad(node.drives.snapshot()[c.node_id].position) for c in cfg])
        sent = {}                        # target counts of drive 1 -> publish time
        period = 1.0 / rate
        n = int(seconds * rate)
        sync0 = len([1 for _, m in sniffer.frames if m.arbitration_id == 0x80])
        tpdo0 = {nid: node.sim[nid].syncs for nid in node.sim.drives} if node.sim else {}
        cpu0, wall0 = time.process_time(), time.monotonic()
        deadline = time.monotonic()
        for k in range(n):
            q = q0 + 0.5 * k * period * np.array([1.0, -1.0, 0.5])   # 0.5 rad/s: new targets
            now = time.monotonic()
            sent[cfg[0].to_counts(q[0])] = now
            pub.publish(joint_state(client.get_clock().now().to_msg(), WINCH_NAMES, q))
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        time.sleep(1.0)   # frames still queued in the receive threads arrive
        frames = [(t, m.arbitration_id, bytes(m.data)) for t, m in list(sniffer.frames)]
        syncs = len([f for f in frames if f[1] == 0x80]) - sync0
        latencies = []
        seen = set()
        for t, cob, data in frames:
            if cob == 0x200 + cfg[0].node_id:
                target = struct.unpack_from('<Hi', data)[1]
                if target in sent and target not in seen:
                    seen.add(target)
                    latencies.append(t - sent[target])
        tpdo_frames = sum(1 for _, cob, _ in frames
                          if 0x181 <= cob <= 0x1FF or 0x281 <= cob <= 0x2FF)
        rpdo_frames = sum(1 for _, cob, _ in frames if 0x201 <= cob <= 0x27F)
        drive_syncs = {nid: node.sim[nid].syncs - tpdo0[nid] for nid in node.sim.drives} \
            if node.sim else {}
        mode = node.mode
        node.trigger_deactivate()
        node.trigger_cleanup()
    finally:
        executor.shutdown()
        spin.join(timeout=5)
        node.destroy_node()
        client.destroy_node()
        sniffer.close()
        if sim is not None:
            sim.terminate()
            sim.wait(timeout=10)
    lat = np.array(latencies) * 1e3
    return {'rate': rate, 'syncs': syncs, 'rpdo': rpdo_frames, 'tpdo': tpdo_frames,
            'drive_syncs': drive_syncs, 'commands': n, 'followed': len(seen),
            'latency_p50': float(np.median(lat)), 'latency_p99': float(np.percentile(lat, 99)),
            'cpu': cpu, 'mode': mode}


def main(argv=None):
    """Run at 200 and 500 Hz and print the table."""
    p = argparse.ArgumentParser()
    p.add_argument('--quick', action='store_true')
    p.add_argument('--drives-process', action='store_true',
                   help='simulated drives in a second process over udp_multicast')
    args = p.parse_args(argv)
    rclpy.init()
    try:
        results = [run(rate, 5.0 if args.quick else 60.0, args.drives_process)
                   for rate in (200.0, 500.0)]
    finally:
        rclpy.try_shutdown()
    where = 'udp_multicast, drives in a second process' if args.drives_process else \
        'the virtual bus, drives in this process'
    print(f'\n== motor bridge on {where} (bench/bridge_bench.py) ==')
    who = 'bridge and commander' if args.drives_process else \
        'bridge, three simulated drives, commander'
    for r in results:
        per_sync_rx = r['tpdo'] / max(r['syncs'], 1)
        lost = sum(max(0, r['syncs'] - s) for s in r['drive_syncs'].values()) \
            if r['drive_syncs'] else 'n/a (drives in another process)'
        print(f"{r['rate']:4.0f} Hz: {r['syncs']} SYNC, {r['rpdo']} RPDO and {r['tpdo']} TPDO "
              f'frames ({per_sync_rx:.2f} TPDO per SYNC, 6 expected), SYNCs not seen by a drive '
              f"{lost}; commands {r['commands']}, distinct targets on the bus {r['followed']}; "
              f"command-to-RPDO latency p50 {r['latency_p50']:.3f} ms p99 "
              f"{r['latency_p99']:.3f} ms (one period {1e3 / r['rate']:.1f} ms"
              + ('; goal p99 <= 2 ms' if r['rate'] == 500 else '') + f"); process CPU "
              f"{100 * r['cpu']:.0f} % of a core ({who}); "
              f"bridge state {r['mode']}")


if __name__ == '__main__':
    main()
