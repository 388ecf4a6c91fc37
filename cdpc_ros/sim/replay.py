# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A plan played on the plant as the kinematics node commands it, without ROS or real time.

Every control period the plan's task state goes through the compensated inverse kinematics.
:func:`replay` hands the unstretched cable lengths to the plant's winches, which pay out linearly
over the period; :func:`replay_through_drives` sends the winch angles as CSP targets through the
bridge's CANopen master to the simulated CiA 402 drives, whose actual positions pay out the
plant's cables (cdpc_ros.sim.crane in lockstep: one period per SYNC). The payload mass follows
the plan (the gripper). No timing jitter: what is left of the payload's sway is the plan's, the
model's and (through the drives) the protocol's, measured by physics that is not the
controller's (cdpc_ros.sim.plant).
"""

import numpy as np

from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.sim.plant import Plant

#: Heartbeat supervision of a lockstep replay (MasterConfig fields, s): the drives' of the
#: master (0x1016) and the master's of the drives.
LOCKSTEP_SUPERVISION = {'consumer_time': 5.0, 'heartbeat_timeout': 5.0}


def replay(crane, cfg, plan, mode='exact', period=0.005, after=0.0):
    """Play a plan on a plant settled at its start; return the payload along it.

    Parameters
    ----------
    crane : CraneParams
        The controller's model (its inverse kinematics commands the plant).
    cfg : cdpc_ros.sim.plant.PlantConfig
        The plant: the true crane.
    plan : cdpc_ros.planning.trajectory.Plan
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
    for k, ik in enumerate(_solutions(crane, plan, times, mode, mass, plant.set_payload_mass,
                                      ik.theta)):
        plant.advance(ik.unstretched, period)
        payload[k] = plant.payload
    return times, payload


def _solutions(crane, plan, times, mode, mass, set_mass, theta=None):
    """Yield the inverse kinematics of the plan at each time, set_mass(m) when its mass changes.

    Each solution starts from the last one's theta (the first from ``theta``).
    """
    for t in times:
        task, now = plan.sample(t)[1], plan.mass_at(t)
        if now != mass:
            mass = now
            set_mass(mass)
        ik = inverse_kinematics(crane, (task[0], 0.0), mass, task[1], mode, theta_guess=theta,
                                hoist_length=task[2])
        theta = ik.theta
        yield ik


def replay_through_drives(crane, cfg, configs, home, planning, payload_mass=0.0, mode='exact',
                          channel=None):
    """Power the simulated crane on at home, plan from there, and play the plan through drives.

    The crane powers on at rest near ``home`` (payload x, y and platform height, m); its pose
    from the drives' positions (forward kinematics, as the kinematics node starts) is the start
    of ``planning(start)``, which returns the Plan (task state ``(E_x, P_y, h_l)``). Each period
    of the master's rate the master sends a heartbeat, SYNC and the CSP targets of the plan's
    inverse kinematics, as the motor bridge does; the payload is measured after each SYNC.
    The crane's time is the SYNCs', not the wall clock's, so the heartbeats are supervised over
    LOCKSTEP_SUPERVISION (a slow inverse kinematics solution on a loaded machine is not a lost
    master).

    Returns ``(plan, times, payload)``: the plan, and as :func:`replay` returns them.

    Raises
    ------
    ValueError
        If a pose has no inverse kinematics solution; RuntimeError if a drive faults.
    """
    import time

    from cdpc_ros.canopen_master import cia402
    from cdpc_ros.sim.crane import lockstep_with_master

    channel = channel or f'cdpc_replay_{time.monotonic_ns()}'
    with lockstep_with_master(cfg, configs, channel, home=home, payload_mass=payload_mass,
                              master_options=LOCKSTEP_SUPERVISION) as (sim, master, held):
        q = np.array([c.to_rad(held[c.node_id]) for c in configs])
        fk = forward_kinematics(crane, q, payload_mass)
        plan = planning(np.array([fk.end_effector[0], fk.p[1], fk.hoist_length]))
        period = 1.0 / master.master.rate
        n = int(np.ceil(plan.duration / period - 1e-9))
        times, out = period * np.arange(1, n + 1), np.empty((n, 2))
        enable = {c.node_id: cia402.CW_ENABLE_OPERATION for c in configs}
        for k, ik in enumerate(_solutions(crane, plan, times, mode, payload_mass,
                                          sim.set_payload_mass)):
            master.heartbeat()
            master.send_cycle(enable, {c.node_id: c.to_counts(qi)
                                       for c, qi in zip(configs, ik.motor_angles)})
            out[k] = sim.measured()[1]
        faults = master.check(enabled=True)
        if faults:
            raise RuntimeError(f'the drives faulted: {faults}')
    return plan, times, out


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


__all__ = ['LOCKSTEP_SUPERVISION', 'place_sway', 'replay', 'replay_through_drives']
