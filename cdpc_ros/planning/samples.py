# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A checked plan sampled at the control period: what the winches and the crane do at each sample.

The plan check (cdpc_ros.planning.trajectory.iter_check_plan) runs the compensated inverse
kinematics on every sample of a plan; :class:`PlanSamples` keeps what it found, so that nothing is
computed twice: the winch trajectory the kinematics node sends to the motor bridge whole
(:meth:`PlanSamples.winch_trajectory`), and what the node publishes while the bridge plays it
(:meth:`PlanSamples.pose`: the commanded platform, cable lengths and hoist at a time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SamplePose:
    """The commanded crane at one sample (the fields of an IKSolution the node publishes)."""

    motor_angles: np.ndarray     # rad, shape (3,)
    lengths: np.ndarray          # m, shape (3,)
    p: np.ndarray                # m, shape (2,)
    theta: float                 # rad
    hoist_length: float          # m
    payload_mass: float          # kg


@dataclass(frozen=True)
class PlanSamples:
    """Every sample of a checked plan (times s from the plan's start, SI units).

    Attributes
    ----------
    t : ndarray, shape (n,)
    q : ndarray, shape (n, 3)
        Winch angles (rad).
    lengths : ndarray, shape (n, 3)
        Cable lengths (m).
    p : ndarray, shape (n, 2)
        Platform reference point (m).
    theta : ndarray, shape (n,)
        Platform inclination (rad).
    hoist : ndarray, shape (n,)
        Hoist length (m).
    mass : ndarray, shape (n,)
        Payload mass (kg).
    """

    t: np.ndarray
    q: np.ndarray
    lengths: np.ndarray
    p: np.ndarray
    theta: np.ndarray
    hoist: np.ndarray
    mass: np.ndarray

    @property
    def duration(self) -> float:
        """Time of the last sample (s)."""
        return float(self.t[-1])

    def index(self, t: float) -> int:
        """Return the sample at or just before t (the first before 0, the last after the end)."""
        return int(min(max(np.searchsorted(self.t, t, side='right') - 1, 0), len(self.t) - 1))

    def pose(self, t: float) -> SamplePose:
        """Return the commanded crane at time t (the sample at or just before it)."""
        k = self.index(t)
        return SamplePose(self.q[k], self.lengths[k], self.p[k], float(self.theta[k]),
                          float(self.hoist[k]), float(self.mass[k]))

    def winch_trajectory(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (t, q, qd) for the motor bridge.

        Velocities by central differences, zero at both ends (a plan starts and ends at rest).
        """
        qd = np.gradient(self.q, self.t, axis=0)
        qd[0] = qd[-1] = 0.0
        return self.t, self.q, qd

    def between(self, t0: float, t1: float) -> np.ndarray:
        """Winch angles (rad) of the samples in [t0, t1], shape (k, 3)."""
        lo = np.searchsorted(self.t, t0, side='left')
        hi = np.searchsorted(self.t, t1, side='right')
        return self.q[lo:hi]


__all__ = ['PlanSamples', 'SamplePose']
