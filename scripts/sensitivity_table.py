# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What a model error costs: the payload error when the true crane differs from crane.yaml.

The exact compensation is computed for the nominal crane (config/crane.yaml); the MuJoCo plant
(cdpc_ros.sim.plant, whose equations are its own) plays the true crane with one parameter off,
is given the nominal cable lengths and settles. The table gives, per error, the largest and the
mean distance of the settled payload from its target over the targets and payloads of
docs/model.md's first table (a payload mass error needs a payload: 0 kg is left out of those
rows). The last rows are true cranes of cdpc_ros.sim.true_crane, homed at its homing pose: the
winches pay out r_w,true (q + offset) at the nominal model's angles q; a winch's own drum and
encoder offset, then every spread at once over DRAWS seeds (the largest and the mean over all
draws).

``scripts/with_env.sh python scripts/sensitivity_table.py`` prints it; ``--update
docs/model.md`` rewrites the part between ``<!-- sensitivity-table -->`` and
``<!-- /sensitivity-table -->``.
"""

import dataclasses
import tempfile

import numpy as np

from doc_tables import table_main
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim.plant import Plant
from cdpc_ros.sim.plant_model import PlantConfig
from cdpc_ros.sim import true_crane as tc

TARGETS = [((0.0, 1.0), 2.4), ((0.4, 1.0), 2.4), ((-0.5, 0.6), 2.4), ((0.5, 1.6), 2.6)]
MASSES = [0.0, 2.0, 5.0, 10.0]
#: True cranes drawn for the last row.
DRAWS = 10


def _shift(points, index, axis, delta):
    out = list(points)
    out[2 * index + axis] += delta
    return tuple(out)


def errors(cfg):
    """List the true cranes: (label, PlantConfig, payload mass factor)."""
    out = [('none (the plant is crane.yaml)', cfg, 1.0),
           ('payload mass +10 %', cfg, 1.1), ('payload mass -10 %', cfg, 0.9),
           ('platform mass +10 %', dataclasses.replace(cfg, platform_mass=cfg.platform_mass
                                                       * 1.1), 1.0),
           ('platform mass -10 %', dataclasses.replace(cfg, platform_mass=cfg.platform_mass
                                                       * 0.9), 1.0),
           ("platform's centre of mass +5 mm in x", dataclasses.replace(
               cfg, mass_offset=(0.005, 0.0)), 1.0),
           ("platform's centre of mass +5 mm in y", dataclasses.replace(
               cfg, mass_offset=(0.0, 0.005)), 1.0),
           ('hoist point H +5 mm in x', dataclasses.replace(
               cfg, hoist=(cfg.hoist_point[0] + 0.005, cfg.hoist_point[1])), 1.0),
           ('hoist drum radius r_h +1 %', dataclasses.replace(
               cfg, hoist_drum_radius=cfg.hoist_drum_radius * 1.01), 1.0)]
    for i in range(3):
        for axis, name in ((0, 'x'), (1, 'y')):
            out.append((f'exit point A{i + 1} +5 mm in {name}', dataclasses.replace(
                cfg, exit_points=_shift(cfg.exit_points, i, axis, 0.005)), 1.0))
    return out


def payload_errors(crane, true_cfg, mass_factor, true=None):
    """Distances (m) of the settled payload from each target, per (target, mass).

    ``true``: a TrueCrane whose winches pay the cables out (else the nominal lengths are).
    """
    out = []
    for target, py in TARGETS:
        for ml in MASSES:
            if mass_factor != 1.0 and ml == 0.0:
                continue
            ik = inverse_kinematics(crane, target, ml, py, 'exact')
            plant = Plant(true_cfg, ml * mass_factor, (ik.p[0], ik.p[1], ik.theta,
                                                       ik.hoist_length))
            plant.set_payouts(ik.unstretched if true is None else true.payouts(ik.motor_angles))
            plant.settle(60.0)
            out.append(float(np.hypot(*(plant.payload - np.asarray(target)))))
    return np.array(out)


def true_cranes(crane):
    """List the homed true cranes: (label, [TrueCrane, ...])."""
    none = {name: 0.0 for name in tc.SPREADS}
    radii = crane.winch_radius * [1.005, 1.0, 1.0]
    return [('winch 1 drum radius +0.5 % (homed)', [
                tc.homed(crane, crane.replace(winches__drum_radius=radii.tolist()), 0, none)]),
            ('winch 1 encoder offset +0.02 rad (homing error)', [
                tc.TrueCrane(crane, np.array([0.02, 0.0, 0.0]))]),
            (f'all of cdpc_ros.sim.true_crane\'s spreads at once, {DRAWS} draws (homed)',
             [tc.true_crane(crane, seed) for seed in range(DRAWS)])]


def table():
    """Build the markdown rows."""
    crane = default_crane()
    cfg = PlantConfig.from_yaml(config_path('crane.yaml'))
    rows = ['| the true crane differs by | largest payload error (mm) | mean (mm) |',
            '|---|---|---|']
    for label, true_cfg, factor in errors(cfg):
        e = payload_errors(crane, true_cfg, factor) * 1e3
        rows.append(f'| {label} | {e.max():.2f} | {e.mean():.2f} |')
    with tempfile.TemporaryDirectory() as tmp:
        for label, trues in true_cranes(crane):
            e = []
            for true in trues:
                path, _ = tc.write_pair(true, config_path('crane.yaml'),
                                        config_path('drives_sim.yaml'), tmp)
                e.append(payload_errors(crane, PlantConfig.from_yaml(path), 1.0, true) * 1e3)
            e = np.concatenate(e)
            rows.append(f'| {label} | {e.max():.2f} | {e.mean():.2f} |')
    return '\n'.join(rows)


def main():
    """Print the table, or write it into a markdown file (``--update``)."""
    table_main(table, 'sensitivity-table', __doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
