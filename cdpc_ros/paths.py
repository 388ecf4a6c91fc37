# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Where the package's shipped files are: the source tree of a clone, or the installed share."""

import os


def config_path(name='crane.yaml'):
    """Path of a file under ``config/`` (``crane.yaml``, ``eds/cdpc_sim_drive.eds``, ...).

    The source tree's copy when running from a clone, else ``share/cdpc_ros/config`` of the
    install (found through the ament index).

    Raises
    ------
    FileNotFoundError
        If neither has it.
    """
    here = os.path.dirname(os.path.abspath(__file__))
    candidate = os.path.normpath(os.path.join(here, '..', 'config', name))
    if os.path.exists(candidate):
        return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = os.path.join(get_package_share_directory('cdpc_ros'), 'config', name)
    except Exception:  # noqa: B902 - no ament index: neither a source tree nor an install
        installed = None
    if installed is None or not os.path.exists(installed):
        raise FileNotFoundError(f'cannot find config/{name} of cdpc_ros (source tree or '
                                'installed share)')
    return installed


def default_crane():
    """Load the crane of the shipped ``config/crane.yaml``."""
    from cdpc_ros.model.params import load_yaml

    return load_yaml(config_path('crane.yaml'))


def simulation_rate(path=None):
    """Return the control rate (Hz) of the simulated crane: ``control_rate`` of drives_sim.yaml.

    The kinematics node must run at it too when it drives the simulation (the demo, the
    launch's ``simulate:=true``, the benches).

    Raises
    ------
    ValueError
        If the file has no positive ``control_rate`` under ``ros__parameters``.
    """
    path = config_path('drives_sim.yaml') if path is None else path
    rate = simulation_setting('control_rate', path)
    if rate is None:
        raise ValueError(f'{path}: no control_rate under ros__parameters')
    if not (isinstance(rate, (int, float)) and rate > 0):
        raise ValueError(f'{path}: control_rate must be a positive number, got {rate!r}')
    return float(rate)


def simulation_setting(name, path=None):
    """Return the motor bridge parameter ``name`` as drives_sim.yaml sets it, or None."""
    import yaml

    path = config_path('drives_sim.yaml') if path is None else path
    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    for section in doc.values():
        value = ((section or {}).get('ros__parameters') or {}).get(name)
        if value is not None:
            return value
    return None
