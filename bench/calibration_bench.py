# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The calibration procedure on the simulated true crane: its crane time and what it buys.

``scripts/with_env.sh python -m bench.calibration_bench [--seed 0] [--out DIR]``

The simulated crane runs a true crane (cdpc_ros.sim.true_crane of ``--seed``: the nodes keep the
nominal files), the motor bridge and the kinematics node as their own processes, as in ``make
demo``; ``calibrate`` (cdpc_ros.client.calibrate) drives it through the default pose set (both
reference masses, the simulated hook taking each goal's mass) with ordinary planned motions,
averages the simulated tracker over a swing period at each pose and fits. Printed: the poses, the
crane time (the first goal to the last pose's average, against the 5 minutes a lab allows), the
fit's time, and
the payload's distance from 50 random targets with the nominal and with the calibrated files,
judged on the true crane's plant (cdpc_ros.sim.calibration_rig, the plant settled at the
commanded pay-outs).
"""

import argparse
import os
import sys
import tempfile
import time

import numpy as np

#: Crane time a calibration may take on a lab crane (s).
BUDGET = 300.0


def main(argv=None):
    """Run the procedure on the simulated true crane; print the figures."""
    import rclpy

    from bench import soak
    from cdpc_ros.client import calibrate as procedure
    from cdpc_ros.client.commander import CraneCommander
    from cdpc_ros.model.params import load_yaml
    from cdpc_ros.paths import config_path, default_crane
    from cdpc_ros.sim import true_crane as tc
    from cdpc_ros.sim.calibration_rig import placement_errors, random_targets
    from cdpc_ros.sim.plant_model import PlantConfig

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', default=None)
    p.add_argument('--channel', default='239.74.163.7:43777')
    args = p.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix='cdpc_calibration_')
    nominal = default_crane()
    true = tc.true_crane(nominal, args.seed)
    crane_yaml, drives_yaml = tc.write_pair(true, config_path('crane.yaml'),
                                            config_path('drives_sim.yaml'),
                                            os.path.join(out, 'true'))
    procs = soak.start_crane(out, args.channel, ['--crane', crane_yaml, '--drives', drives_yaml])
    rclpy.init()
    crane = CraneCommander('cdpc_calibration_bench')
    try:
        soak.bring_up(crane, procs)
        cal_args = procedure.parse(['--out', os.path.join(out, 'cal'), '--no-prompt',
                                    '--drives', config_path('drives_sim.yaml')])
        t0 = time.time()
        status = procedure.run(cal_args, crane)
        done = time.time()
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()
        for proc in reversed(procs):
            proc.stop()
    if status != 0:
        print('calibration_bench: the procedure failed', file=sys.stderr)
        return 1
    saved = os.path.join(out, 'cal', 'poses.json')      # written as the last pose is measured
    measured, fitted = os.path.getmtime(saved) - t0, done - os.path.getmtime(saved)
    poses = procedure.load_poses(saved)
    calibrated = load_yaml(os.path.join(out, 'cal', 'calibrated_crane.yaml'))
    offsets = _offsets(os.path.join(out, 'cal', 'calibrated_drives.yaml'),
                       config_path('drives_sim.yaml'))
    plant = PlantConfig.from_yaml(crane_yaml)
    targets = random_targets(nominal, 50, 99)
    before = placement_errors(nominal, np.zeros(3), true, plant, targets) * 1e3
    after = placement_errors(calibrated, offsets, true, plant, targets) * 1e3
    print(f'{len(poses)} poses in {measured:.0f} s of crane time ({measured / BUDGET:.2f} of '
          f'{BUDGET:.0f} s), {sum(p.platform is not None for p in poses)} with the platform '
          f'seen; the fit and the files {fitted:.0f} s more')
    print(f'payload error over 50 targets: nominal files {before.max():.2f} mm at the largest '
          f'({before.mean():.2f} mean), calibrated {after.max():.3f} mm ({after.mean():.3f})')
    print(f'files: {out}')
    return 0


def _offsets(calibrated_drives, nominal_drives):
    """Winch offsets (rad) a calibrated drives file adds to the nominal one's reading."""
    from cdpc_ros.canopen_master.config import read_drives_yaml

    new, old = read_drives_yaml(calibrated_drives), read_drives_yaml(nominal_drives)
    return np.array([n.to_rad(0) - o.to_rad(0) for n, o in zip(new, old)])


if __name__ == '__main__':
    sys.exit(main())
