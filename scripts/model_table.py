# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Write the table of docs/model.md: inclinations and payload errors of the default crane.

``python scripts/model_table.py`` prints it; ``--update docs/model.md`` rewrites the part between
the markers ``<!-- model-table -->`` and ``<!-- /model-table -->``.
"""

import math

import numpy as np

from doc_tables import table_main
from cdpc_ros.paths import default_crane
from cdpc_ros.model.inclination import inclination
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.forward import forward_kinematics

TARGETS = [((0.0, 1.0), 2.4), ((0.4, 1.0), 2.4), ((-0.5, 0.6), 2.4), ((0.5, 1.6), 2.6)]
MASSES = [0.0, 2.0, 5.0, 10.0]


def table():
    """Build the markdown rows: one per target and payload mass."""
    crane = default_crane()
    rows = ['| payload target E* (m) | P_y (m) | m_l (kg) | theta_n (deg) | theta_m (deg) | '
            'error, none (mm) | error, icr (mm) | error, exact (mm) |',
            '|---|---|---|---|---|---|---|---|']
    for target, py in TARGETS:
        for ml in MASSES:
            err = {}
            for mode in ('none', 'icr', 'exact'):
                ik = inverse_kinematics(crane, target, ml, py, mode)
                fk = forward_kinematics(crane, ik.motor_angles, ml)
                err[mode] = float(np.linalg.norm(fk.end_effector - target)) * 1e3
            exact = inverse_kinematics(crane, target, ml, py, 'exact')
            inc = inclination(crane, exact.p, ml, exact.hoist_length, 'exact')
            rows.append(f'| ({target[0]:+.2f}, {target[1]:.2f}) | {py:.1f} | {ml:4.1f} | '
                        f'{math.degrees(inc.theta_natural):+7.3f} | '
                        f'{math.degrees(inc.theta_loaded):+7.3f} | {err["none"]:8.3f} | '
                        f'{err["icr"]:8.4f} | {err["exact"]:.1e} |')
    return '\n'.join(rows)


def main():
    """Print the table, or write it into a markdown file (``--update``)."""
    table_main(table, 'model-table', __doc__.split('\n\n')[0])


if __name__ == '__main__':
    main()
