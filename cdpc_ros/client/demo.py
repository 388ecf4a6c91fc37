# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""make demo: the whole crane in simulation, measured on the plant.

Every part runs as its own process, as on a Jazzy PC: the simulated hardware (three CiA 402 drives
and the MuJoCo plant, ``simulated_crane``, on a udp_multicast CAN bus), the motor bridge driving it
over that bus, the kinematics and statics nodes, and a bag recorder. Through the commander
(cdpc_ros.client.commander) the demo brings the bridge up through its lifecycle, then runs one
pick-and-place per (compensation, shaping, mass), and reads the bag back
(cdpc_ros.client.bag_analysis): the payload's error at the place point and its residual sway over
the place dwell as the plant measured them, the controller's own estimate beside them, tensions,
inclination, timing, and (a sniffer process on the CAN bus) the SYNCs at which the drives'
targets were off the planned trajectory.
"""

import argparse
import json
import math
import os
import sys
import time

STAGES = []


class StageError(RuntimeError):
    """A stage of the demo failed; the message says what was seen."""


def stage(text):
    """Print and remember the stage that runs now."""
    STAGES.append(text)
    print(f'[demo] {text} ...', flush=True)


def parse(argv=None):
    """Parse the command line."""
    p = argparse.ArgumentParser(description='The crane in simulation: pick-and-place cycles '
                                'measured on the plant.')
    p.add_argument('--out', default='out/demo', help='folder for the bag, plots and logs')
    p.add_argument('--pick', type=float, nargs=2, default=[-0.5, 0.6])
    p.add_argument('--place', type=float, nargs=2, default=[0.45, 0.9])
    p.add_argument('--masses', type=float, nargs='+', default=[5.0], help='payload masses (kg)')
    p.add_argument('--runs', nargs='+', default=['exact:zv', 'icr:zv', 'none:zv', 'exact:none'],
                   help='compensation:sway_shaping of each run')
    p.add_argument('--rate', type=float, default=None,
                   help='control rate (Hz); default control_rate of config/drives_sim.yaml')
    p.add_argument('--channel', default=None, help='udp_multicast CAN channel (group:port)')
    p.add_argument('--json', help='also write the results here')
    p.add_argument('--freeze-planner', type=float, nargs=2, default=None,
                   metavar=('AT', 'FOR'),
                   help='stop the kinematics node (SIGSTOP) AT s into each pick-and-place, FOR '
                   's, then let it go on (SIGCONT): the bridge plays the trajectory it has')
    p.add_argument('--true-crane', type=int, default=None, metavar='SEED',
                   help='simulate a true crane drawn from SEED (python -m cdpc_ros.sim.true_crane)'
                   ', the nodes on the nominal crane.yaml: the payload lands off by the model '
                   'error')
    p.add_argument('--live', type=int, nargs='?', const=8765, default=None, metavar='PORT',
                   help='serve the crane live to the Foxglove app on PORT (default 8765; '
                   'cdpc_live) and keep the crane up after the runs until Ctrl-C')
    args = p.parse_args(argv)
    args.runs = [tuple(r.split(':')) if ':' in r else (r, 'zv') for r in args.runs]
    if args.rate is None:
        from cdpc_ros.paths import simulation_rate

        args.rate = simulation_rate()
    if args.channel is None:   # one bus per ROS domain: demos in different domains do not mix
        args.channel = f'239.74.163.2:{43113 + int(os.environ.get("ROS_DOMAIN_ID", "0"))}'
    return args


#: SCHED_FIFO priority of the demo's bag recorder (0: normal scheduling).
RECORDER_PRIORITY = 45


def start(args, out):
    """Start every process; returns them (the sniffer and the recorder first: stopped last)."""
    from cdpc_ros.client.launching import NodeProcess
    from cdpc_ros.client.sniffer import BusSniffer
    from cdpc_ros.paths import config_path

    logs = os.path.join(out, 'logs')
    os.makedirs(logs, exist_ok=True)
    bag = os.path.join(out, 'bag')
    if os.path.exists(bag):
        import shutil

        shutil.rmtree(bag)
    crane = config_path('crane.yaml')
    rate = ['-p', f'control_rate:={args.rate}']
    from cdpc_ros.canopen_master.config import read_drives_yaml

    ids = [c.node_id for c in read_drives_yaml(config_path('drives_sim.yaml'))]
    plant = ['--ros', '--channel', args.channel]
    if args.true_crane is not None:
        import subprocess
        import sys

        pair = subprocess.run([sys.executable, '-m', 'cdpc_ros.sim.true_crane', '--seed',
                               str(args.true_crane), '--out', os.path.join(out, 'true_crane')],
                              check=True, capture_output=True, text=True).stdout.split()
        plant += ['--crane', pair[0], '--drives', pair[1]]
    live = [] if args.live is None else [
        NodeProcess('cdpc_live', None, [], log_dir=logs, args=['--port', str(args.live)])]
    return bag, [
        BusSniffer(args.channel, os.path.join(out, 'bus.txt'), ids), *live,
        # SCHED_FIFO 45, below the nodes' 50 and the simulated hardware's 54: at normal
        # priority the busy machine starves it of whole runs of the plant's measurements
        NodeProcess('bag_recorder', None,
                    ['-p', f'output:={bag}',
                     '-p', "topics:=['/cdpc/*', '/diagnostics', '/tf', '/tf_static']"],
                    log_dir=logs, realtime_priority=RECORDER_PRIORITY),
        NodeProcess('simulated_crane', None, [], log_dir=logs, args=plant),
        NodeProcess('statics_node', crane, [], log_dir=logs),
        NodeProcess('kinematics_node', crane, rate + [
            '-p', f'monitor_decimation:={max(1, round(args.rate / 50))}'], log_dir=logs),
        NodeProcess('motor_bridge_node', crane, [
            '--params-file', config_path('drives_sim.yaml'),
            '-p', f'can.channel:={args.channel}'] + rate, log_dir=logs),
    ]


def hold_open(procs):
    """Keep every process up (the live view) until Ctrl-C or one of them ends."""
    print('[demo] the runs are done; the crane and the live view stay up: Ctrl-C ends them',
          flush=True)
    try:
        while all(p.alive() for p in procs):
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass


def stop(procs):
    """Stop every process (the recorder last); their exit codes by name."""
    return {p.name: p.stop() for p in reversed(procs)}


def check_alive(procs):
    """Fail if a process has exited."""
    for p in procs:
        if not p.alive():
            raise StageError(f'{p.name} exited with {p.proc.returncode}; its log {p.log_path} '
                             f'ends:\n{p.output()[-1500:]}')


def steady(crane):
    """Still the simulated payload before a run: the plant's swing is undamped.

    A swing one run leaves (an unshaped run leaves about 80 mm) would otherwise last into every
    later run and add to its sway at the place. Returns the simulated crane's message.
    """
    from std_srvs.srv import Trigger

    res = crane.call_service(Trigger, 'cdpc_plant/steady_payload', Trigger.Request())
    if not res.success:
        raise StageError(f'cdpc_plant/steady_payload: {res.message}')
    crane.spin_for(0.2)
    return res.message


def freeze(pid, seconds):
    """Stop a process (SIGSTOP) for ``seconds``, then continue it; returns how long it was."""
    import signal

    os.kill(pid, signal.SIGSTOP)
    t0 = time.monotonic()
    try:
        time.sleep(seconds)      # nothing of ours spins meanwhile: the frozen node is the point
    finally:
        os.kill(pid, signal.SIGCONT)
    return time.monotonic() - t0


def sim_timing(crane):
    """Return how late the simulated crane ran since the last call (cdpc_plant/timing)."""
    from std_srvs.srv import Trigger

    res = crane.call_service(Trigger, 'cdpc_plant/timing', Trigger.Request())
    if not res.success:
        raise StageError(f'cdpc_plant/timing: {res.message}')
    return json.loads(res.message)


def one_run(crane, procs, args, mode, shaping, mass):
    """One pick-and-place; returns its description and time window (wall clock, for the bag)."""
    tolerance = 0.05 if mode == 'none' else 0.002   # uncompensated: about a centimetre off
    results = crane.set_node_parameters('kinematics', compensation=mode, sway_shaping=shaping,
                                        goal_tolerance=tolerance)
    if not all(r.successful for r in results):
        raise StageError(f'cannot set {mode}, {shaping}: {[r.reason for r in results]}')
    pick, place = args.pick, args.place
    if not crane.move_to(pick[0], pick[1] + 0.3):
        raise StageError('the move to the start was refused (see the kinematics log)')
    result = crane.wait_until_done(60.0)
    check_alive(procs)
    if not result.success:
        raise StageError(f'move to the start {result.status.value}: {result.message}')
    steady(crane)
    sim_timing(crane)        # from here on: this run's
    wall0 = time.time()
    if not crane.pick_and_place(pick, place, mass):
        raise StageError(f'pick_and_place refused ({mode}, {shaping}, {mass} kg)')
    frozen = None
    if args.freeze_planner:
        at, seconds = args.freeze_planner
        kinematics = next(p for p in procs if getattr(p, 'name', '') == 'kinematics_node')
        crane.spin_for(at)
        frozen = freeze(kinematics.proc.pid, seconds)
    result = crane.wait_until_done(120.0)
    check_alive(procs)
    if not result.success:
        raise StageError(f'pick_and_place ({mode}, {shaping}) {result.status.value}: '
                         f'{result.message}')
    crane.spin_for(0.3)
    window = (wall0, time.time())
    return {'mode': mode, 'shaping': shaping, 'mass_kg': mass, 'cycle_s': result.duration,
            'goal_error_mm': result.error * 1e3, 'window': window, 'sim': sim_timing(crane),
            'frozen_s': frozen}


def bridge_statistics(crane):
    """Read the bridge's cycles and catch-up figures from its /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray

    seen = {}

    def on(msg):
        for s in msg.status:
            if s.name == 'motor_bridge: bridge':
                seen.update({kv.key: kv.value for kv in s.values})
    sub = crane.create_subscription(DiagnosticArray, '/diagnostics', on, 10)
    crane.spin_until(lambda: 'cycles' in seen, 3.0)
    crane.destroy_subscription(sub)
    return {'cycles': int(seen.get('cycles', 0)),
            'catch_up_cycles': int(seen.get('catch_up_cycles', 0)),
            'max_lag_rad': float(seen.get('max_lag_rad', 'nan'))}


def scenario(args, procs):
    """Bring the crane up and run every pick-and-place; returns (runs, bridge statistics)."""
    import rclpy

    from cdpc_ros.client.commander import CraneCommander

    rclpy.init()
    crane = CraneCommander('cdpc_demo')
    try:
        stage('motor bridge: configure and activate through its lifecycle')
        if not crane.wait_until_ready(60.0):
            check_alive(procs)
            raise StageError('the kinematics node did not come up within 60 s')
        for transition in ('configure', 'activate'):
            if not crane.bridge_transition(transition):
                raise StageError(f'motor_bridge {transition} failed:\n'
                                 f'{procs[-1].output()[-1200:]}')
        if not crane.wait_for_state(('idle',), 20.0, 'measured'):
            raise StageError('the kinematics node did not start from the measured winch angles')
        runs = []
        for mass in args.masses:
            for mode, shaping in args.runs:
                stage(f'pick-and-place of {mass:g} kg from {tuple(args.pick)} to '
                      f'{tuple(args.place)}, compensation {mode}, shaping {shaping}')
                runs.append(one_run(crane, procs, args, mode, shaping, mass))
        return runs, bridge_statistics(crane)
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()


def print_table(results, bridge, bag, counts, pngs, elapsed):
    """Print the results as docs/results.md shows them."""
    print('\n[demo] results: the plant measured (cdpc/payload_measured); the controller\'s own '
          'estimate (forward model of the measured winch angles) beside it')
    head = (f'{"compensation":>12} | {"shaping":>7} | {"mass":>5} | {"plant error":>11} | '
            f'{"estimate":>9} | {"sway p-p":>9} | {"max tension":>11} | {"min margin":>10} | '
            f'{"parasitic":>9} | {"cycle":>6} | {"period p50/p99":>14} | {"held back":>9} | '
            f'{"sim late":>8}')
    print(head)
    print('-' * len(head))
    for r in results:
        print(f'{r["mode"]:>12} | {r["shaping"]:>7} | {r["mass_kg"]:3.0f} kg | '
              f'{r["plant_error_at_place_mm"]:8.3f} mm | {r["estimate_error_at_place_mm"]:6.3f}'
              f' mm | {r["residual_sway_mm"]:6.3f} mm | {r["max_tension_N"]:9.1f} N | '
              f'{r["min_margin_N"]:8.1f} N | {r["max_parasitic_deg"]:5.3f} deg | '
              f'{r["cycle_s"]:4.1f} s | {r["period_ms_median"]:5.2f}/{r["period_ms_p99"]:5.2f} '
              f'ms | {r["held_back_cycles"]:9d} | {r["sim"]["syncs_late"]:3d}/'
              f'{r["sim"]["advances_late"]:<4d}')
    held = sum(r['held_back_cycles'] for r in results)
    played = sum(r['played_cycles'] for r in results)
    late = sum(r['late_syncs'] for r in results)
    print(f'\n[demo] CAN bus: the drives\' targets off the planned trajectory at {held} of '
          f'{played} SYNCs of the pick-and-places (held back: more than 1e-4 rad from its '
          f'sample); {late} SYNCs sent more than 3/4 of a cycle late; the bridge ran '
          f'{bridge["cycles"]} SYNC cycles; the sniffer lost {bridge["sniffer_frames_lost"]} '
          'frames (a full socket buffer)')
    frozen = [r['frozen_s'] for r in results if r.get('frozen_s')]
    if frozen:
        print(f'[demo] the kinematics node stopped (SIGSTOP) in each pick-and-place for '
              f'{min(frozen):.2f} to {max(frozen):.2f} s while the bridge played its trajectory')
    sims = [r['sim'] for r in results]
    behind = [k for k, x in enumerate(sims, 1) if x['syncs_late'] or x['advances_late']]
    print(f'[demo] simulated crane (sim late): SYNCs handled up to '
          f'{max(x["sync_delay_max_ms"] for x in sims):.2f} ms after they arrived, '
          f'{sum(x["syncs_late"] for x in sims)} more than half a cycle late; plant advances up '
          f'to {max(x["advance_gap_max_ms"] for x in sims):.2f} ms apart, '
          f'{sum(x["advances_late"] for x in sims)} more than a cycle; '
          + (f'the simulation fell behind in run(s) {behind}' if behind
             else 'the simulation kept time in every run'))
    print(f'[demo] bag: {bag} ({sum(counts.values())} messages on {len(counts)} topics)')
    print(f'[demo] plots: {", ".join(pngs)}')
    print(f'[demo] finished in {elapsed:.0f} s')


def main(argv=None):
    """Run the demo; returns the process exit status."""
    args = parse(argv)
    out = os.path.abspath(args.out)
    t0 = time.monotonic()
    procs = []
    try:
        stage('starting the simulated crane (drives and plant), motor bridge, kinematics, '
              'statics and the recorder')
        bag, procs = start(args, out)
        if args.live is not None:
            print(f'[demo] live view: ws://127.0.0.1:{args.live} (the Foxglove app: Open '
                  'connection, Foxglove WebSocket; layout foxglove/cdpc_layout.json)', flush=True)
        runs, bridge = scenario(args, procs)
        if args.live is not None:
            hold_open(procs)
        stage('stopping every process')
        codes = stop(procs)
        bridge['sniffer_frames_lost'] = procs[0].frames_lost()
        bad = {k: v for k, v in codes.items() if v != 0}
        if bad:
            raise StageError(f'processes did not exit cleanly: {bad}')
        stage('reading the bag back and writing the plots')
        from cdpc_ros.client.bag_analysis import run_metrics
        from cdpc_ros.paths import default_crane
        from cdpc_ros.client.live import render_bag
        from cdpc_ros.client.plots import plot_run, plot_workspace, read_bag

        from cdpc_ros.canopen_master.config import read_drives_yaml
        from cdpc_ros.client.sniffer import read_frames
        from cdpc_ros.paths import config_path

        crane = default_crane()
        data = read_bag(bag)
        counts = {t: len(m) for t, m in data.items()}
        bus = (read_frames(procs[0].path), read_drives_yaml(config_path('drives_sim.yaml')),
               1.0 / args.rate)
        results = [run_metrics(crane, data, r, args.place, bus) for r in runs]
        pngs = [plot_run(bag, os.path.join(out, 'run.png'), crane),
                plot_workspace(crane, [crane.mass, crane.mass + max(args.masses),
                                       crane.mass + crane.max_payload],
                               os.path.join(out, 'workspace.png'), resolution=0.03),
                render_bag(bag, os.path.join(out, 'scene.png'), crane)]
    except (StageError, TimeoutError, ValueError, OSError) as err:
        print(f'[demo] FAILED at stage "{STAGES[-1] if STAGES else "start"}": {err}',
              file=sys.stderr, flush=True)
        stop(procs)
        return 1
    elapsed = time.monotonic() - t0
    print_table(results, bridge, bag, counts, pngs, elapsed)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'results': results, 'bag': bag, 'bag_counts': counts, 'plots': pngs,
                       'elapsed_s': elapsed, 'bridge': bridge, 'channel': args.channel}, f,
                      indent=2, default=lambda x: None if isinstance(x, float)
                      and math.isnan(x) else str(x))
    return 0


if __name__ == '__main__':
    sys.exit(main())
