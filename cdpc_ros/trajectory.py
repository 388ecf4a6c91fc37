# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Jerk-limited task-space motion (ruckig) and its check against the crane's limits.

Task space: ``s = (payload x E_x, platform height P_y, hoist length h_l)``. A motion is a chain of
segments, each a time-optimal ruckig trajectory from rest to rest (or a dwell), carrying a payload
mass. :func:`check_plan` samples the whole plan at the control period, runs the compensated inverse
kinematics on every sample and refuses the plan if a sample leaves the frame, a tension leaves
[t_min, t_max], a winch angle leaves its range or a winch turns faster than its limit.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from .model.kinematics import inverse_kinematics


@dataclass
class Limits:
    """Task-space limits: velocity, acceleration, jerk of (E_x, P_y, h_l), SI units."""

    velocity: tuple
    acceleration: tuple
    jerk: tuple

    def __post_init__(self):
        for name in ('velocity', 'acceleration', 'jerk'):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                raise ValueError(f'trajectory.max_{name} must be three positive numbers, got {v}')


@dataclass
class Segment:
    """One piece of a motion: a ruckig trajectory (or a dwell at ``start``) with a payload."""

    label: str
    start: np.ndarray
    end: np.ndarray
    payload_mass: float
    duration: float
    trajectory: object = None

    def sample(self, t):
        """Task position and velocity at time t in [0, duration]."""
        if self.trajectory is None:
            return self.start.copy(), np.zeros(3)
        pos, vel, _ = self.trajectory.at_time(min(max(t, 0.0), self.duration))
        return np.array(pos), np.array(vel)


@dataclass
class Plan:
    """A chain of segments; times are relative to the start of the plan."""

    segments: list = field(default_factory=list)

    @property
    def duration(self):
        """Return the total duration of the plan (s)."""
        return sum(s.duration for s in self.segments)

    def sample(self, t):
        """(segment, task position, task velocity) at time t; the last pose after the end."""
        for seg in self.segments:
            if t <= seg.duration:
                pos, vel = seg.sample(t)
                return seg, pos, vel
            t -= seg.duration
        seg = self.segments[-1]
        return seg, seg.end.copy(), np.zeros(3)


def plan_segment(label, start, end, payload_mass, limits):
    """Time-optimal jerk-limited segment from rest at start to rest at end.

    Raises
    ------
    ValueError
        If ruckig cannot plan it (non-finite input, bad limits).
    """
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if np.allclose(start, end, atol=1e-12, rtol=0):
        return Segment(label, start, end, payload_mass, 0.0)
    otg = Ruckig(3)
    inp = InputParameter(3)
    inp.current_position = start.tolist()
    inp.target_position = end.tolist()
    inp.current_velocity = inp.current_acceleration = [0.0] * 3
    inp.target_velocity = inp.target_acceleration = [0.0] * 3
    inp.max_velocity = list(limits.velocity)
    inp.max_acceleration = list(limits.acceleration)
    inp.max_jerk = list(limits.jerk)
    traj = Trajectory(3)
    try:
        result = otg.calculate(inp, traj)
    except RuckigError as err:
        raise ValueError(f'cannot plan the {label} segment: {err}') from None
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f'cannot plan the {label} segment: ruckig returned {result}')
    return Segment(label, start, end, payload_mass, float(traj.duration), traj)


def dwell(label, at, payload_mass, duration):
    """Hold the task position for duration seconds (a segment without motion)."""
    at = np.asarray(at, float)
    return Segment(label, at, at, payload_mass, float(duration))


@dataclass
class PlanCheck:
    """What sampling a plan through the inverse kinematics found."""

    max_winch_velocity: float
    min_margin: float
    max_tension: float
    max_abs_theta: float
    samples: int


def check_plan(crane, plan, period, mode, theta_guess=None):
    """Sample a plan every period through the compensated IK and check every limit.

    Returns
    -------
    PlanCheck

    Raises
    ------
    ValueError
        Naming the segment, the time and the limit that is violated.
    """
    steps = iter_check_plan(crane, plan, period, mode, theta_guess)
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def iter_check_plan(crane, plan, period, mode, theta_guess=None, chunk=4):
    """Return :func:`check_plan` as a generator: it yields after every chunk samples.

    Its return value (``StopIteration.value``) is the PlanCheck; a violated limit raises the
    ValueError of check_plan. A control loop runs it in slices (cdpc_ros.loop.IdleJob).
    """
    n = max(2, int(math.ceil(plan.duration / period)) + 1)
    q_prev = None
    vmax = tmax = thmax = 0.0
    margin = math.inf
    th = theta_guess
    for k in range(n):
        if k and k % chunk == 0:
            yield k
        t = min(k * period, plan.duration)
        seg, s, _ = plan.sample(t)
        try:
            ik = inverse_kinematics(crane, (s[0], 0.0), seg.payload_mass, s[1], mode,
                                    theta_guess=th, hoist_length=s[2])
        except ValueError as err:
            raise ValueError(f'{seg.label} at t = {t:.2f} s: {err}') from None
        th = ik.theta if mode != 'none' else None
        low = float(np.min(ik.tensions - crane.t_min))
        high = float(np.min(crane.t_max - ik.tensions))
        if low < 0 or high < 0:
            raise ValueError(f'{seg.label} at t = {t:.2f} s leaves the static workspace: tensions '
                             f'{np.round(ik.tensions, 2).tolist()} N outside [{crane.t_min}, '
                             f'{crane.t_max}] N')
        q = ik.motor_angles
        if np.any(q < crane.winch_min_angle) or np.any(q > crane.winch_max_angle):
            raise ValueError(f'{seg.label} at t = {t:.2f} s: winch angles '
                             f'{np.round(q, 2).tolist()} rad outside [{crane.winch_min_angle}, '
                             f'{crane.winch_max_angle}] rad')
        if q_prev is not None:
            v = float(np.max(np.abs(q - q_prev))) / period
            if v > crane.winch_max_velocity:
                raise ValueError(f'{seg.label} at t = {t:.2f} s needs a winch velocity of '
                                 f'{v:.2f} rad/s, more than winches.max_velocity = '
                                 f'{crane.winch_max_velocity} rad/s: lower the trajectory limits')
            vmax = max(vmax, v)
        q_prev = q
        margin = min(margin, low, high)
        tmax = max(tmax, float(np.max(ik.tensions)))
        thmax = max(thmax, abs(ik.theta))
    return PlanCheck(vmax, margin, tmax, thmax, n)
