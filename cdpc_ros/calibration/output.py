# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What a calibration leaves: a calibrated crane file, drives offsets, a report and its plot.

The crane file has the nominal file's layout and every section of it (the plant's dynamics
included); each value the calibration changed carries its nominal value and standard deviation
in a comment. The drives file is the nominal one with each drive's ``offset`` (counts) moved by
the estimated winch offset, so that the drives read the calibrated crane's angles.
"""

import math
import os

import numpy as np

#: Crane parameter of each unknown, and its index in that parameter's list (None: a scalar).
WHERE = {
    'A1x': ('geometry.exit_points', 0), 'A1y': ('geometry.exit_points', 1),
    'A2x': ('geometry.exit_points', 2), 'A2y': ('geometry.exit_points', 3),
    'A3x': ('geometry.exit_points', 4), 'A3y': ('geometry.exit_points', 5),
    'B1x': ('geometry.anchor_points', 0), 'B1y': ('geometry.anchor_points', 1),
    'B3x': ('geometry.anchor_points', 4), 'B3y': ('geometry.anchor_points', 5),
    'Hx': ('geometry.hoist_point', 0), 'Hy': ('geometry.hoist_point', 1),
    'r_w1': ('winches.drum_radius', 0), 'r_w2': ('winches.drum_radius', 1),
    'r_w3': ('winches.drum_radius', 2), 'r_h': ('geometry.hoist_drum_radius', None),
    'cx': ('geometry.center_of_mass', 0), 'cy': ('geometry.center_of_mass', 1),
    'm': ('platform.mass', None), 'h0': ('geometry.hoist_zero_length', None),
}


def _flow(value):
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_flow(v) for v in value) + ']'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(round(value, 9))
    return str(value)


def crane_text(cal, nominal_yaml):
    """Return the calibrated crane file's text (see the module docstring)."""
    import yaml

    with open(nominal_yaml, encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    params = doc['/**']['ros__parameters']
    nominal = {}
    for section, keys in params.items():
        for key, value in (keys or {}).items():
            nominal[f'{section}.{key}'] = value
    calibrated = cal.state.crane.to_parameters()
    sds = {}
    for name, sd in zip(cal.names, cal.std):
        if name in WHERE and math.isfinite(sd):
            sds.setdefault(WHERE[name][0], {})[WHERE[name][1]] = sd
    lines = [f'# cdpc_ros: calibrated from {os.path.basename(nominal_yaml)} '
             '(cdpc_ros.calibration): changed values say their nominal value and standard '
             'deviation', '/**:', '  ros__parameters:']
    sections = list(params) + [s for s in ('geometry',) if s not in params]
    for section in sections:
        lines.append(f'    {section}:')
        keys = dict(params.get(section) or {})
        for name in calibrated:
            if name.startswith(section + '.') and name.split('.', 1)[1] not in keys:
                keys[name.split('.', 1)[1]] = None
        for key in keys:
            name = f'{section}.{key}'
            value = calibrated.get(name, nominal.get(name))
            line = f'      {key}: {_flow(value)}'
            if name in sds:
                sd = sds[name]
                spread = sd[None] if None in sd else [sd.get(i, 0.0) for i in range(len(value))]
                line += f'  # nominal {_flow(nominal.get(name, "eq. 71"))}, sd {_flow(spread)}'
            lines.append(line)
    return '\n'.join(lines) + '\n'


def drives_text(cal, drives_yaml):
    """Return the drives file with each ``offset`` moved by the estimated winch offset."""
    import yaml

    from cdpc_ros.canopen_master.config import read_drives_yaml

    with open(drives_yaml, encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    drives = doc['/**']['ros__parameters']['drives']
    # the drives read q_true = q_read + offset: counts = q_true cpr + offset_new
    drives['offset'] = [int(round(cfg.offset - cfg.counts_per_rad * d))
                        for cfg, d in zip(read_drives_yaml(drives_yaml), cal.state.offsets)]
    return ('# cdpc_ros: drives offsets calibrated from '
            f'{os.path.basename(drives_yaml)} (cdpc_ros.calibration)\n'
            + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))


def report_text(cal, nominal_x):
    """Return the report: estimates, what the poses cannot separate, residuals, outliers."""
    lines = [f'condition number of the scaled Jacobian: {cal.condition:.4g}',
             f'poses: {len(cal.residuals_after)}, rejected as outliers: {cal.rejected or "none"}',
             '', 'unknown   nominal        estimate       sd']
    for name, x0, x, sd in zip(cal.names, nominal_x, cal.x, cal.std):
        lines.append(f'{name:8s}  {x0:+.6e}  {x:+.6e}  '
                     + ('held' if not math.isfinite(sd) else f'{sd:.2e}'))
    lines += ['', 'held at nominal (the model cannot tell them apart):']
    lines += [f'  {n}: {t}; separate by {a}' for n, t, a in cal.held] or ['  none']
    lines += ['', 'kept near nominal (the poses tell little):']
    lines += [f'  {n}: {t}; separate by {a}' for n, t, a in cal.weak] or ['  none']
    lines += ['', 'pose  residual before  after  (RMS, standard deviations)']
    lines += [f'{i:4d}  {b:15.2f}  {a:6.2f}' + ('  rejected' if i in cal.rejected else '')
              for i, (b, a) in enumerate(zip(cal.residuals_before, cal.residuals_after))]
    return '\n'.join(lines) + '\n'


def residual_plot(cal, path):
    """Draw each pose's residual before and after the fit into ``path`` (PNG)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    i = np.arange(len(cal.residuals_before))
    ax.bar(i - 0.2, cal.residuals_before, 0.4, label='nominal crane')
    ax.bar(i + 0.2, cal.residuals_after, 0.4, label='calibrated')
    ax.set_yscale('log')
    ax.set_xlabel('pose')
    ax.set_ylabel('residual RMS (standard deviations)')
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write(cal, nominal_x, crane_yaml, drives_yaml, out_dir):
    """Write calibrated_crane.yaml, calibrated_drives.yaml, report.txt and residuals.png."""
    os.makedirs(out_dir, exist_ok=True)
    texts = {'calibrated_crane.yaml': crane_text(cal, crane_yaml),
             'calibrated_drives.yaml': drives_text(cal, drives_yaml),
             'report.txt': report_text(cal, nominal_x)}
    paths = []
    for name, text in texts.items():
        paths.append(os.path.join(out_dir, name))
        with open(paths[-1], 'w', encoding='utf-8') as f:
            f.write(text)
    paths.append(os.path.join(out_dir, 'residuals.png'))
    residual_plot(cal, paths[-1])
    return paths


__all__ = ['crane_text', 'drives_text', 'report_text', 'residual_plot', 'write']
