# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The MuJoCo plant's real-time factor: crane seconds per wall-clock second, on one core.

``python -m bench.plant_bench [--quick]``. Three figures, each a pick-and-place-like motion of
the winches (a 2 cm/s haul on every cable, then back), 5 kg on the hook:

- ``bare MuJoCo``: mj_step alone at the plant's timestep, the rest lengths held (the baseline
  measured in the same run);
- ``plant``: the simulated crane's advance, the rest lengths ramped at every timestep (what the
  real-time plant runs);
- ``drives + loop``: the simulated crane in lockstep behind its three simulated drives on an
  ``inline`` CAN bus (python-can's virtual bus, received in the sender's thread), driven by the
  bridge's master (WinchDrives: RPDOs, SYNC, TPDOs, heartbeats) as fast as it answers: plant,
  drives and protocol together;
- ``simulated crane process, real time (CPU)``: ``python -m cdpc_ros.sim.process`` as make demo
  runs it (real-time thread, udp_multicast), driven at 200 Hz by a master in this process: wall
  seconds per CPU second of that process, i.e. how many such cranes one core carries; and the
  same with its ROS instruments publishing at 100 Hz.

The goal: a real-time factor of at least 20 with the drives and the loop running.
"""

import argparse
import gc
import os
import signal
import subprocess
import sys
import time


from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim.crane import lockstep_with_master, read_drives_yaml
from cdpc_ros.sim.plant import Plant
from cdpc_ros.sim.plant_model import PlantConfig

GOAL = 20.0


def _plant(cfg, crane, mass=5.0):
    ik = inverse_kinematics(crane, (0.0, 1.2), mass, 2.4, 'exact')
    p = Plant(cfg, mass, (ik.p[0], ik.p[1], ik.theta, ik.hoist_length))
    p.set_payouts(ik.unstretched)
    p.settle()
    return p, ik.unstretched


def bare(cfg, crane, seconds):
    """mj_step alone (rest lengths held): crane seconds per wall second."""
    p, _ = _plant(cfg, crane)
    n = int(seconds / cfg.timestep)
    t0 = time.perf_counter()
    p.mujoco.mj_step(p.model, p.data, nstep=n)
    return seconds / (time.perf_counter() - t0)


def ramped(cfg, crane, seconds, cycle=0.005):
    """SimulatedCrane.advance's ramp, one CSP cycle at a time."""
    from cdpc_ros.sim import crane as sim_crane

    p, rest = _plant(cfg, crane)
    holder = sim_crane.SimulatedCrane.__new__(sim_crane.SimulatedCrane)
    holder.plant, holder.steps = p, 0
    cycles = int(seconds / cycle)
    t0 = time.perf_counter()
    for k in range(cycles):
        haul = 0.02 * cycle * (k if k < cycles // 2 else cycles - k)
        sim_crane.SimulatedCrane.advance(holder, rest - haul, cycle)
    return seconds / (time.perf_counter() - t0)


def lockstep(cfg, crane, seconds):
    """Run the simulated crane in lockstep, driven by the master over a virtual bus."""
    from cdpc_ros.canopen_master import cia402 as c

    configs = read_drives_yaml(config_path('drives.yaml'))
    channel = f'cdpc_plant_bench_{time.monotonic_ns()}'
    with lockstep_with_master(cfg, configs, channel) as (sim, master, held):
        targets = dict(held)
        cycles = int(seconds * 200)
        step = [round(0.02 / r * cfg_.counts_per_rad / 200)
                for cfg_, r in zip(configs, crane.winch_radius)]
        t0 = time.perf_counter()
        start = sim.steps
        for k in range(cycles):
            sign = -1 if k < cycles // 2 else 1
            targets = {cfg_.node_id: targets[cfg_.node_id] + sign * s
                       for cfg_, s in zip(configs, step)}
            master.heartbeat()
            master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in targets}, targets)
            deadline = time.perf_counter() + 1.0
            while sim.steps < start + k + 1 and time.perf_counter() < deadline:
                time.sleep(0)
        wall = time.perf_counter() - t0
        done = (sim.steps - start) * 0.005
        return done / wall


def _cpu_seconds(pid):
    """User + system CPU time of a process so far (s), from /proc/<pid>/stat."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def realtime(cfg, crane, seconds, ros=False):
    """Drive the simulated hardware as make demo runs it, in real time; return its CPU share.

    ``python -m cdpc_ros.sim.process`` (plant, drives, real-time thread; with ``ros`` the
    measuring instruments at 100 Hz) on udp_multicast, driven by the bridge's master from this
    process at 200 Hz for ``seconds``. Returns crane seconds per CPU second of that process: how
    many such cranes one core carries in real time.
    """
    from cdpc_ros.canopen_master import cia402 as c
    from cdpc_ros.canopen_master.config import MasterConfig
    from cdpc_ros.canopen_master.master import WinchDrives

    configs = read_drives_yaml(config_path('drives.yaml'))
    channel = f'239.74.163.9:{45000 + os.getpid() % 5000}'
    cmd = [sys.executable, '-m', 'cdpc_ros.sim.process', '--interface', 'udp_multicast',
           '--channel', channel, '--home', '0.0', '1.2', '2.4', '--payload-mass', '5.0',
           '--realtime-priority', '0'] + (['--ros'] if ros else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    master = WinchDrives(configs, MasterConfig(interface='udp_multicast', channel=channel,
                                               rate=200.0, boot_timeout=5.0))
    try:
        if proc.stdout.readline().strip() != 'ready':
            raise RuntimeError('the simulated crane did not start')
        master.open()
        master.wait_for_drives()
        master.configure()
        targets = dict(master.enable())
        cycles = int(seconds * 200)
        step = [round(0.02 / r * cfg_.counts_per_rad / 200)
                for cfg_, r in zip(configs, crane.winch_radius)]
        cpu0, t0 = _cpu_seconds(proc.pid), time.monotonic()
        for k in range(cycles):
            sign = -1 if k < cycles // 2 else 1
            targets = {cfg_.node_id: targets[cfg_.node_id] + sign * s
                       for cfg_, s in zip(configs, step)}
            master.heartbeat()
            with master.bus_lock:
                master.send_cycle({nid: c.CW_ENABLE_OPERATION for nid in targets}, targets)
            time.sleep(max(0.0, t0 + (k + 1) / 200 - time.monotonic()))
        wall, cpu = time.monotonic() - t0, _cpu_seconds(proc.pid) - cpu0
        if master.check(enabled=True):
            raise RuntimeError(f'the drives faulted: {master.check(enabled=True)}')
        return wall / cpu
    finally:
        master.goodbye()
        master.close()
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)


def main(argv=None):
    """Print the real-time factors and their ratio to the bare baseline and to the goal."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    seconds = 2.0 if args.quick else 10.0
    crane = default_crane()
    cfg = PlantConfig.from_yaml(config_path('crane.yaml'))
    runs = [('bare MuJoCo (rest lengths held)', lambda: bare(cfg, crane, seconds)),
            ('plant (rest lengths ramped per step)', lambda: ramped(cfg, crane, seconds)),
            ('drives + loop (lockstep, inline bus)', lambda: lockstep(cfg, crane, seconds / 2)),
            ('simulated crane process, real time (CPU)',
             lambda: realtime(cfg, crane, seconds / 2)),
            ('the same with its ROS instruments',
             lambda: realtime(cfg, crane, seconds / 2, ros=True))]
    rows = []
    for name, run in runs:
        gc.collect()        # each from a clean heap: a plant left over slows the next by a third
        rows.append((name, run()))
    base = rows[0][1]
    print(f'\nplant_bench: crane seconds per wall second over {seconds:g} s of crane time '
          f'(timestep {cfg.timestep * 1e3:g} ms)')
    print(f'{"":40} | {"RTF":>7} | {"vs bare":>7} | {"vs goal " + str(int(GOAL)):>10}')
    for name, rtf in rows:
        print(f'{name:40} | {rtf:7.1f} | {rtf / base:7.2f} | {rtf / GOAL:10.2f}')
    return rows


if __name__ == '__main__':
    main()
