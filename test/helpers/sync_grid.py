# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Measured winch angles on the drives' SYNC grid: each state's SYNC number from its stamp."""

import numpy as np


def sync_numbers(t, period):
    """SYNC number of each state stamped ``t`` (s), counted from the first, ``period`` apart."""
    return np.round((np.asarray(t) - t[0]) / period).astype(int)


def grid_accelerations(t, q, period):
    """Second differences of the angles q (n, 3) on the SYNC grid (rad/s^2).

    Only three consecutive SYNCs make one: a state the client missed leaves a hole, not a
    longer step.
    """
    k = sync_numbers(t, period)
    triple = (np.diff(k)[1:] == 1) & (np.diff(k)[:-1] == 1)
    return (np.diff(q, 2, axis=0) / period ** 2)[triple]


def _bridge_setting(name):
    """A motor bridge parameter as config/drives_sim.yaml sets it, else its default."""
    from cdpc_ros.motor_bridge.parameters import PARAMETERS
    from cdpc_ros.paths import simulation_setting

    value = simulation_setting(name)
    return float(value if value is not None else next(p[1] for p in PARAMETERS if p[0] == name))


#: The simulated crane's bridge: a trajectory stops when its planner is silent this long (s) ...
PLANNER_TIMEOUT = _bridge_setting('planner_timeout')
#: ... with this jerk (rad/s^3).
STOP_JERK = _bridge_setting('stop_jerk')


def planner_loss_window(t, q, period, lost, max_acceleration):
    """When the winches may come to rest after their planner was lost at ``lost`` (s).

    From the angles ``q`` (n, 3) at times ``t`` on the SYNC grid: the fastest winch speed
    between the loss and planner_timeout after it (rad/s), and the window (earliest, latest) of
    the last moving SYNC: planner_timeout, then a stop from that speed at ``max_acceleration``
    reached with STOP_JERK, and a quarter second of delivery.
    """
    k = sync_numbers(t, period)
    speed = np.max(np.abs(np.diff(q, axis=0)), axis=1) / (np.maximum(np.diff(k), 1) * period)
    v = float(np.max(speed[(t[1:] > lost) & (t[1:] <= lost + PLANNER_TIMEOUT + 0.2)]))
    stop = v / max_acceleration + max_acceleration / STOP_JERK
    return v, (lost + PLANNER_TIMEOUT - 0.1, lost + PLANNER_TIMEOUT + stop + 0.25)
