# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The plan check in arrays against the check sample by sample, on the demo's pick-and-place."""

import numpy as np
import pytest

from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.motion import Planner
from cdpc_ros.planning.path_check import check_arrays
from cdpc_ros.timing.loop import run_to_end

START, PICK, PLACE = (-0.5, 0.9), (-0.5, 0.6), (0.45, 0.9)
LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


@pytest.fixture(scope='module')
def plan(crane):
    planner = Planner(crane, 'exact', LIMITS, 'zv')
    start, _ = planner.task_point(START, 0.0, planner.travel_height)
    return run_to_end(planner.pick_and_place(start, 0.0, PICK, PLACE, 5.0))


def test_every_5_ms_sample_is_the_scalar_inverse_kinematics_chained(crane, plan):
    check = tj.check_plan(crane, plan, 0.005, 'exact')
    samples = check.plan_samples
    assert check.samples == len(samples.t) > 3800
    th, q = None, []
    for t in samples.t:
        _, s, _ = plan.sample(t)
        ik = inverse_kinematics(crane, (s[0], 0.0), plan.mass_at(t), s[1], 'exact',
                                theta_guess=th, hoist_length=s[2])
        th = ik.theta
        q.append(ik.motor_angles)
    assert np.abs(np.array(q) - samples.q).max() < 1e-9
    # the figures of the check, from those samples
    qd = np.diff(samples.q, axis=0) / np.diff(samples.t)[:, None]
    assert check.max_winch_velocity == pytest.approx(np.abs(qd).max(), rel=1e-9)
    assert check.max_abs_theta == pytest.approx(np.abs(samples.theta).max(), rel=1e-9)


def _by_sample(monkeypatch):
    """Make iter_check_plan check sample by sample (its loop, as for a plan the arrays refuse)."""
    def refuse(*args):
        return None
        yield   # a generator, as check_arrays is

    monkeypatch.setattr(tj, 'check_arrays', refuse)


@pytest.mark.parametrize('start', [0.0, 2.0])
def test_the_arrays_give_what_the_sample_by_sample_check_finds(crane, plan, monkeypatch, start):
    """Whole, and from 2 s on with the winches holding 10 mrad off the plan (start_q)."""
    held = inverse_kinematics(crane, (plan.sample(start)[1][0], 0.0), plan.mass_at(start),
                              plan.sample(start)[1][1], 'exact',
                              hoist_length=plan.sample(start)[1][2]).motor_angles + 0.01
    fast = run_to_end(tj.iter_check_plan(crane, plan, 0.005, 'exact', start=start,
                                         start_q=held))
    _by_sample(monkeypatch)
    slow = run_to_end(tj.iter_check_plan(crane, plan, 0.005, 'exact', start=start,
                                         start_q=held))
    assert fast.samples == slow.samples
    for name in ('max_winch_velocity', 'min_margin', 'max_tension', 'max_abs_theta'):
        assert getattr(fast, name) == pytest.approx(getattr(slow, name), rel=1e-9, abs=1e-9)
    for name in ('t', 'q', 'lengths', 'p', 'theta', 'hoist', 'mass'):
        assert np.abs(getattr(fast.plan_samples, name)
                      - getattr(slow.plan_samples, name)).max() < 1e-9, name
    assert np.abs(fast.plan_samples.q[0] - held).max() < 1e-12   # it starts where they hold


def test_a_plan_over_a_limit_is_refused_naming_the_sample_and_the_limit(crane, plan):
    slow_winches = crane.replace(winches__max_velocity=1.0)
    times = [0.0, 5.0, 5.01]
    assert run_to_end(check_arrays(slow_winches, plan, times, 'exact', None, 0.0, None,
                                   None)) is None
    with pytest.raises(ValueError, match=r'at t = \d+\.\d\d s needs a winch velocity of '
                       r'.* more than winches.max_velocity = 1.0 rad/s'):
        tj.check_plan(slow_winches, plan, 0.005, 'exact')
