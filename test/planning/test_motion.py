# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motion planning without ROS: input shaping, shaped and stopped segments, the planner.

The shapers are judged on a pendulum integrated here (scipy), not by their own formulas.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cdpc_ros.planning import shaping
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.timing.loop import run_to_end
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.params import GRAVITY
from cdpc_ros.planning.motion import MotionState, PICK_AND_PLACE_PHASES, Planner, TAKE_UP

LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


run = run_to_end          # the return value of a planning generator


def swing(segment, hoist, damping=0.0, settle=8.0):
    """Peak swing (m at the payload) after a segment, of a linear pendulum of length hoist whose
    pivot follows the segment's E_x: theta'' = -(g/l) theta - 2 zeta w theta' - x''/l."""
    w = math.sqrt(GRAVITY / hoist)
    dt = 1e-3

    def accel(t):
        return (segment.sample(t + dt)[1][0] - segment.sample(t - dt)[1][0]) / (2 * dt)

    def f(t, y):
        return [y[1], -w * w * y[0] - 2 * damping * w * y[1] - accel(t) / hoist]

    end = segment.duration
    sol = solve_ivp(f, (0.0, end + settle), [0.0, 0.0], max_step=2e-3, rtol=1e-9, atol=1e-12,
                    dense_output=True)
    t = np.linspace(end, end + settle, 4000)
    return hoist * float(np.max(np.abs(sol.sol(t)[0])))


def test_impulses_by_hand():
    assert shaping.impulses('none', 2.0) == [(0.0, 1.0)]
    assert shaping.impulses('zv', 2.0) == [(0.0, 0.5), (1.0, 0.5)]
    assert shaping.impulses('zvd', 2.0) == [(0.0, 0.25), (1.0, 0.5), (2.0, 0.25)]
    k = math.exp(-0.1 * math.pi / math.sqrt(0.99))
    (t0, a0), (t1, a1) = shaping.impulses('zv', 2.0, 0.1)
    assert (a0, a1) == pytest.approx((1 / (1 + k), k / (1 + k)))
    assert t1 == pytest.approx(1.0 / math.sqrt(0.99))
    assert shaping.pendulum_period(1.0) == pytest.approx(2 * math.pi / math.sqrt(GRAVITY))
    for bad in (('zx', 1.0, 0.0), ('zv', 0.0, 0.0), ('zv', 1.0, 1.0), ('zv', math.nan, 0.0)):
        with pytest.raises(ValueError):
            shaping.impulses(*bad)
    with pytest.raises(ValueError, match='hoist length'):
        shaping.pendulum_period(-1.0)


@pytest.mark.parametrize('kind, left', [('none', 1.0), ('zv', 1e-3), ('zvd', 1e-3)])
def test_shapers_cancel_the_swing_of_an_independent_pendulum(kind, left):
    """A 0.5 m traverse at 1.2 m hoist: the shaped ones leave under 0.1 % of the unshaped."""
    hoist = 1.2
    start, end = np.array([0.0, 2.4, hoist]), np.array([0.5, 2.4, hoist])
    unshaped = swing(tj.plan_segment('t', start, end, 0.0, LIMITS), hoist)
    assert unshaped > 0.02                     # the unshaped move does swing (tens of mm)
    shaper = shaping.impulses(kind, shaping.pendulum_period(hoist))
    seg = tj.plan_segment('t', start, end, 0.0, LIMITS, shaper)
    assert swing(seg, hoist) <= left * unshaped + 1e-6
    assert seg.duration == pytest.approx(
        tj.plan_segment('t', start, end, 0.0, LIMITS).duration + shaper[-1][0])


def test_zvd_is_robust_to_a_frequency_error_and_zv_is_not():
    """The pendulum 5 % longer than the shaper assumes (the residual curve of the shapers)."""
    hoist = 1.0
    start, end = np.array([0.0, 2.4, hoist]), np.array([0.6, 2.4, hoist])
    unshaped = swing(tj.plan_segment('t', start, end, 0.0, LIMITS), 1.05 * hoist)
    left = {}
    for kind in ('zv', 'zvd'):
        shaper = shaping.impulses(kind, shaping.pendulum_period(hoist))
        seg = tj.plan_segment('t', start, end, 0.0, LIMITS, shaper)
        left[kind] = swing(seg, 1.05 * hoist) / unshaped
        period = shaping.pendulum_period(1.05 * hoist)
        assert left[kind] <= shaping.residual(shaper, period) * 1.5 + 1e-3
    assert left['zvd'] < 0.2 * left['zv'] and left['zv'] > 0.03


def _ltv_residual(segment, omega, settle=0.5):
    """Swing amplitude (m) left after a segment by an independent time-varying pendulum.

    x'' = w(t)^2 (X(t) - x), X the segment's E_x, integrated by scipy; the amplitude after the
    end is sqrt((x - X)^2 + (x' / w)^2).
    """
    def f(t, y):
        return [y[1], omega(t) ** 2 * (segment.sample(t)[0][0] - y[0])]

    x0 = segment.sample(0.0)[0][0]
    end = segment.duration + settle
    sol = solve_ivp(f, (0.0, end), [x0, 0.0], max_step=2e-3, rtol=1e-10, atol=1e-12)
    x, v = sol.y[:, -1]
    return math.hypot(x - segment.sample(end)[0][0], v / omega(end))


def test_zv_on_a_schedule_cancels_a_pendulum_whose_period_changes():
    """The frequency falls by 0.6 % along a 0.9 m traverse at 1.75 m hoist: the ZV shaper for
    the mean period leaves a swing, the scheduled ZV under 5 % of it. With a constant frequency
    the scheduled ZV is the classic one."""
    hoist = 1.75
    start, end = np.array([-0.45, 2.4, hoist]), np.array([0.45, 2.4, hoist])
    ref = tj.plan_segment('t', start, end, 0.0, LIMITS).reference
    w0 = math.sqrt(GRAVITY / hoist)
    span = ref.duration + 1.5

    def omega(t):
        return w0 * (1.0 - 0.006 * min(max(t / span, 0.0), 1.0))

    plain = shaping.impulses('zv', 2 * math.pi / omega(0.5 * span))

    def segment(shaper):
        return tj.Segment('t', start, end, 0.0, ref.duration + shaper[-1][0], ref, tuple(shaper))

    step = 0.005
    t = step * np.arange(int((ref.duration + 2.0) / step) + 1)
    samples = np.array([ref.at(min(ti, ref.duration))[0][0] for ti in t])
    midpoints = np.array([omega(ti + 0.5 * step) for ti in t[:-1]])
    scheduled = shaping.zv_on_schedule(samples, midpoints, step, plain)
    assert len(scheduled) == 2 and scheduled[0][0] == 0.0
    assert sum(a for _, a in scheduled) == pytest.approx(1.0, abs=1e-12)
    unshaped = _ltv_residual(tj.Segment('t', start, end, 0.0, ref.duration, ref), omega)
    left_plain = _ltv_residual(segment(plain), omega)
    left = _ltv_residual(segment(scheduled), omega)
    assert unshaped > 0.05 and left_plain > 5e-4
    assert left < 0.05 * left_plain
    # one frequency: A = 1/2, d = half its period
    constant = shaping.zv_on_schedule(samples, np.full(t.size - 1, w0), step, plain)
    assert constant[1][1] == pytest.approx(0.5, abs=1e-4)
    assert constant[1][0] == pytest.approx(math.pi / w0, rel=1e-4)


@pytest.mark.parametrize('args, words', [
    ((np.zeros(401), np.full(400, 3.0), 0.005, shaping.impulses('zvd', 2.0)), 'two impulses'),
    ((np.zeros(401), np.full(400, 3.0), 0.0, shaping.impulses('zv', 2.0)), 'step must be > 0'),
    ((np.zeros(401), np.full(401, 3.0), 0.005, shaping.impulses('zv', 2.0)), 'shape'),
    ((np.zeros((2, 3)), np.full(2, 3.0), 0.005, shaping.impulses('zv', 2.0)), 'shape'),
    ((np.zeros(401), np.full(400, -3.0), 0.005, shaping.impulses('zv', 2.0)), 'finite and > 0'),
    ((np.full(401, math.nan), np.full(400, 3.0), 0.005, shaping.impulses('zv', 2.0)), 'finite'),
    ((np.linspace(0, 1, 401), np.full(400, 3.0), 0.005, shaping.impulses('zv', 2.0)),
     'held at its end for 1.300 s'),
    ((np.zeros(201), np.full(200, 3.0), 0.005, shaping.impulses('zv', 2.0)), 'held at its end'),
])
def test_zv_on_a_schedule_refuses_bad_input(args, words):
    with pytest.raises(ValueError, match=words):
        shaping.zv_on_schedule(*args)


def test_zv_on_a_schedule_keeps_the_guess_when_nothing_moves():
    guess = shaping.impulses('zv', 2.0)
    assert shaping.zv_on_schedule(np.full(401, 0.2), np.full(400, 3.0), 0.005, guess) == guess


def test_a_shaped_reference_keeps_its_limits_and_ends_where_it_should():
    start, end = np.array([-0.4, 2.4, 1.1]), np.array([0.5, 2.3, 1.1])
    seg = tj.plan_segment('t', start, end, 0.0, LIMITS, shaping.impulses('zv', 2.1))
    t = np.arange(0.0, seg.duration, 1e-3)
    x = np.array([seg.sample(ti)[0] for ti in t])
    v = np.gradient(x, t, axis=0)
    a = np.gradient(v, t, axis=0)
    assert np.all(np.abs(v) <= np.array(LIMITS.velocity) * 1.01)
    assert np.all(np.abs(a) <= np.array(LIMITS.acceleration) * 1.05)
    assert np.allclose(seg.sample(seg.duration)[0], end, atol=1e-9)
    # only E_x is shaped: P_y reaches its end by the reference's own duration
    ref_end = seg.duration - 1.05
    assert seg.sample(ref_end)[0][1] == pytest.approx(2.3, abs=1e-9)
    assert seg.sample(ref_end)[0][0] < 0.5 - 1e-3


@pytest.mark.parametrize('shaped', [False, True])
def test_a_stop_is_jerk_limited_continuous_and_at_rest(shaped):
    start, end = np.array([-0.6, 2.4, 1.0]), np.array([0.6, 2.4, 1.0])
    shaper = shaping.impulses('zv', 2.0) if shaped else None
    plan = tj.Plan([tj.plan_segment('traverse', start, end, 2.0, LIMITS, shaper)])
    tc = 1.3
    stop = plan.stopped(tc, LIMITS)
    dt = 1e-3
    t = np.arange(0.0, stop.duration + 0.5, dt)
    x = np.array([stop.sample(ti)[1][0] for ti in t])
    before = np.array([plan.sample(ti)[1][0] for ti in t[t <= tc]])
    assert np.allclose(x[:len(before)], before)                    # same plan up to tc
    v = np.array([stop.sample(ti)[2][0] for ti in t])
    a = np.gradient(v, dt)
    j = np.gradient(a, dt)
    assert np.max(np.abs(a)) <= LIMITS.acceleration[0] * 1.05
    assert np.max(np.abs(j[5:-5])) <= LIMITS.jerk[0] * 1.1 * (1.0 if not shaped else 1.0)
    assert np.all(np.abs(v[t >= stop.duration]) < 1e-12)
    assert stop.segments[-1].label == 'stopping'
    assert stop.duration < plan.duration
    assert stop.mass_at(tc) == 2.0


def test_check_plan_from_a_time_checks_only_what_follows(crane):
    """Up through the ceiling and back: the check from the last 0.1 s passes."""
    hold = inverse_kinematics(crane, (0.0, 1.4), 0.0, 2.4)
    low, high = [0.0, 2.4, hold.hoist_length], [0.0, 3.2, hold.hoist_length]
    plan = tj.Plan([tj.plan_segment('out', low, high, 0.0, LIMITS),
                    tj.plan_segment('back', high, low, 0.0, LIMITS)])
    with pytest.raises(ValueError, match='out at t ='):
        tj.check_plan(crane, plan, 0.005, 'exact')
    check = run(tj.iter_check_plan(crane, plan, 0.005, 'exact', start=plan.duration - 0.1))
    assert check.samples == 21


@pytest.fixture(scope='module')
def planner(crane):
    return Planner(crane, 'exact', LIMITS, 'zv')


def _start(planner):
    return planner.task_point((-0.5, 0.9), 0.0, 2.4)[0]


def test_a_pick_and_place_plan(planner, crane):
    plan = run(planner.pick_and_place(_start(planner), 0.0, (-0.5, 0.6), (0.45, 0.9), 5.0))
    labels = [s.label for s in plan.segments]
    assert tuple(labels) == PICK_AND_PLACE_PHASES
    shaped = [s.label for s in plan.segments if s.shaped]
    assert shaped == ['traverse to place']            # the only horizontal travel here
    take = plan.segments[4]
    assert take.duration >= TAKE_UP
    assert take.mass_at(0.0) == 0.0 and take.mass_at(take.duration) == 5.0
    # every sample passes the limits; the payload ends on the place point
    check = tj.check_plan(crane, plan, 0.005, 'exact')
    assert check.min_margin > 0
    _, task, _ = plan.sample(plan.duration)
    ik = inverse_kinematics(crane, (task[0], 0.0), 5.0, task[1], 'exact', hoist_length=task[2])
    rot = np.array([[math.cos(ik.theta), -math.sin(ik.theta)],
                    [math.sin(ik.theta), math.cos(ik.theta)]])
    e = ik.p + rot @ crane.h - [0, ik.hoist_length]
    assert np.hypot(*(e - [0.45, 0.9])) < 1e-9


def test_a_move_plan_and_its_shaper(planner):
    start = _start(planner)
    plan, ik = run(planner.move(start, (0.4, 1.0), 5.0))
    # up first (the hoist shortens), unshaped; then the traverse at one hoist length, shaped
    hoist, traverse = plan.segments
    assert (hoist.label, traverse.label) == ('hoist', 'traverse')
    assert not hoist.shaped and hoist.start[0] == hoist.end[0] == start[0]
    assert hoist.end[2] < hoist.start[2]
    assert traverse.shaped and len(traverse.shaper) == 2
    assert traverse.start[2] == traverse.end[2] == pytest.approx(ik.hoist_length)
    # ZV: the second impulse half a swing period later; the compliant hoist point makes the
    # period 0.05 to 0.75 % longer than the rigid pendulum's (motion.swing_period)
    rigid = shaping.pendulum_period(ik.hoist_length)
    assert rigid / 2 < traverse.shaper[1][0] < 1.01 * rigid / 2
    vertical, _ = run(planner.move(_start(planner), (-0.5, 0.7), 0.0))
    assert not vertical.segments[0].shaped


@pytest.mark.parametrize('call, words', [
    (lambda p, s: p.move(s, (math.nan, 1.0), 1.0), 'target x must be finite'),
    (lambda p, s: p.move(s, (0.0, 1.0), -2.0), 'payload mass must be >= 0'),
    (lambda p, s: p.move(s, (0.0, 1.0), 99.0), 'exceeds the rating'),
    (lambda p, s: p.move(s, (1.0,), 1.0), 'target must be a point'),
    (lambda p, s: p.move(s, (0.0, 1.0, 2.0), 1.0), 'target must be a point'),
    (lambda p, s: p.move(s, (0.0, 1.0), 1.0, math.inf), 'platform height must be finite'),
    (lambda p, s: p.pick_and_place(s, 0.0, (0, 1), (0, math.nan), 1.0), 'place y must be finite'),
    (lambda p, s: p.pick_and_place(s, 0.0, (0, 1), (0, 1), 1.0, math.nan), 'clearance'),
    (lambda p, s: p.pick_and_place(s, -1.0, (0, 1), (0, 1), 1.0), 'payload on the hook'),
])
def test_bad_requests_say_what_is_wrong(planner, call, words):
    with pytest.raises(ValueError, match=words):
        run(call(planner, _start(planner)))


def test_bad_planner_settings(crane):
    with pytest.raises(ValueError, match='compensation'):
        Planner(crane, 'guess', LIMITS)
    with pytest.raises(ValueError, match='sway_shaping'):
        Planner(crane, 'exact', LIMITS, 'zz')
    with pytest.raises(ValueError, match='clearance and dwell'):
        Planner(crane, 'exact', LIMITS, dwell=-1.0)


def test_motion_states_are_the_messages_constants():
    """MotionState values are MotionStatus's documented constants (read from the .msg)."""
    import os
    import re

    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    text = open(os.path.join(here, 'cdpc_interfaces', 'msg', 'MotionStatus.msg')).read()
    constants = dict(re.findall(r'^string (\w+)="(\w+)"', text, re.M))
    assert constants == {s.name: s.value for s in MotionState}
