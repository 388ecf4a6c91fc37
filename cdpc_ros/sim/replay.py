# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A plan played on the plant as the kinematics node commands it, without drives or ROS.

Every control period the plan's task state goes through the compensated inverse kinematics to
the unstretched cable lengths, which the plant's winches pay out linearly over the period; the
payload mass follows the plan (the gripper). No timing jitter, no drive, no command follower:
what is left of the payload's sway is the plan's and the model's own, measured by physics that
is not the controller's (cdpc_ros.sim.plant).
"""

import numpy as np

from ..model.kinematics import inverse_kinematics
from .plant import Plant


def replay(crane, cfg, plan, mode='exact', period=0.005, after=0.0):
    """Play a plan on a plant settled at its start; return the payload along it.

    Parameters
    ----------
    crane : CraneParams
        The controller's model (its inverse kinematics commands the plant).
    cfg : cdpc_ros.sim.plant.PlantConfig
        The plant: the true crane.
    plan : cdpc_ros.trajectory.Plan
        Task states ``(E_x, P_y, h_l)`` and payload mass over time.
    mode : str
        Compensation of the inverse kinematics.
    period : float
        Control period (s).
    after : float
        Time played beyond the plan's end, the last pose held (s).

    Returns
    -------
    times : ndarray, shape (n,)
        Plan time at the end of each period (s).
    payload : ndarray, shape (n, 2)
        The plant's payload point E then (m, base frame).

    Raises
    ------
    ValueError
        If period or after is not a finite number > 0 (>= 0), or a pose has no inverse
        kinematics solution.
    """
    if not (np.isfinite(period) and period > 0 and np.isfinite(after) and after >= 0):
        raise ValueError(f'period must be > 0 and after >= 0 (s), got {period!r}, {after!r}')
    mass = plan.mass_at(0.0)
    task = plan.sample(0.0)[1]
    ik = inverse_kinematics(crane, (task[0], 0.0), mass, task[1], mode, hoist_length=task[2])
    plant = Plant(cfg, mass, (ik.p[0], ik.p[1], ik.theta, ik.hoist_length))
    plant.set_payouts(ik.unstretched)
    plant.settle()
    n = int(np.ceil((plan.duration + after) / period - 1e-9))
    times, payload = period * np.arange(1, n + 1), np.empty((n, 2))
    for k, t in enumerate(times):
        task, now = plan.sample(t)[1], plan.mass_at(t)
        if now != mass:
            mass = now
            plant.set_payload_mass(mass)
        ik = inverse_kinematics(crane, (task[0], 0.0), mass, task[1], mode,
                                theta_guess=ik.theta, hoist_length=task[2])
        plant.advance(ik.unstretched, period)
        payload[k] = plant.payload
    return times, payload


def place_sway(plan, times, payload, place):
    """Return (peak-to-peak x sway, distance of the mean from place) over the plan's last dwell.

    The window is the plan's last segment (a pick-and-place's wait at place), as the demo's
    ``residual_sway_mm`` and ``plant_error_at_place_mm`` are (m).
    """
    last = plan.segments[-1]
    window = (times > plan.duration - last.duration) & (times <= plan.duration + 1e-9)
    if not np.any(window):
        raise ValueError('the replay does not cover the plan\'s last segment')
    x = payload[window]
    return float(np.ptp(x[:, 0])), float(np.hypot(*(x.mean(axis=0) - np.asarray(place))))


__all__ = ['place_sway', 'replay']
