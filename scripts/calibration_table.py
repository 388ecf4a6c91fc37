# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What calibration buys: the payload error before and after, over true cranes of 10 seeds.

For each seed a true crane is drawn (cdpc_ros.sim.true_crane's spreads), measured at the spread
pose set (cdpc_ros.calibration.poses.spread, reference masses 0 and 8 kg) by the plant and a
tracker with 0.3 mm of noise per observation, averaged over a swing period at each pose
(cdpc_ros.sim.calibration_rig), and calibrated twice: with the payload and the platform seen,
and with the payload alone; 50 random targets of the workspace are then commanded with the
nominal and with the calibrated crane, the plant settling at the commanded pay-outs (as
scripts/sensitivity_table.py).

``scripts/with_env.sh python scripts/calibration_table.py`` prints the table; ``--update
docs/calibration.md`` rewrites the part between ``<!-- calibration-table -->`` and
``<!-- /calibration-table -->``.
"""

import dataclasses
import tempfile
import time

import numpy as np

from doc_tables import table_main
from cdpc_ros.calibration.fit import calibrate
from cdpc_ros.calibration.poses import spread
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim import true_crane as tc
from cdpc_ros.sim.calibration_rig import measure, placement_errors, random_targets
from cdpc_ros.sim.observer import ObserverConfig
from cdpc_ros.sim.plant_model import PlantConfig

SEEDS = range(10)
MASSES = (0.0, 8.0)


def row(seed, nominal, targets, poses_at, observer, tmp):
    """Return one seed's markdown row."""
    true = tc.true_crane(nominal, seed)
    crane_yaml, _ = tc.write_pair(true, config_path('crane.yaml'),
                                  config_path('drives_sim.yaml'), tmp)
    plant = PlantConfig.from_yaml(crane_yaml)
    poses = measure(nominal, true, plant, poses_at, observer, seed=seed)
    t0 = time.perf_counter()
    cal = calibrate(nominal, poses, instrument=observer.pose, marker=observer.marker)
    fit = time.perf_counter() - t0
    alone = calibrate(nominal, [dataclasses.replace(p, platform=None) for p in poses],
                      instrument=observer.pose, marker=observer.marker)
    before = placement_errors(nominal, np.zeros(3), true, plant, targets) * 1e3
    after = placement_errors(cal.state.crane, cal.state.offsets, true, plant, targets) * 1e3
    payload = placement_errors(alone.state.crane, alone.state.offsets, true, plant,
                               targets) * 1e3
    k = cal.names.index('m')
    return (f'| {seed} | {before.max():.2f} | {before.mean():.2f} | {after.max():.3f} | '
            f'{after.mean():.3f} | {payload.max():.3f} | {payload.mean():.3f} | '
            f'{cal.x[k] - true.crane.mass:+.3f} +- {cal.std[k]:.3f} | {fit:.0f} |')


def table():
    """Build the markdown table."""
    nominal = default_crane()
    observer = ObserverConfig()
    poses_at = spread(nominal, MASSES)
    targets = random_targets(nominal, 50, 99)
    rows = ['| seed | before: largest (mm) | mean (mm) | after: largest (mm) | mean (mm) | '
            'payload seen alone: largest (mm) | mean (mm) | platform mass error (kg) | '
            'fit (s) |', '|---|---|---|---|---|---|---|---|---|']
    with tempfile.TemporaryDirectory() as tmp:
        rows += [row(seed, nominal, targets, poses_at, observer, tmp) for seed in SEEDS]
    return f'{len(poses_at)} poses, 50 targets\n\n' + '\n'.join(rows)


def main():
    """Print the table, or write it into a markdown file (``--update``)."""
    table_main(table, 'calibration-table', __doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
