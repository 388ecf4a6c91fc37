# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A true crane: the crane as built, drawn around its nominal model, for the simulated crane.

A lab crane is known to a few millimetres. :func:`draw` makes one from a nominal crane and a
seed, each parameter off by a uniform draw within its spread (:data:`SPREADS`); :func:`homed`
adds what homing leaves: the drives homed with the platform at a reference pose, the winch
encoder offsets are those that make the *nominal* model's angles there the true cables'
(the true drum radii and geometry put the true angles elsewhere), plus a homing error of each
winch. :func:`write_pair` writes the crane and drives files ``simulated_crane --crane --drives``
(the launch's ``sim_crane:=``, ``sim_drives:=``) read, while the nodes keep the nominal ones.

``python -m cdpc_ros.sim.true_crane --seed 7 --out DIR`` writes ``DIR/true_crane.yaml`` and
``DIR/true_drives.yaml``.
"""

import argparse
from dataclasses import dataclass
import os
import sys

import numpy as np

from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.params import CraneParams, load_yaml

#: Half-widths of the uniform draws: metres, relative (``'rel'``) or winch radians.
SPREADS = {
    'exit_points': 0.005,          # each A_i, in x and in y (m)
    'hoist_point': 0.005,          # H, in x and in y (m)
    'center_of_mass': 0.005,       # c, in x and in y (m)
    'hoist_drum_radius': 0.01,     # r_h (relative)
    'winch_drum_radius': 0.005,    # each winch's r_w (relative)
    'platform_mass': 0.10,         # m (relative)
    'winch_offset': 0.02,          # each winch's homing error (rad at the winch)
}

#: Where the drives are homed: payload x, y and platform height (m), payload 0 kg; the simulated
#: crane's power-on pose (``simulated_crane --home``).
HOMING_POSE = (0.0, 1.4, 2.4)


@dataclass(frozen=True)
class TrueCrane:
    """A crane as built: its own parameters and the winch angle each drive's encoder is off by.

    Attributes
    ----------
    crane : CraneParams
        The true geometry, masses and drums (H given explicitly, not eq. 71's construction).
    offsets : ndarray, shape (3,)
        True winch angle minus the angle the nominal drives file reads from the same counts
        (rad at the winch): the homing's doing.
    seed : int or None
    """

    crane: CraneParams
    offsets: np.ndarray
    seed: int | None = None

    def payouts(self, nominal_angles):
        """Return the cables the true winches pay out (m) at the nominal model's angles (rad)."""
        return self.crane.winch_radius * (np.asarray(nominal_angles, float) + self.offsets)


def draw(nominal, seed, spreads=None):
    """Draw a true crane's parameters around ``nominal`` (a CraneParams) from ``seed``.

    Returns
    -------
    CraneParams
        Each exit point, H and the centre of mass moved within +-spread in x and y, r_h, each
        winch drum radius and the platform mass scaled within +-spread; everything else nominal.
    """
    s = dict(SPREADS, **(spreads or {}))
    rng = np.random.default_rng(seed)

    def u(shape=None):
        return rng.uniform(-1.0, 1.0, shape)

    return nominal.replace(
        geometry__exit_points=(nominal.a + s['exit_points'] * u((3, 2))).ravel().tolist(),
        geometry__hoist_point=(nominal.h + s['hoist_point'] * u(2)).tolist(),
        geometry__center_of_mass=(nominal.c + s['center_of_mass'] * u(2)).tolist(),
        geometry__hoist_drum_radius=nominal.r_h * (1.0 + s['hoist_drum_radius'] * u()),
        winches__drum_radius=(nominal.winch_radius
                              * (1.0 + s['winch_drum_radius'] * u(3))).tolist(),
        platform__mass=nominal.mass * (1.0 + s['platform_mass'] * u()))


def homed(nominal, true_crane, seed, spreads=None, pose=HOMING_POSE):
    """Return the TrueCrane of ``true_crane`` homed at ``pose`` with the nominal model.

    At the homing pose the drives are set to read the nominal inverse kinematics' angles; the
    true cables there have the true crane's lengths, so its winches stand at L_true / r_w,true:
    the offset is their difference, plus a uniform homing error of +-``winch_offset`` rad (drawn
    after :func:`draw`'s numbers from the same seed).
    """
    s = dict(SPREADS, **(spreads or {}))
    rng = np.random.default_rng([seed, 1])
    x, y, py = pose
    q_nominal = inverse_kinematics(nominal, (x, y), 0.0, py, 'exact').motor_angles
    q_true = inverse_kinematics(true_crane, (x, y), 0.0, py, 'exact').motor_angles
    error = s['winch_offset'] * rng.uniform(-1.0, 1.0, 3)
    return TrueCrane(true_crane, q_true - q_nominal + error, seed)


def true_crane(nominal, seed, spreads=None, pose=HOMING_POSE):
    """Draw and home a true crane (:func:`draw`, then :func:`homed`)."""
    return homed(nominal, draw(nominal, seed, spreads), seed, spreads, pose)


def write_pair(true, crane_yaml, drives_yaml, out_dir):
    """Write the true crane's crane and drives files into ``out_dir``; return their paths.

    The crane file is ``crane_yaml`` with the true parameters (its other sections, the plant's
    dynamics, kept); the drives file is ``drives_yaml`` with each drive's ``offset`` (counts)
    moved by the true crane's winch offset.
    """
    import yaml

    from cdpc_ros.canopen_master.config import read_drives_yaml

    with open(crane_yaml, encoding='utf-8') as f:
        crane_doc = yaml.safe_load(f)
    params = crane_doc['/**']['ros__parameters']
    for name, value in true.crane.to_parameters().items():
        section, key = name.split('.')
        params.setdefault(section, {})[key] = value
    with open(drives_yaml, encoding='utf-8') as f:
        drives_doc = yaml.safe_load(f)
    drives = drives_doc['/**']['ros__parameters']['drives']
    # q_true = q_read + offset: counts = q_true cpr + offset_true = q_read cpr + offset_read
    drives['offset'] = [int(round(cfg.offset - cfg.counts_per_rad * d))
                        for cfg, d in zip(read_drives_yaml(drives_yaml), true.offsets)]
    os.makedirs(out_dir, exist_ok=True)
    header = (f'# cdpc_ros: a true crane drawn around {os.path.basename(crane_yaml)} '
              f'(cdpc_ros.sim.true_crane, seed {true.seed}), for the simulated crane only\n')
    paths = os.path.join(out_dir, 'true_crane.yaml'), os.path.join(out_dir, 'true_drives.yaml')
    for path, doc in zip(paths, (crane_doc, drives_doc)):
        with open(path, 'w', encoding='utf-8') as f:
            f.write(header)
            yaml.safe_dump(doc, f, sort_keys=False, default_flow_style=None)
    return paths


def main(argv=None):
    """Write a true crane pair drawn from a seed."""
    from cdpc_ros.paths import config_path

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seed', type=int, required=True)
    p.add_argument('--out', required=True, help='directory of true_crane.yaml, true_drives.yaml')
    p.add_argument('--crane', default=None, help='the nominal crane.yaml (default: shipped)')
    p.add_argument('--drives', default=None,
                   help='the simulated drives\' nominal file (default: drives_sim.yaml)')
    for name, value in SPREADS.items():
        p.add_argument('--' + name.replace('_', '-'), type=float, default=value,
                       help=f'half-width of its draw (default {value:g})')
    args = p.parse_args(argv)
    crane_yaml = args.crane or config_path('crane.yaml')
    drives_yaml = args.drives or config_path('drives_sim.yaml')
    try:
        nominal = load_yaml(crane_yaml)
        spreads = {name: getattr(args, name) for name in SPREADS}
        true = true_crane(nominal, args.seed, spreads)
        paths = write_pair(true, crane_yaml, drives_yaml, args.out)
    except (OSError, ValueError) as err:
        print(f'true_crane: {err}', file=sys.stderr)
        return 2
    print(*paths, sep='\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
