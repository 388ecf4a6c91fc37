# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What calibration estimates: one vector of the crane's, the homing's, the instrument's unknowns.

Each unknown has a name, a group, a unit and a scale (the size of its error on a lab crane, the
spreads of a crane as built): the fit and the identifiability analysis work in those scales.

- ``geometry`` (calibrated once): the exit points A_i, the platform anchors B_1 (B_2 follows at
  [2 r_p, 0]) and B_3, the hoist point H, each winch's drum radius r_w,i, the hoist drum r_h;
- ``mass`` (calibrated once): the platform's centre of mass c and mass m;
- ``zero`` (after every homing): each winch's angle offset dq_i (true angle minus the angle the
  drives file reads, rad) and hoist_zero_length h0;
- ``instrument`` (always): its frame's pose (T_x, T_y, T_a) in the base frame and the marker's
  offset (M_x, M_y) from the payload's reference point, as cdpc_ros.sim.observer defines them.
"""

from dataclasses import dataclass

import numpy as np

from cdpc_ros.model.params import CraneParams


@dataclass(frozen=True)
class Unknown:
    """One unknown: its name, group, unit and the scale of its error."""

    name: str
    group: str
    unit: str
    scale: float
    text: str


def unknowns(nominal: CraneParams, angles=None) -> list[Unknown]:
    """Return the unknowns of a crane, in the order of the vector.

    ``angles`` (shape (3,), rad): typical winch angles of the poses. A winch offset left by a
    homing with the nominal drum radius is off by the drum's error times the angle there (0.5 %
    of 60 rad is 0.3 rad) plus the homing's own error (0.02 rad): its scale.
    """
    mm = 0.005
    typical = np.zeros(3) if angles is None else np.abs(np.asarray(angles, float))
    out = []
    for i in range(3):
        for axis in 'xy':
            out.append(Unknown(f'A{i + 1}{axis}', 'geometry', 'm', mm, f'exit point A_{i + 1}'))
    for which in ('B1', 'B3'):
        for axis in 'xy':
            out.append(Unknown(f'{which}{axis}', 'geometry', 'm', mm, 'platform anchor point'))
    for axis in 'xy':
        out.append(Unknown(f'H{axis}', 'geometry', 'm', mm, 'hoist point H'))
    for i in range(3):
        out.append(Unknown(f'r_w{i + 1}', 'geometry', 'm', 0.005 * nominal.winch_radius[i],
                           f'winch {i + 1} drum radius'))
    out.append(Unknown('r_h', 'geometry', 'm', 0.01 * nominal.r_h, 'hoist drum radius'))
    for axis in 'xy':
        out.append(Unknown(f'c{axis}', 'mass', 'm', mm, "platform's centre of mass"))
    out.append(Unknown('m', 'mass', 'kg', 0.1 * nominal.mass, 'platform mass'))
    for i in range(3):
        out.append(Unknown(f'dq{i + 1}', 'zero', 'rad', 0.02 + 0.005 * float(typical[i]),
                           f'winch {i + 1} angle offset'))
    out.append(Unknown('h0', 'zero', 'm', mm, 'hoist_zero_length'))
    for axis in 'xy':
        out.append(Unknown(f'T{axis}', 'instrument', 'm', 0.01, "instrument frame's origin"))
    out.append(Unknown('Ta', 'instrument', 'rad', 0.01, "instrument frame's angle"))
    for axis in 'xy':
        out.append(Unknown(f'M{axis}', 'instrument', 'm', mm, 'marker offset'))
    return out


@dataclass(frozen=True)
class State:
    """The unknowns' values as the model uses them."""

    crane: CraneParams
    offsets: np.ndarray         # dq_i (rad)
    instrument: tuple           # (T_x, T_y, T_a)
    marker: tuple               # (M_x, M_y)


def pack(crane: CraneParams, offsets=(0.0, 0.0, 0.0), instrument=(0.0, 0.0, 0.0),
         marker=(0.0, 0.0)) -> np.ndarray:
    """Return the vector of unknowns (shape (28,), the order of :func:`unknowns`)."""
    return np.concatenate([crane.a.ravel(), crane.b[0], crane.b[2], crane.h, crane.winch_radius,
                           [crane.r_h], crane.c, [crane.mass], np.asarray(offsets, float),
                           [crane.hoist_zero_length], np.asarray(instrument, float),
                           np.asarray(marker, float)])


def unpack(nominal: CraneParams, x: np.ndarray) -> State:
    """Return the State of vector ``x`` (the crane's other parameters: ``nominal``'s).

    Raises
    ------
    ValueError
        If ``x`` is not a crane (cdpc_ros.model.params' rules).
    """
    x = np.asarray(x, float)
    b1 = x[6:8]
    anchors = [b1[0], b1[1], b1[0] + 2.0 * nominal.r_p, b1[1], x[8], x[9]]
    crane = nominal.replace(
        geometry__exit_points=x[0:6].tolist(), geometry__anchor_points=anchors,
        geometry__hoist_point=x[10:12].tolist(), winches__drum_radius=x[12:15].tolist(),
        geometry__hoist_drum_radius=float(x[15]), geometry__center_of_mass=x[16:18].tolist(),
        platform__mass=float(x[18]), geometry__hoist_zero_length=float(x[22]))
    return State(crane, x[19:22].copy(), tuple(x[23:26]), tuple(x[26:28]))


__all__ = ['pack', 'State', 'Unknown', 'unknowns', 'unpack']
