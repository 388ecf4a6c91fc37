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
    p.add_argument('--bag', help='fit the still poses of this recorded bag instead of measuring '
                   '(cdpc/winch_states, cdpc/payload_observed, cdpc/payload_mass; '
                   'cdpc/platform_observed where recorded)')
    p.add_argument('--bag-mass', type=float, default=None, metavar='KG',
                   help='the payload mass of every pose of --bag, if it lacks cdpc/payload_mass')
    p.add_argument('--still', type=float, default=None, metavar='S',
                   help='shortest rest of the winches that is a pose of --bag (s; each must '
                   'also hold the settling time and a whole swing period)')
    p.add_argument('--no-prompt', action='store_true',
                   help='do not ask for each reference mass (the simulated crane)')
    return p.parse_args(argv)


def _measure(crane, nominal, targets, args):
    """Drive through ``targets``; return the Poses measured (raises RuntimeError)."""
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import JointState

    from cdpc_ros.calibration.fit import Pose
    from cdpc_ros.model.kinematics import inverse_kinematics
    from cdpc_ros.planning.motion import swing_period
    from cdpc_ros.ros.qos import CONTROL_QOS

    states, seen, seen_platform = [], [], []
    crane.create_subscription(JointState, 'cdpc/winch_states',
                              lambda m: states.append((time.time(), m)), CONTROL_QOS)
    crane.create_subscription(PointStamped, 'cdpc/payload_observed',
                              lambda m: seen.append((time.time(), m)), CONTROL_QOS)
    crane.create_subscription(PoseStamped, 'cdpc/platform_observed',
                              lambda m: seen_platform.append((time.time(), m)), CONTROL_QOS)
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
        platform = [_platform_row(m) for t, m in seen_platform if t >= t0]
        poses.append(Pose(np.mean(q, axis=0), ml, np.mean(marker, axis=0), tensions,
                          np.mean(platform, axis=0) if platform else None, len(marker)))
        print(f'pose {i + 1}/{len(targets)}: {len(marker)} observations over {period:.2f} s',
              flush=True)
    return poses


def _platform_row(msg):
    """(x, y, inclination) of a cdpc/platform_observed PoseStamped (m, m, rad)."""
    from cdpc_ros.ros.conversions import pose_theta

    return msg.pose.position.x, msg.pose.position.y, pose_theta(msg.pose)


def _floats(v):
    return None if v is None else [float(x) for x in v]


def _save(poses, path):
    data = [{'angles': _floats(p.angles), 'payload_mass': p.payload_mass,
             'marker': _floats(p.marker), 'tensions': _floats(p.tensions),
             'platform': _floats(p.platform), 'samples': int(p.samples)} for p in poses]
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=1)


def load_poses(path):
    """Read the Poses of a poses.json."""
    from cdpc_ros.calibration.fit import Pose

    with open(path, encoding='utf-8') as f:
        data = json.load(f)

    def arr(v):
        return None if v is None else np.array(v, float)

    return [Pose(arr(d['angles']), float(d['payload_mass']), arr(d['marker']),
                 arr(d.get('tensions')), arr(d.get('platform')), int(d.get('samples', 1)))
            for d in data]


def bag_poses(path, nominal, mass=None, still=None):
    """Return the still poses of a recorded bag (cdpc_ros.calibration.stills).

    Each rest of the winches at least ``still`` s long that holds the settling time and a
    whole swing period is a pose, averaged over its last whole swing periods; the payload mass
    is the last cdpc/payload_mass before it, else ``mass``.

    Raises
    ------
    ValueError
        A topic the fit needs is not in the bag, or no rest is long enough.
    """
    from cdpc_ros.calibration import stills
    from cdpc_ros.calibration.fit import Pose
    from cdpc_ros.client.plots import read_bag
    from cdpc_ros.model.forward import forward_kinematics
    from cdpc_ros.planning.motion import swing_period
    from cdpc_ros.ros.conversions import joint_command, joint_positions, WINCH_NAMES

    data = read_bag(path, ['/cdpc/winch_states', '/cdpc/payload_observed',
                           '/cdpc/platform_observed', '/cdpc/payload_mass'])
    for topic in ('/cdpc/winch_states', '/cdpc/payload_observed'):
        if not data.get(topic):
            raise ValueError(f'the bag {path} has no {topic}')
    if not data.get('/cdpc/payload_mass') and mass is None:
        raise ValueError(f'the bag {path} has no /cdpc/payload_mass: give the mass hung with '
                         '--bag-mass')
    states = data['/cdpc/winch_states']
    q = stills.Series.of([t for t, _ in states],
                         [joint_positions(m, WINCH_NAMES) for _, m in states])
    qd = None
    if all(len(m.velocity) == 3 for _, m in states):
        qd = stills.Series.of([t for t, _ in states],
                              [joint_command(m, WINCH_NAMES)[1] for _, m in states])
    effort = [(t, m.effort) for t, m in states if len(m.effort) == 3]
    efforts = stills.Series.of(*zip(*effort)) if effort else None
    marker = stills.Series.of(*zip(*[(t, (m.point.x, m.point.y))
                                     for t, m in data['/cdpc/payload_observed']]))
    seen_platform = data.get('/cdpc/platform_observed')
    platform = None if not seen_platform else stills.Series.of(*zip(*[
        (t, _platform_row(m)) for t, m in seen_platform]))
    masses = stills.Series.of(*zip(*[(t, m.data) for t, m in data['/cdpc/payload_mass']])) \
        if data.get('/cdpc/payload_mass') else None
    shortest = stills.SETTLE + 1.0 if still is None else still
    poses = []
    for start, end in stills.still_windows(q, shortest, velocities=qd):
        angles = q.within(start, end).mean(axis=0)
        ml = mass if masses is None else stills.value_at(masses, start)
        ml = mass if ml is None else float(ml[0])
        fk = forward_kinematics(nominal, angles, ml)
        period = swing_period(nominal, fk, ml)
        window = stills.average_window(start, end, period)
        samples = 0 if window is None else len(marker.within(*window))
        if not samples:
            continue
        q_mean, seen, e, p = stills.average(window, q, marker, efforts, platform)
        poses.append(Pose(q_mean, ml, seen, None if e is None else e / nominal.winch_radius, p,
                          samples))
    if not poses:
        raise ValueError(f'the bag {path} has no rest of the winches long enough to be a pose '
                         f'(at least {shortest:g} s, and the settling time and a swing period '
                         'with the instrument seeing the marker)')
    return poses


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
        elif args.bag:
            poses = bag_poses(args.bag, nominal, args.bag_mass, args.still)
            print(f'{len(poses)} still poses in {args.bag}', flush=True)
            _save(poses, os.path.join(args.out, 'poses.json'))
        else:
            targets = spread(nominal, args.masses, columns=args.columns)
            alone, _, _ = condition(nominal, targets, args.instrument, args.marker)
            both, _, _ = condition(nominal, targets, args.instrument, args.marker,
                                   platform=True)
            print(f'{len(targets)} poses, condition number {alone:.4g} (the instrument seeing '
                  f'the payload), {both:.4g} (and the platform)', flush=True)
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
    if args.poses or args.bag:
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
