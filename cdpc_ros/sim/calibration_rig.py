# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A true crane measured for calibration, and judged after it, without ROS (as scripts do).

The controller's crane commands each pose with its own model; the true crane's winches pay the
cables out (cdpc_ros.sim.true_crane.TrueCrane.payouts) and the MuJoCo plant of the true crane
file settles there. :func:`measure` returns what the crane would measure at each pose (the
drives' angles, the tensions with their noise, the instrument's view with its noise);
:func:`placement_errors` how far the settled payload lands from each target, as
scripts/sensitivity_table.py judges a model error.
"""

import numpy as np

from cdpc_ros.calibration.fit import Pose
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.planning.motion import swing_period
from cdpc_ros.sim.observer import to_frame
from cdpc_ros.sim.plant import Plant


def settle(plant_cfg, true, angles, payload_mass, start):
    """Return the plant settled at the true pay-outs of the drives' ``angles`` (rad)."""
    plant = Plant(plant_cfg, payload_mass, start)
    plant.set_payouts(true.payouts(angles))
    plant.settle(60.0)
    return plant


def _start(ik):
    return ik.p[0], ik.p[1], ik.theta, ik.hoist_length


def measure(nominal, true, plant_cfg, targets, observer, tension_noise=0.5, tensions=True,
            seed=0, periods=1):
    """Return the Poses measured at ``targets`` ((x, y, platform height, payload mass) each).

    ``nominal`` commands them (exact compensation); ``observer`` (an ObserverConfig) is the
    instrument, its noise drawn from ``seed``; it sees the platform too with
    ``observer.platform``. As the procedure does (cdpc_ros.client.calibrate), each pose
    averages the instrument's observations over ``periods`` swing periods of the payload there
    (``observer.rate`` a second): the noise of each observation over the square root of their
    number.
    """
    rng = np.random.default_rng(seed)
    out = []
    for x, y, py, ml in targets:
        ik = inverse_kinematics(nominal, (x, y), ml, py, 'exact')
        plant = settle(plant_cfg, true, ik.motor_angles, ml, _start(ik))
        n = max(1, int(periods * swing_period(nominal, ik, ml) * observer.rate))
        noise = observer.noise / np.sqrt(n)
        seen = to_frame(observer.pose, plant.payload + np.asarray(observer.marker)) \
            + rng.normal(0.0, noise, 2)
        t = plant.tensions + rng.normal(0.0, tension_noise, 3) if tensions else None
        platform = None
        if observer.platform:
            p, theta = plant.pose
            platform = np.append(to_frame(observer.pose, p) + rng.normal(0.0, noise, 2),
                                 theta - observer.pose[2]
                                 + rng.normal(0.0, observer.angle_noise / np.sqrt(n)))
        out.append(Pose(ik.motor_angles.copy(), float(ml), seen, t, platform, n))
    return out


def random_targets(crane, count, seed, masses=(0.0, 2.0, 5.0), heights=(2.0, 2.7)):
    """Return ``count`` targets (x, y, platform height, payload mass) the nominal crane holds.

    Uniform over the frame (0.15 m in from its sides, from 0.3 m above the floor to 0.4 m below
    the platform), the platform height uniform in ``heights``, the mass one of ``masses``;
    a draw the crane cannot hold (cdpc_ros.calibration.poses.holds) is drawn again.
    """
    from cdpc_ros.calibration.poses import holds

    rng = np.random.default_rng(seed)
    x_lo, x_hi = crane.frame_x
    out = []
    while len(out) < count:
        py = rng.uniform(*heights)
        t = (rng.uniform(x_lo + 0.15, x_hi - 0.15), rng.uniform(0.3, py - 0.4), py,
             float(rng.choice(masses)))
        if holds(crane, t):
            out.append(t)
    return out


def placement_errors(crane, offsets, true, plant_cfg, targets):
    """Return each target's payload error (m) when ``crane`` commands it.

    ``offsets``: the winch offsets the controller's drives file adds to what it read before
    (rad, a calibration's estimate; zero for the nominal files): the drives are told the model's
    angles minus them in the old reading, which the true winches turn into their cables.
    """
    out = []
    for x, y, py, ml in targets:
        ik = inverse_kinematics(crane, (x, y), ml, py, 'exact')
        plant = settle(plant_cfg, true, ik.motor_angles - np.asarray(offsets), ml, _start(ik))
        out.append(float(np.hypot(*(plant.payload - (x, y)))))
    return np.array(out)


__all__ = ['measure', 'placement_errors', 'random_targets', 'settle']
