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
from ruckig import ControlInterface, InputParameter, Result, Ruckig, RuckigError, Trajectory

from cdpc_ros.planning.path_check import check_arrays
from cdpc_ros.planning.samples import PlanSamples
from cdpc_ros.timing.loop import run_to_end
from cdpc_ros.model.kinematics import inverse_kinematics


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


class Reference:
    """An unshaped task-space motion: a ruckig trajectory, held at its ends outside [0, T]."""

    def __init__(self, trajectory):
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)

    def at(self, t):
        """Return position, velocity, acceleration at time t (arrays of 3)."""
        pos, vel, acc = self.trajectory.at_time(min(max(t, 0.0), self.duration))
        if t > self.duration or t < 0.0:
            vel, acc = [0.0] * 3, [0.0] * 3
        return np.array(pos), np.array(vel), np.array(acc)


class Spliced(Reference):
    """A reference that follows ``first`` until ``t_switch``, then ``second`` from its start."""

    def __init__(self, first, t_switch, second):
        self.first, self.t_switch, self.second = first, float(t_switch), second
        self.duration = self.t_switch + second.duration

    def at(self, t):
        """Return position, velocity, acceleration at time t."""
        if t < self.t_switch:
            return self.first.at(t)
        return self.second.at(t - self.t_switch)


@dataclass
class Segment:
    """One piece of a motion: a reference (None: a dwell at ``start``) with a payload.

    ``shaper`` (cdpc_ros.planning.shaping.impulses) convolves the E_x axis (0) of the reference:
    ``x(t) = sum_i A_i x_ref(t - t_i)``; the segment lasts the reference plus the shaper.
    """

    label: str
    start: np.ndarray
    end: np.ndarray
    payload_mass: float
    duration: float
    reference: object = None
    shaper: tuple = ((0.0, 1.0),)
    mass_end: float = None

    def mass_at(self, t):
        """Return the payload mass at t (kg).

        payload_mass, or ramped to mass_end over the segment (the hoist taking up a load).
        """
        if self.mass_end is None or self.duration <= 0:
            return self.payload_mass
        s = min(max(t / self.duration, 0.0), 1.0)
        return self.payload_mass + s * (self.mass_end - self.payload_mass)

    def sample(self, t):
        """Task position and velocity at time t in [0, duration]."""
        if self.reference is None:
            return self.start.copy(), np.zeros(3)
        t = min(max(t, 0.0), self.duration)
        pos, vel, _ = self.reference.at(t)
        if len(self.shaper) > 1:
            pos[0] = vel[0] = 0.0
            for ti, a in self.shaper:
                p, v, _ = self.reference.at(t - ti)
                pos[0] += a * p[0]
                vel[0] += a * v[0]
        return pos, vel

    def reference_state(self, t):
        """Return the unshaped reference's position, velocity and acceleration at t."""
        if self.reference is None:
            return self.start.copy(), np.zeros(3), np.zeros(3)
        return self.reference.at(t)

    @property
    def shaped(self):
        """Whether the E_x axis is shaped."""
        return len(self.shaper) > 1


@dataclass
class Plan:
    """A chain of segments; times are relative to the start of the plan."""

    segments: list = field(default_factory=list)

    @property
    def duration(self):
        """Return the total duration of the plan (s)."""
        return sum(s.duration for s in self.segments)

    def locate(self, t):
        """Return (index of the segment at time t, time within it); the last after the end."""
        for i, seg in enumerate(self.segments):
            if t <= seg.duration:
                return i, t
            t -= seg.duration
        return len(self.segments) - 1, self.segments[-1].duration

    def sample(self, t):
        """(segment, task position, task velocity) at time t; the last pose after the end."""
        i, ts = self.locate(t)
        seg = self.segments[i]
        pos, vel = seg.sample(ts)
        return seg, pos, vel

    def mass_at(self, t):
        """Return the payload mass at time t (kg)."""
        i, ts = self.locate(t)
        return self.segments[i].mass_at(ts)

    def stopped(self, t, limits, label='stopping'):
        """Bring this plan to a jerk-limited stop from time t: a new Plan, same time base.

        The segment running at t keeps its reference up to t, then stops from the reference's
        state there (ruckig, velocity interface, the task-space limits); its shaper goes on
        convolving, so a shaped motion is stopped shaped. Later segments are dropped.

        Raises
        ------
        ValueError
            If ruckig cannot plan the stop.
        """
        i, ts = self.locate(t)
        seg = self.segments[i]
        if seg.reference is None or ts >= seg.reference.duration:
            # at rest already (a dwell, or the reference is done and only shaping goes on)
            stop = Segment(label, seg.start, seg.end, seg.mass_at(ts), seg.duration,
                           seg.reference, seg.shaper)
            return Plan(self.segments[:i] + [stop])
        pos, vel, acc = seg.reference.at(ts)
        halt = Reference(_ruckig_stop(pos, vel, acc, limits, label))
        ref = Spliced(seg.reference, ts, halt)
        end, _, _ = halt.at(halt.duration)
        span = seg.shaper[-1][0]
        stop = Segment(label, seg.start, end, seg.mass_at(ts), ref.duration + span, ref,
                       seg.shaper)
        return Plan(self.segments[:i] + [stop])


#: ruckig results the Python binding's Result enum does not name (ruckig/result.hpp).
RUCKIG_CODES = {
    '-101': 'the trajectory duration exceeds ruckig\'s numerical limits (velocity, acceleration '
            'or jerk limits far too small for the distance)',
    '-104': 'a velocity, acceleration or jerk limit is zero',
}


def _ruckig(label, setup):
    otg = Ruckig(3)
    inp = InputParameter(3)
    setup(inp)
    traj = Trajectory(3)
    try:
        result = otg.calculate(inp, traj)
    except RuckigError as err:
        raise ValueError(f'cannot plan the {label} segment: {err}') from None
    except ValueError as err:   # a code the binding's Result enum lacks (ruckig's C++ has more)
        code = str(err).split()[0]
        why = RUCKIG_CODES.get(code, 'an error of ruckig without a name in its Python binding')
        raise ValueError(f'cannot plan the {label} segment: {why} (ruckig result {code}); '
                         'check the trajectory limits') from None
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f'cannot plan the {label} segment: ruckig returned {result}')
    return traj


def _ruckig_stop(pos, vel, acc, limits, label):
    """Plan a time-optimal jerk-limited stop (all axes together) from a moving state."""

    def setup(inp):
        inp.control_interface = ControlInterface.Velocity
        inp.current_position, inp.current_velocity = list(pos), list(vel)
        inp.current_acceleration = list(acc)
        inp.target_velocity = inp.target_acceleration = [0.0] * 3
        inp.max_velocity = list(limits.velocity)
        inp.max_acceleration = list(limits.acceleration)
        inp.max_jerk = list(limits.jerk)
    return _ruckig(label, setup)


def plan_segment(label, start, end, payload_mass, limits, shaper=None, mass_end=None):
    """Time-optimal jerk-limited segment from rest at start to rest at end.

    ``shaper``: impulses (cdpc_ros.planning.shaping) to convolve E_x with, or None. ``mass_end``:
    the payload mass ramps from payload_mass to it over the segment.

    Raises
    ------
    ValueError
        If ruckig cannot plan it (non-finite input, bad limits).
    """
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if np.allclose(start, end, atol=1e-12, rtol=0):
        return Segment(label, start, end, payload_mass, 0.0, mass_end=mass_end)

    def setup(inp):
        inp.current_position = start.tolist()
        inp.target_position = end.tolist()
        inp.current_velocity = inp.current_acceleration = [0.0] * 3
        inp.target_velocity = inp.target_acceleration = [0.0] * 3
        inp.max_velocity = list(limits.velocity)
        inp.max_acceleration = list(limits.acceleration)
        inp.max_jerk = list(limits.jerk)
    ref = Reference(_ruckig(label, setup))
    shaper = tuple(shaper) if shaper else ((0.0, 1.0),)
    return Segment(label, start, end, payload_mass, ref.duration + shaper[-1][0], ref, shaper,
                   mass_end)


def dwell(label, at, payload_mass, duration):
    """Hold the task position for duration seconds (a segment without motion)."""
    at = np.asarray(at, float)
    return Segment(label, at, at, payload_mass, float(duration))


@dataclass
class PlanCheck:
    """What sampling a plan through the inverse kinematics found, and every sample."""

    max_winch_velocity: float
    min_margin: float
    max_tension: float
    max_abs_theta: float
    samples: int
    plan_samples: PlanSamples = field(default=None, compare=False)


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
    return run_to_end(iter_check_plan(crane, plan, period, mode, theta_guess))


#: Time (s) over which a plan's winch angles are faded from where the winches hold to the
#: inverse kinematics of the plan (``start_q`` of :func:`iter_check_plan`).
FADE = 1.0


def fade(t, duration=FADE):
    """Return the share (1 to 0) of the start offset left at time t.

    A quintic with zero velocity and acceleration at both ends: its acceleration is at most
    5.78 / duration^2 of the offset.
    """
    s = min(max(t / duration, 0.0), 1.0)
    return 1.0 - s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def iter_check_plan(crane, plan, period, mode, theta_guess=None, chunk=4, start=0.0,
                    start_q=None):
    """Return :func:`check_plan` as a generator: it yields after every chunk samples.

    Its return value (``StopIteration.value``) is the PlanCheck; a violated limit raises the
    ValueError of check_plan. A control loop runs it in slices (cdpc_ros.timing.loop.IdleJob).
    ``start`` checks the plan from that time on (a stop spliced into a running plan).
    ``start_q``: where the winches hold (rad): the samples start there, the difference to the
    inverse kinematics of the plan's start (the compensation mode's model against the
    equilibrium the winches hold) faded out over :data:`FADE` s (or the plan, if shorter),
    and are checked so.
    """
    # every period from start, and the plan's end (a last step shorter than half a period is
    # dropped: the end takes its place)
    times = list(np.arange(start, plan.duration, period))
    if times and plan.duration - times[-1] < 0.5 * period and len(times) > 1:
        times.pop()
    times.append(plan.duration)
    n = len(times)
    weights = None if start_q is None else [
        fade(t - start, min(FADE, max(plan.duration - start, 1e-9))) for t in times]
    fast = yield from check_arrays(crane, plan, times, mode, theta_guess, start, weights,
                                   start_q)
    if fast is not None:        # every limit holds: the samples of the loop below, at once
        return PlanCheck(*fast)
    rows = {k: [] for k in ('q', 'lengths', 'p', 'theta', 'hoist', 'mass')}
    q_prev = qd_prev = offset = None
    t_prev = -math.inf
    vmax = tmax = thmax = 0.0
    margin = math.inf
    th = theta_guess
    for k, t in enumerate(times):
        if k and k % chunk == 0:
            yield k
        seg, s, _ = plan.sample(t)
        mass = plan.mass_at(t)
        try:
            ik = inverse_kinematics(crane, (s[0], 0.0), mass, s[1], mode,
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
        if start_q is not None:
            if offset is None:
                offset = np.asarray(start_q, float) - q
            q = q + fade(t - start, min(FADE, max(plan.duration - start, 1e-9))) * offset
        if np.any(q < crane.winch_min_angle) or np.any(q > crane.winch_max_angle):
            raise ValueError(f'{seg.label} at t = {t:.2f} s: winch angles '
                             f'{np.round(q, 2).tolist()} rad outside [{crane.winch_min_angle}, '
                             f'{crane.winch_max_angle}] rad')
        if q_prev is not None and t > t_prev:
            qd = (q - q_prev) / (t - t_prev)
            v = float(np.max(np.abs(qd)))
            if v > crane.winch_max_velocity:
                raise ValueError(f'{seg.label} at t = {t:.2f} s needs a winch velocity of '
                                 f'{v:.2f} rad/s, more than winches.max_velocity = '
                                 f'{crane.winch_max_velocity} rad/s: lower the trajectory limits')
            if qd_prev is not None:
                a = float(np.max(np.abs(qd - qd_prev))) / (t - t_prev)
                if a > crane.winch_max_acceleration:
                    raise ValueError(
                        f'{seg.label} at t = {t:.2f} s needs a winch acceleration of {a:.1f} '
                        f'rad/s^2, more than winches.max_acceleration = '
                        f'{crane.winch_max_acceleration} rad/s^2: lower the trajectory limits')
            vmax = max(vmax, v)
            qd_prev = qd
        q_prev, t_prev = q, t
        margin = min(margin, low, high)
        tmax = max(tmax, float(np.max(ik.tensions)))
        thmax = max(thmax, abs(ik.theta))
        for key, value in (('q', q), ('lengths', ik.lengths), ('p', ik.p), ('theta', ik.theta),
                           ('hoist', ik.hoist_length), ('mass', mass)):
            rows[key].append(value)
    fields = ('q', 'lengths', 'p', 'theta', 'hoist', 'mass')
    samples = PlanSamples(np.asarray(times, float) - start,
                          *(np.array(rows[k], float) for k in fields))
    return PlanCheck(vmax, margin, tmax, thmax, n, samples)
