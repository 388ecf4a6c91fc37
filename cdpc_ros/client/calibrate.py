# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""``ros2 run cdpc_ros calibrate``: drive the crane through a pose set, measure, fit, write.

The crane must be up and ready for goals (the launch, the bridge active). For each pose of
cdpc_ros.calibration.poses.spread it sends an ordinary ``move_to`` (the reference payload mass
and the platform height of the pose), waits for its end, then averages ``cdpc/winch_states``
(angles; efforts over the nominal winch drum radius: the tensions) and the instrument's
``cdpc/payload_observed`` over ``--periods`` whole swing periods of the payload there (the swing
averages out: nothing stills it). Then it fits (cdpc_ros.calibration.fit) and writes, into
``--out``, the calibrated crane and drives files, a report, a residual plot and ``poses.json``
(the measurements; ``--poses FILE`` fits those again without the crane). Before a new reference
mass it asks the operator to hang it (``--no-prompt``: the simulated crane's hook takes the mass
of the goal). Bad data (too few poses, an instrument that never publishes, a fit that fails)
stops it with one line and writes no crane file.
"""

import argparse
import json
import os
import sys
import time

import numpy as np


def parse(argv=None):
    """Parse the command line."""
    from cdpc_ros.paths import config_path

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--out', default='out/calibration')
    p.add_argument('--crane', default=config_path('crane.yaml'), help='the nominal crane file')
    p.add_argument('--drives', default=config_path('drives.yaml'),
                   help='the drives file whose offsets are calibrated')
    p.add_argument('--masses', type=float, nargs='+', default=[0.0, 8.0],
                   help='reference payload masses (kg)')
    p.add_argument('--columns', type=int, default=5, help='pose columns across the frame')
    p.add_argument('--periods', type=int, default=1, help='swing periods averaged per pose')
    p.add_argument('--instrument', type=float, nargs=3, default=[1.6, 0.3, -0.15],
                   metavar=('X', 'Y', 'ANGLE'), help="the instrument frame's stated pose")
    p.add_argument('--marker', type=float, nargs=2, default=[0.0, 0.05], metavar=('X', 'Y'))
    p.add_argument('--poses', help='fit the poses of this poses.json instead of measuring')
    p.add_argument('--no-prompt', action='store_true',
                   help='do not ask for each reference mass (the simulated crane)')
    return p.parse_args(argv)


def _measure(crane, nominal, targets, args):
    """Drive through ``targets``; return the Poses measured (raises RuntimeError)."""
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState

    from cdpc_ros.calibration.fit import Pose
    from cdpc_ros.model.kinematics import inverse_kinematics
    from cdpc_ros.planning.motion import swing_period
    from cdpc_ros.ros.qos import CONTROL_QOS

    states, seen = [], []
    crane.create_subscription(JointState, 'cdpc/winch_states',
                              lambda m: states.append((time.time(), m)), CONTROL_QOS)
    crane.create_subscription(PointStamped, 'cdpc/payload_observed',
                              lambda m: seen.append((time.time(), m)), CONTROL_QOS)
    poses, mass = [], None
    for i, (x, y, py, ml) in enumerate(targets):
        if ml != mass and not args.no_prompt:
            input(f'hang the {ml:g} kg reference mass, then press Enter ')
        mass = ml
        if not crane.move_to(x, y, ml, py):
            raise RuntimeError(f'pose {i} ({x:.3f}, {y:.3f}) was refused: {crane.status()}')
        done = crane.wait_until_done(120.0)
        if not done.success:
            raise RuntimeError(f'pose {i}: {done.message}')
        period = swing_period(nominal, inverse_kinematics(nominal, (x, y), ml, py, 'exact'), ml)
        t0 = time.time()
        crane.spin_for(args.periods * period)
        q = [m.position for t, m in states if t >= t0]
        e = [m.effort for t, m in states if t >= t0 and len(m.effort) == 3]
        marker = [(m.point.x, m.point.y) for t, m in seen if t >= t0]
        if not marker:
            raise RuntimeError('the instrument published nothing on cdpc/payload_observed '
                               f'during pose {i}')
        if not q:
            raise RuntimeError(f'no cdpc/winch_states during pose {i}')
        tensions = np.mean(e, axis=0) / nominal.winch_radius if e else None
        poses.append(Pose(np.mean(q, axis=0), ml, np.mean(marker, axis=0), tensions))
        print(f'pose {i + 1}/{len(targets)}: {len(marker)} observations over {period:.2f} s',
              flush=True)
    return poses


def _save(poses, path):
    data = [{'angles': list(map(float, p.angles)), 'payload_mass': p.payload_mass,
             'marker': list(map(float, p.marker)),
             'tensions': None if p.tensions is None else list(map(float, p.tensions))}
            for p in poses]
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=1)


def load_poses(path):
    """Read the Poses of a poses.json."""
    from cdpc_ros.calibration.fit import Pose

    with open(path, encoding='utf-8') as f:
        data = json.load(f)
    return [Pose(np.array(d['angles'], float), float(d['payload_mass']),
                 np.array(d['marker'], float),
                 None if d.get('tensions') is None else np.array(d['tensions'], float))
            for d in data]


def run(args, crane=None):
    """Measure (or read) the poses, fit and write; return the exit status."""
    from cdpc_ros.calibration import output
    from cdpc_ros.calibration.fit import calibrate, CalibrationError
    from cdpc_ros.calibration.poses import condition, spread
    from cdpc_ros.calibration.unknowns import pack
    from cdpc_ros.model.params import load_yaml

    nominal = load_yaml(args.crane)
    os.makedirs(args.out, exist_ok=True)
    try:
        if args.poses:
            poses = load_poses(args.poses)
        else:
            targets = spread(nominal, args.masses, columns=args.columns)
            number, _, _ = condition(nominal, targets, args.instrument, args.marker)
            print(f'{len(targets)} poses, condition number {number:.4g}', flush=True)
            t0 = time.monotonic()
            poses = _measure(crane, nominal, targets, args)
            print(f'measured in {time.monotonic() - t0:.0f} s', flush=True)
            _save(poses, os.path.join(args.out, 'poses.json'))
        cal = calibrate(nominal, poses, instrument=args.instrument, marker=args.marker)
    except (CalibrationError, RuntimeError, OSError, ValueError, KeyError) as err:
        print(f'calibrate: {" ".join(str(err).split())}', file=sys.stderr, flush=True)
        return 1
    x0 = pack(nominal, (0, 0, 0), args.instrument, args.marker)
    for path in output.write(cal, x0, args.crane, args.drives, args.out):
        print(path)
    return 0


def main(argv=None):
    """Run the procedure on the crane (or on --poses)."""
    args = parse(argv)
    if args.poses:
        return run(args)
    import rclpy

    from cdpc_ros.client.commander import CraneCommander

    rclpy.init()
    crane = CraneCommander('cdpc_calibrate')
    try:
        if not crane.wait_until_ready(30.0):
            print('calibrate: the crane is not ready for goals (is it launched, the bridge '
                  'active?)', file=sys.stderr)
            return 1
        return run(args, crane)
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
