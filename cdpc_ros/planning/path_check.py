# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The plan check on whole arrays: every sample of a plan through the path inverse kinematics.

:func:`cdpc_ros.planning.trajectory.iter_check_plan` checks a plan sample by sample; this is the
same check with the inverse kinematics of all samples solved together
(:func:`cdpc_ros.model.path.inverse_kinematics_path`) and the limits checked on the arrays. It
returns the check's figures and samples when every limit holds, and None otherwise (or where the
path is not regular): the sample-by-sample check then names the sample and the limit.
"""

from __future__ import annotations

import numpy as np

from cdpc_ros.model.path import inverse_kinematics_path
from cdpc_ros.planning.samples import PlanSamples


#: Samples of the plan taken between two yields (a control loop runs the check in slices).
CHUNK = 256


def check_arrays(crane, plan, times, mode, theta_guess, start, fade_weights, start_q):
    """Check a plan at ``times`` (s) in arrays, as a generator (it yields while it samples).

    Its return value is (vmax, margin, tmax, thmax, n, samples), the fields of a PlanCheck, or
    None. ``fade_weights``: the share of the start offset left at each time (the fade of
    iter_check_plan), used with ``start_q`` (where the winches hold, rad), or None.
    """
    n = len(times)
    states = np.empty((n, 3))
    masses = np.empty(n)
    for k, t in enumerate(times):
        if k and k % CHUNK == 0:
            yield k
        _, s, _ = plan.sample(t)
        states[k] = s[:3]
        masses[k] = plan.mass_at(t)
    ik = inverse_kinematics_path(crane, states[:, 0], states[:, 1], states[:, 2], masses, mode,
                                 theta_guess)
    yield n
    if ik is None:
        return None
    low = np.min(ik.tensions - crane.t_min, axis=1)
    high = np.min(crane.t_max - ik.tensions, axis=1)
    if np.any(low < 0) or np.any(high < 0):
        return None
    q = ik.motor_angles
    if start_q is not None:
        q = q + np.asarray(fade_weights)[:, None] * (np.asarray(start_q, float) - q[0])
    if np.any(q < crane.winch_min_angle) or np.any(q > crane.winch_max_angle):
        return None
    t = np.asarray(times, float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        return None
    qd = np.diff(q, axis=0) / dt[:, None]
    v = np.max(np.abs(qd), axis=1) if len(qd) else np.zeros(0)
    if np.any(v > crane.winch_max_velocity):
        return None
    if len(qd) > 1:
        a = np.max(np.abs(np.diff(qd, axis=0)), axis=1) / dt[1:]
        if np.any(a > crane.winch_max_acceleration):
            return None
    samples = PlanSamples(t - start, q, ik.lengths, ik.p, ik.theta, ik.hoist_length, masses)
    return (float(v.max()) if len(v) else 0.0, float(min(low.min(), high.min())),
            float(ik.tensions.max()), float(np.abs(ik.theta).max()), n, samples)


__all__ = ['check_arrays']
