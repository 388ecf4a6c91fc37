# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""make demo: the whole crane in simulation, recorded, measured and plotted.

Starts the installed executables as separate processes (statics, kinematics, motor bridge on the
mock CAN backend with simulated CiA 402 drives, bag recorder), brings the bridge to active through
its lifecycle services, runs a pick-and-place of a 5 kg payload once per compensation mode (exact,
icr, none), then stops everything, reads the bag back, writes the plots and prints the results.
``python -m cdpc_ros.demo --help`` lists the options; exit status 1 names the failing stage.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

STAGES = []


class StageError(RuntimeError):
    """A demo stage failed."""


def stage(name):
    """Print a progress line for a stage and remember it (for the failure message)."""
    STAGES.append(name)
    print(f'[demo] {name} ...', flush=True)


def _pose_errors(crane, q, mass, place):
    from .model.kinematics import forward_kinematics

    fk = forward_kinematics(crane, q, mass)
    return fk, float(np.linalg.norm(fk.end_effector - np.asarray(place)))


class Demo:
    """The client side of the demo: one rclpy node talking to the three crane nodes."""

    def __init__(self, args):
        import rclpy

        from .paths import default_crane

        self.args = args
        self.crane = default_crane()
        self.out = os.path.abspath(args.out)
        os.makedirs(self.out, exist_ok=True)
        self.bag = os.path.join(self.out, 'bag')
        self.procs = []
        rclpy.init()
        self.node = rclpy.create_node('cdpc_demo')
        self.winch = []
        self.status = None
        self.bridge = None        # latest 'motor_bridge: bridge' DiagnosticStatus
        self._subscribe()

    def _subscribe(self):
        from cdpc_interfaces.msg import MotionStatus
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from .qos import LATCHED_QOS

        # only the latest winch state: the run is analysed from the bag afterwards
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        n = self.node
        n.create_subscription(JointState, 'cdpc/winch_states',
                              lambda m: setattr(self, 'winch', [m]), latest)
        n.create_subscription(MotionStatus, 'cdpc/motion_status',
                              lambda m: setattr(self, 'status', m), LATCHED_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _on_diagnostics(self, msg):
        for s in msg.status:
            if s.name == 'motor_bridge: bridge':
                self.bridge = s

    def check_bridge(self, when):
        """Fail unless the bridge follows commands (not halted, not quick-stopped)."""
        self._settle(0.6)   # a fresh diagnostics message (2 Hz)
        if self.bridge is None or not self.bridge.message.startswith('run'):
            msg = self.bridge.message if self.bridge is not None else 'no diagnostics'
            raise StageError(f'the motor bridge is not following commands {when}: {msg}')

    def bridge_stats(self):
        """Return the bridge's SYNC cycles, the ones that caught up a command, the largest lag."""
        values = {kv.key: kv.value for kv in self.bridge.values} if self.bridge else {}
        return {'cycles': int(values.get('cycles', 0)),
                'catch_up_cycles': int(values.get('catch_up_cycles', 0)),
                'max_lag_rad': float(values.get('max_lag_rad', 0.0))}

    # -- processes ----------------------------------------------------------------------------
    def start(self):
        from .launching import NodeProcess
        from .paths import config_path as default_config_path

        crane_yaml = default_config_path()
        drives_yaml = default_config_path('drives.yaml')
        logs = os.path.join(self.out, 'logs')
        os.makedirs(logs, exist_ok=True)
        if os.path.exists(self.bag):
            import shutil

            shutil.rmtree(self.bag)
        self.procs.append(NodeProcess('bag_recorder', None, [
            '-p', f'output:={self.bag}', '-p', "topics:=['/cdpc/*', '/diagnostics']"],
            log_dir=logs))
        self.procs.append(NodeProcess('statics_node', crane_yaml, [], log_dir=logs))
        # node-specific entries beat -p (wildcard) overrides: the demo's rate goes in a file
        rate_yaml = os.path.join(self.out, 'demo_rate.yaml')
        with open(rate_yaml, 'w', encoding='utf-8') as f:
            for name in ('kinematics', 'motor_bridge'):
                f.write(f'{name}:\n  ros__parameters:\n    control_rate: {self.args.rate}\n')
            # monitors (lengths, pose, target, estimate) at 50 Hz: room on a 2-core machine
            f.write(f'kinematics:\n  ros__parameters:\n    monitor_decimation: '
                    f'{max(1, round(self.args.rate / 50))}\n')
        self.procs.append(NodeProcess('kinematics_node', crane_yaml, [
            '--params-file', rate_yaml], log_dir=logs))
        self.procs.append(NodeProcess('motor_bridge_node', crane_yaml, [
            '--params-file', drives_yaml, '--params-file', default_config_path('drives_sim.yaml'),
            '--params-file', rate_yaml], log_dir=logs))

    def check_alive(self):
        for p in self.procs:
            if not p.alive():
                raise StageError(f'{p.name} exited with {p.proc.returncode}; its log '
                                 f'{p.log_path} ends:\n{p.output()[-1500:]}')

    def stop(self):
        codes = {}
        for p in reversed(self.procs):   # the recorder last: it sees everything
            codes[p.name] = p.stop()
        return codes

    # -- ROS calls ----------------------------------------------------------------------------
    def call(self, kind, name, request, timeout=20.0):
        from .launching import call

        client = self.node.create_client(kind, name)
        try:
            return call(self.node, client, request, timeout)
        finally:
            self.node.destroy_client(client)

    def spin_until(self, predicate, timeout, what):
        from .launching import spin_until

        if not spin_until(self.node, lambda: predicate() or self._dead(), timeout):
            self.check_alive()
            raise StageError(f'timed out after {timeout:.0f} s waiting for {what}')
        self.check_alive()

    def _dead(self):
        return any(not p.alive() for p in self.procs)

    def lifecycle(self, transition):
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        ids = {'configure': Transition.TRANSITION_CONFIGURE,
               'activate': Transition.TRANSITION_ACTIVATE}
        res = self.call(ChangeState, 'motor_bridge/change_state',
                        ChangeState.Request(transition=Transition(id=ids[transition])))
        if not res.success:
            raise StageError(f'motor_bridge {transition} failed (see '
                             f'{self.procs[-1].log_path}):\n{self.procs[-1].output()[-800:]}')

    def set_compensation(self, mode):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        # without compensation the payload ends about a centimetre off: a wider goal tolerance
        tolerance = 0.05 if mode == 'none' else 0.002
        params = [Parameter(name='compensation', value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=mode)),
            Parameter(name='goal_tolerance', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=tolerance))]
        res = self.call(SetParameters, 'kinematics/set_parameters',
                        SetParameters.Request(parameters=params))
        if not all(r.successful for r in res.results):
            raise StageError(f'cannot set compensation {mode}: {res.results}')

    def wait_done(self, goal, timeout):
        self.spin_until(lambda: self.status is not None and self.status.state == 'moving',
                        5.0, f'{goal} to start')
        self.spin_until(lambda: self.status.state in ('idle', 'aborted'), timeout,
                        f'{goal} to finish')
        if self.status.state == 'aborted':
            raise StageError(f'{goal} aborted: {self.status.detail}')

    def measured_angles(self):
        from .conversions import joint_positions, WINCH_NAMES

        if not self.winch:
            raise StageError('no winch state received from the motor bridge')
        return joint_positions(self.winch[-1], WINCH_NAMES)

    # -- the scenario -------------------------------------------------------------------------
    def run_mode(self, mode):
        """One pick-and-place; returns its time window (wall clock) for the bag analysis."""
        from cdpc_interfaces.srv import MoveTo, PickAndPlace
        from geometry_msgs.msg import Point

        a = self.args
        self.set_compensation(mode)
        start = MoveTo.Request(target=Point(x=a.pick[0], y=a.pick[1] + 0.3), payload_mass=0.0,
                               platform_height=math.nan)
        res = self.call(MoveTo, 'cdpc/move_to', start)
        if not res.accepted:
            raise StageError(f'move to the start refused: {res.message}')
        self.wait_done('move to the start', res.duration + 20)
        req = PickAndPlace.Request(pick=Point(x=a.pick[0], y=a.pick[1]),
                                   place=Point(x=a.place[0], y=a.place[1]),
                                   payload_mass=a.mass, clearance=0.0)
        res = self.call(PickAndPlace, 'cdpc/pick_and_place', req)
        if not res.accepted:
            raise StageError(f'pick_and_place refused ({mode}): {res.message}')
        t0, wall0 = time.monotonic(), time.time()
        self.wait_done(f'pick_and_place ({mode})', res.duration + 30)
        self._settle(0.4)
        cycle = time.monotonic() - t0
        self.check_bridge(f'after the {mode} run')
        _, err = _pose_errors(self.crane, self.measured_angles(), a.mass, a.place)
        if err > 0.05:
            raise StageError(f'the payload ended {err * 1e3:.1f} mm from the place point: the '
                             'drives did not follow the commands')
        return {'mode': mode, 'window': (wall0, time.time()), 'cycle_s': cycle,
                'planned_s': res.duration}

    def _settle(self, seconds):
        from .launching import spin_until

        spin_until(self.node, lambda: False, seconds)


def run_metrics(crane, bag, run, mass, place):
    """Metrics of one run from the bag: final error, tensions, margin, inclination, periods."""
    from .conversions import joint_positions, WINCH_NAMES
    from .model.inclination import inclination
    from .model.kinematics import forward_kinematics
    from .model.statics import tension_margin

    lo, hi = run['window']
    states = [(t, m) for t, m in bag.get('/cdpc/winch_states', []) if lo <= t <= hi]
    masses = bag.get('/cdpc/payload_mass', [])
    if not states:
        raise StageError(f'the bag holds no winch state of the {run["mode"]} run')

    def mass_at(t):
        current = 0.0
        for tm, m in masses:
            if tm > t:
                break
            current = m.data
        return current

    fk, err = _pose_errors(crane, joint_positions(states[-1][1], WINCH_NAMES), mass, place)
    t_max, margin, theta_p, guess = 0.0, math.inf, 0.0, None
    for t, msg in states[::max(1, len(states) // 200)]:
        m = mass_at(t)
        try:
            f = forward_kinematics(crane, joint_positions(msg, WINCH_NAMES), m, guess)
        except ValueError:
            guess = None
            continue
        guess = [*f.p, f.theta, f.drum_angle]
        t_max = max(t_max, float(np.max(f.tensions)))
        margin = min(margin, tension_margin(crane, f.tensions)[0])
        if m > 0:
            try:
                theta_p = max(theta_p, abs(inclination(crane, f.p, m,
                                                       f.hoist_length).theta_parasitic))
            except ValueError:
                pass
    stamps = np.array([c.header.stamp.sec + 1e-9 * c.header.stamp.nanosec
                       for t, c in bag.get('/cdpc/motor_commands', []) if lo <= t <= hi])
    periods = np.diff(stamps) * 1e3 if len(stamps) > 2 else np.array([math.nan])
    return {'mode': run['mode'], 'error_mm': err * 1e3, 'max_tension_N': t_max,
            'min_margin_N': margin, 'max_parasitic_deg': math.degrees(theta_p),
            'cycle_s': run['cycle_s'], 'planned_s': run['planned_s'],
            'period_ms_median': float(np.median(periods)),
            'period_ms_p99': float(np.percentile(periods, 99)),
            'final_theta_deg': math.degrees(fk.theta), 'window': list(run['window'])}


def main(argv=None):
    """Run the demo; returns the process exit status."""
    p = argparse.ArgumentParser(description='Simulated pick-and-place through all three nodes.')
    p.add_argument('--out', default='out/demo', help='folder for the bag, plots and logs')
    p.add_argument('--pick', type=float, nargs=2, default=[-0.5, 0.6])
    p.add_argument('--place', type=float, nargs=2, default=[0.45, 0.9])
    p.add_argument('--mass', type=float, default=5.0, help='payload mass (kg)')
    p.add_argument('--rate', type=float, default=200.0, help='control rate (Hz)')
    p.add_argument('--modes', nargs='+', default=['exact', 'icr', 'none'])
    p.add_argument('--json', help='also write the results here')
    args = p.parse_args(argv)
    t_start = time.monotonic()
    demo = None
    try:
        stage('starting statics, kinematics, motor bridge (simulated drives) and the recorder')
        demo = Demo(args)
        demo.start()
        stage('motor bridge: configure and activate through its lifecycle')
        demo.spin_until(lambda: demo.node.count_subscribers('cdpc/motor_commands') >= 2 and
                        demo.node.count_publishers('cdpc/motion_status') >= 1, 30.0,
                        'the nodes to come up')
        demo.lifecycle('configure')
        demo.lifecycle('activate')
        demo.spin_until(lambda: demo.status is not None and 'measured' in demo.status.detail,
                        15.0, 'the kinematics to start from the measured winch angles')
        demo.check_bridge('after activation')
        runs = []
        for mode in args.modes:
            stage(f'pick-and-place of {args.mass} kg from {tuple(args.pick)} to '
                  f'{tuple(args.place)}, compensation {mode}')
            runs.append(demo.run_mode(mode))
        bridge = demo.bridge_stats()
        stage('stopping every node')
        codes = demo.stop()
        bad = {k: v for k, v in codes.items() if v not in (0, -2)}
        if bad:
            raise StageError(f'nodes did not exit cleanly: {bad}')
        stage('reading the bag back and writing the plots')
        from .plots import plot_run, plot_workspace, read_bag

        bag = read_bag(demo.bag)
        counts = {t: len(m) for t, m in bag.items()}
        results = [run_metrics(demo.crane, bag, r, args.mass, args.place) for r in runs]
        run_png = plot_run(demo.bag, os.path.join(demo.out, 'run.png'), demo.crane)
        ws_png = plot_workspace(demo.crane, [demo.crane.mass, demo.crane.mass + args.mass,
                                             demo.crane.mass + demo.crane.max_payload],
                                os.path.join(demo.out, 'workspace.png'), resolution=0.03)
    except (StageError, TimeoutError, ValueError, OSError) as err:
        print(f'[demo] FAILED at stage "{STAGES[-1] if STAGES else "start"}": {err}',
              file=sys.stderr, flush=True)
        if demo is not None:
            demo.stop()
        return 1
    finally:
        import rclpy

        if demo is not None:
            demo.node.destroy_node()
        rclpy.try_shutdown()
    elapsed = time.monotonic() - t_start
    _print_table(results, counts, demo, run_png, ws_png, elapsed, bridge)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump({'results': results, 'bag': demo.bag, 'bag_counts': counts,
                       'plots': [run_png, ws_png], 'elapsed_s': elapsed, 'bridge': bridge},
                      f, indent=2)
    return 0


def _print_table(results, counts, demo, run_png, ws_png, elapsed, bridge):
    print('\n[demo] results (payload error from the forward model of the measured winch angles)')
    head = (f'{"compensation":>12} | {"error at place":>14} | {"max tension":>11} | '
            f'{"min margin":>10} | {"max parasitic":>13} | {"cycle":>7} | {"period p50/p99":>15}')
    print(head)
    print('-' * len(head))
    for r in results:
        print(f'{r["mode"]:>12} | {r["error_mm"]:11.4f} mm | {r["max_tension_N"]:9.1f} N | '
              f'{r["min_margin_N"]:8.1f} N | {r["max_parasitic_deg"]:9.3f} deg | '
              f'{r["cycle_s"]:5.1f} s | {r["period_ms_median"]:5.2f}/{r["period_ms_p99"]:5.2f} ms')
    print(f'\n[demo] motor bridge: {bridge["catch_up_cycles"]} of {bridge["cycles"]} SYNC cycles '
          f'caught up a trailing command (late or lost commands), largest lag '
          f'{bridge["max_lag_rad"]:.3f} rad')
    print(f'[demo] bag: {demo.bag} ({sum(counts.values())} messages on {len(counts)} topics)')
    print(f'[demo] plots: {run_png}, {ws_png}')
    print(f'[demo] logs: {os.path.join(demo.out, "logs")}')
    print(f'[demo] finished in {elapsed:.0f} s')


if __name__ == '__main__':
    sys.exit(main())
