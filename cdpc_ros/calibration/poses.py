# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Which poses to measure: a set spread over the static workspace, and what it can identify.

:func:`spread` lays the payload targets on columns across the frame at four levels, each with
the platform at a height of its own (low payload under a low platform, high payload under a
high one, and the two crossed), once per reference payload mass; a target is kept where the
nominal crane holds it (:func:`holds`). :func:`condition` says what a set can identify: the
condition number of the scaled Jacobian of its measurements, the degeneracies held and the
combinations it leaves near nominal (cdpc_ros.calibration.fit.identifiability).
"""

import numpy as np

from cdpc_ros.calibration.fit import identifiability, Model, Noise, Pose
from cdpc_ros.calibration.unknowns import pack, unknowns
from cdpc_ros.model.kinematics import inverse_kinematics

#: (payload height, platform height) of each level of :func:`spread` (m).
LEVELS = ((0.4, 1.9), (0.9, 2.3), (1.5, 2.6), (0.6, 2.7))


def holds(crane, target):
    """Return True if the nominal crane holds ``target`` (x, y, platform height, payload mass).

    The exact compensation's inverse kinematics solves, every tension lies within [t_min, t_max]
    and every winch angle within its limits.
    """
    x, y, py, ml = target
    try:
        ik = inverse_kinematics(crane, (x, y), ml, py, 'exact')
    except ValueError:
        return False
    q = ik.motor_angles
    return bool(np.all((ik.tensions >= crane.t_min) & (ik.tensions <= crane.t_max))
                and np.all((q > crane.winch_min_angle) & (q < crane.winch_max_angle)))


def spread(crane, masses, columns=5, levels=LEVELS, margin=0.3):
    """Return the targets (x, y, platform height, payload mass) of a spread pose set.

    ``columns`` payload x evenly from ``margin`` m inside one side of the frame to as far inside
    the other, at each of ``levels``, for each payload mass in ``masses``; those the nominal
    crane cannot hold are left out. In the order a crane measures them: one mass after the
    other (a person hangs each once), every other mass's poses in reverse, so that the next
    mass is hung where the last pose of the one before stood.
    """
    x_lo, x_hi = crane.frame_x
    grid = [(float(x), float(y), float(py))
            for x in np.linspace(x_lo + margin, x_hi - margin, columns) for y, py in levels]
    out = []
    for k, ml in enumerate(masses):
        held = [(*g, float(ml)) for g in grid if holds(crane, (*g, float(ml)))]
        out += held[::-1] if k % 2 else held
    return out


def condition(crane, targets, instrument, marker, noise=Noise(), tensions=True,
              platform=False, samples=1):
    """Return what measuring ``targets`` can identify: (condition number, held, weak).

    ``held`` and ``weak`` are cdpc_ros.calibration.fit.identifiability's, at the nominal crane;
    ``tensions``, ``platform``: whether the poses will have the tensions, the platform seen;
    ``samples``: the instrument's observations each pose will average (one number, or one per
    target).
    """
    typical = np.mean([inverse_kinematics(crane, t[:2], t[3], t[2], 'exact').motor_angles
                       for t in targets], axis=0)
    us = unknowns(crane, typical)
    scales = np.array([u.scale for u in us])
    poses = []
    counts = np.broadcast_to(np.asarray(samples, int), (len(targets),))
    for (x, y, py, ml), n in zip(targets, counts):
        ik = inverse_kinematics(crane, (x, y), ml, py, 'exact')
        # the Jacobian is the model's: what is measured does not enter it
        poses.append(Pose(ik.motor_angles, ml, np.zeros(2), ik.tensions if tensions else None,
                          np.zeros(3) if platform else None, int(n)))
    model = Model(crane, poses, pack(crane, (0, 0, 0), instrument, marker), noise)
    jac = model.jacobian(model.x0, scales, central=True) * scales
    held, weak, _, number = identifiability(jac, [u.name for u in us], np.ones(len(us), bool))
    return number, held, weak


__all__ = ['condition', 'holds', 'LEVELS', 'spread']
