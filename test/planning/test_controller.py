# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's motion controller and winch-state check, with time passed in."""

import math

import numpy as np
import pytest

from cdpc_ros.planning import trajectory as tj
from cdpc_ros.timing.loop import run_to_end
from cdpc_ros.planning.controller import MotionController
from cdpc_ros.planning.tracking import CommandLog, WinchWatch
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.planning.motion import MotionState, Planner

LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
RATE = 200.0
T = 1.0 / RATE


run = run_to_end          # the return value of a planning generator


@pytest.fixture
def ctl(crane):
    """A controller holding the measured pose of payload (-0.2, 1.2), bridge following."""
    c = MotionController(crane, RATE)
    q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    c.start_from(forward_kinematics(crane, q, 0.0), q, 0.0)
    c.set_following(True)
    return c


def _move(crane, c, target, mass=0.0, shaping='none'):
    planner = Planner(crane, 'exact', LIMITS, shaping)
    plan, _ = run(planner.move(c.task, target, mass))
    c.begin(plan, 'move_to', target, 0.0)
    return plan


def _drive(crane, c, until, t0=0.0, ideal=True, offset=0.0):
    """Step the controller; ideal drives: the measured angles are the commands (+ offset)."""
    t, out = t0, []
    while t < until:
        cmd = c.step(t, 'exact')
        if cmd is not None and ideal:
            q = cmd[0] + offset
            c.on_measured(t, q)
            fk = forward_kinematics(crane, q, c.payload_mass)
            c.on_estimate(t, fk.end_effector)
            out.append(cmd)
        t += T
    return t, out


def test_watch_flags_jumps_by_the_stamps():
    w = WinchWatch(40.0, slack=0.0)
    q = np.zeros(3)
    for k in range(5):
        assert w.add(k * 0.005, q + 0.1 * k) == ''        # 20 rad/s: plausible
    assert w.run == 5
    why = w.add(0.025, q + 8.0)
    assert 'jumps 7.6 rad in 5 ms' in why and w.rejected == 1 and w.run == 0
    assert 'stamped' in w.add(0.02, q + 0.4)               # not after the last one
    assert 'finite' in w.add(0.03, [math.nan, 0.0, 0.0])
    assert w.add(0.03, q + 0.5) == ''                      # the real stream goes on
    assert w.latest[1][0] == 0.5
    w.reset()
    assert w.latest is None and w.add(9.0, q + 8.0) == ''


def test_watch_refuses_stamps_far_from_its_clock_and_the_true_stream_goes_on():
    """A state stamped 1e6 s ahead was taken as the last one: every true state then looked old."""
    w = WinchWatch(40.0, slack=0.0, max_ahead=0.5, max_age=2.0)
    q = np.zeros(3)
    assert w.add(100.0, q, clock=100.001) == ''
    assert 'stamped +1e+06 s from' in w.add(100.0 + 1e6, q, clock=100.002)
    assert 'stamped -100 s from' in w.add(0.0, q, clock=100.003)
    assert w.add(100.6, q, clock=100.004) != ''                  # 0.596 s ahead
    assert w.add(100.4, q, clock=100.004) == ''                  # 0.396 s ahead: a fast clock
    for k in range(1, 4):                                        # the true stream goes on
        assert w.add(100.4 + 0.005 * k, q, clock=100.005 + 0.005 * k) == ''
    assert w.stamp == pytest.approx(100.415)


def test_the_command_log_keeps_the_last_span_and_finds_by_time():
    log = CommandLog(0.1, 0.01)                       # 11 commands
    assert log.between(0.0, 1.0).shape == (0, 0)
    for k in range(30):
        log.append(0.01 * k, [k, -k, 2 * k])
    got = log.between(0.235, 0.265)
    assert sorted(got[:, 0]) == [24, 25, 26] and np.all(got[:, 1] == -got[:, 0])
    assert sorted(log.between(-1.0, 9.0)[:, 0]) == list(range(19, 30))   # the ring wrapped
    log.clear()
    assert log.between(-1.0, 9.0).shape == (0, 3)


def test_before_a_pose_it_waits_and_refuses(crane):
    c = MotionController(crane, RATE)
    assert c.state == MotionState.WAITING and c.step(0.0, 'exact') is None
    assert 'no pose yet' in c.refusal()


def test_it_refuses_while_the_bridge_does_not_follow_and_on_estop(ctl):
    assert ctl.refusal() == ''
    ctl.set_following(False, 'holding')
    assert 'does not follow' in ctl.refusal()
    ctl.set_following(True)
    ctl.set_estop(True)
    assert 'emergency stop' in ctl.refusal() and ctl.state == MotionState.ABORTED
    ctl.set_estop(False)
    assert ctl.state == MotionState.IDLE and ctl.refusal() == ''


def test_a_goal_is_done_only_on_the_measured_payload(ctl, crane):
    plan = _move(crane, ctl, (0.2, 1.1))
    assert 'busy' in ctl.refusal()
    t, cmds = _drive(crane, ctl, plan.duration + 0.2)
    assert ctl.state == MotionState.IDLE and ctl.result == (True, '')
    assert ctl.goal_error() < ctl.goal_tolerance
    q = np.array([c[0] for c in cmds])
    assert np.max(np.abs(np.diff(q, axis=0))) / T <= 0.9 * crane.winch_max_velocity + 1e-9


def test_a_payload_off_target_aborts_after_the_settle_timeout(ctl, crane):
    """Drives 0.05 rad off on every winch (a calibration error): the goal is not done."""
    plan = _move(crane, ctl, (0.2, 1.1))
    _drive(crane, ctl, plan.duration + ctl.settle_timeout + 0.1, offset=0.05)
    assert ctl.state == MotionState.ABORTED
    assert 'mm from the target' in ctl.detail and ctl.result[0] is False


def test_without_measurements_goals_end_with_the_plan(ctl, crane):
    ctl.verify_goals = False
    plan = _move(crane, ctl, (0.2, 1.1))
    _drive(crane, ctl, plan.duration + 0.05, ideal=False)
    assert ctl.state == MotionState.IDLE and 'by the plan' in ctl.result[1]


def test_a_bridge_that_stops_following_aborts_the_goal(ctl, crane):
    _move(crane, ctl, (0.2, 1.1))
    _drive(crane, ctl, 0.5)
    ctl.set_following(False, 'halted: jump')
    assert ctl.state == MotionState.ABORTED and 'halted: jump' in ctl.detail
    held = ctl.step(0.6, 'exact')[0]
    assert np.allclose(ctl.step(0.7, 'exact')[0], held)        # the command holds


@pytest.mark.parametrize('mode', ['exact', 'none'])
def test_an_abort_holds_the_last_command_even_when_it_trails_the_plan(ctl, crane, mode):
    """Late cycles (every other one 100 ms late, beyond the slew limiter's LATE_CYCLE_REACH):
    the slew-limited command trails the plan.

    After the emergency stop the command must stay where it was sent last, not move on to the
    plan's last sample; a next plan then starts from the held pose (no step in the command).
    """
    _move(crane, ctl, (0.5, 1.0))
    t, sent, lag = 0.0, [], 0.0
    for k in range(60):
        sent.append(ctl.step(t, mode)[0])
        lag = float(np.abs(sent[-1] - ctl.ik.motor_angles).max())
        if lag > 0.5:                                  # the command trails the plan
            break
        t += T + (0.1 if k % 2 else 0.0)
    assert lag > 0.5
    ctl.set_estop(True)
    held = [ctl.step(t + k * T, mode) for k in range(1, 50)]
    assert all(np.array_equal(q, sent[-1]) and not np.any(qd) for q, qd in held)
    fk = forward_kinematics(crane, sent[-1], ctl.payload_mass)       # the pose held
    assert np.allclose(ctl.task, [fk.end_effector[0], fk.p[1], fk.hoist_length], atol=1e-9)
    ctl.set_estop(False)
    assert ctl.state == MotionState.IDLE
    t += 50 * T
    assert np.array_equal(ctl.step(t, mode)[0], sent[-1])            # released: still held
    plan = _move(crane, ctl, (0.0, 1.2))
    ctl.plan_t0 = t
    first = ctl.step(t + T, mode)[0]
    ik0 = inverse_kinematics(crane, (plan.sample(0.0)[1][0], 0.0), ctl.payload_mass,
                             plan.sample(0.0)[1][1], mode, hoist_length=plan.sample(0.0)[1][2])
    if mode == 'exact':          # the next plan starts where the winches were held
        assert np.abs(ik0.motor_angles - sent[-1]).max() < 1e-9
    assert np.abs(first - sent[-1]).max() <= 0.9 * crane.winch_max_velocity * T + 1e-9


def test_winches_that_stop_following_abort_after_the_tracking_timeout(ctl, crane):
    plan = _move(crane, ctl, (0.4, 1.1))
    t, cmds = _drive(crane, ctl, 1.0)
    stuck = cmds[-1][0].copy()
    while t < plan.duration and ctl.state == MotionState.MOVING:
        ctl.step(t, 'exact')
        ctl.on_measured(t, stuck)             # the drives stopped where they were
        t += T
    assert ctl.state == MotionState.ABORTED and 'do not follow' in ctl.detail
    off = float(ctl.detail.split('commands: ')[1].split(' rad')[0])
    assert off > ctl.tracking.tolerance


@pytest.mark.parametrize('window, aborts', [(0.1, True), (0.3, False)])
def test_measured_angles_may_trail_the_commands_by_the_tracking_window(crane, window, aborts):
    """Drives that follow 0.2 s late: a 0.3 s window takes them, a 0.1 s window aborts."""
    delay = round(0.2 / T)                    # cycles the measured angles trail by

    def run_with(tolerance, window):
        c = MotionController(crane, RATE, tracking_tolerance=tolerance, tracking_window=window)
        q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
        c.start_from(forward_kinematics(crane, q, 0.0), q, 0.0)
        c.set_following(True)
        plan = _move(crane, c, (0.4, 1.1))
        sent, t = [], 0.0
        while t < plan.duration and c.state == MotionState.MOVING:
            sent.append(c.step(t, 'exact')[0])
            if len(sent) > delay:
                c.on_measured(t, sent[-1 - delay])
            t += T
        return c, sent

    _, sent = run_with(100.0, 1.0)            # what the commands move in 0.2 s, at the fastest
    moved = max(float(np.abs(a - b).max()) for a, b in zip(sent[delay:], sent))
    assert moved > 0.1
    c, _ = run_with(moved / 3, window)      # the 0.1 s window: half of the 0.2 s off
    assert c.tracking.window == pytest.approx(window)
    assert (c.state == MotionState.ABORTED) is aborts, c.detail
    if aborts:
        assert 'do not follow' in c.detail and 'of the 100 ms before each' in c.detail


@pytest.mark.parametrize('arrive, lag, stamped, aborts', [
    (0.6, 0.02, True, False),       # late on the way back, the drives on time: follows
    (0.6, 0.02, False, True),       # the same judged by the arrivals: taken for a lag
    (0.0, 0.6, True, True),         # drives 0.6 s behind the commands: aborts, stamps or not
])
def test_samples_are_judged_by_when_they_were_measured(crane, arrive, lag, stamped, aborts):
    """The winch states' way back (a starved receiver) is not a lag of the winches."""
    c = MotionController(crane, RATE, tracking_window=0.3)
    q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    c.start_from(forward_kinematics(crane, q, 0.0), q, 0.0)
    c.set_following(True)
    plan = _move(crane, c, (0.4, 1.1))
    sent, t = [], 0.0
    d_lag, d_arrive = round(lag / T), round(arrive / T)
    while t < plan.duration and c.state == MotionState.MOVING:
        sent.append(c.step(t, 'exact')[0])
        k = len(sent) - 1 - d_arrive            # the sample arriving now ...
        if k - d_lag >= 0:              # ... measured at k, where the command of k - lag was
            c.on_measured(t, sent[k - d_lag], k * T if stamped else None)
        t += T
    assert (c.state == MotionState.ABORTED) is aborts, c.detail
    if not aborts:
        assert t >= plan.duration


def test_cancel_stops_jerk_limited_and_reports_canceled(ctl, crane):
    plan = _move(crane, ctl, (0.5, 1.1), shaping='zv')
    t, cmds = _drive(crane, ctl, 0.7)                  # still accelerating
    with pytest.raises(ValueError, match='no goal'):
        MotionController(crane, RATE).cancel(t, LIMITS)
    stop, at = ctl.cancel(t, LIMITS)
    assert at == pytest.approx(t)
    ctl.stop_with(stop)
    assert ctl.state == MotionState.STOPPING
    t, more = _drive(crane, ctl, stop.duration + 0.2, t0=t)
    assert ctl.state == MotionState.IDLE and ctl.result == (False, 'canceled')
    assert stop.duration < plan.duration
    q = np.array([c[0] for c in cmds + more])
    v = np.diff(q, axis=0) / T
    assert np.max(np.abs(v)) <= 0.9 * crane.winch_max_velocity + 1e-9
    assert np.max(np.abs(np.diff(v, axis=0) / T)) <= crane.winch_max_acceleration
    assert np.allclose(q[-1], q[-2])                              # at rest


def test_lose_pose_waits_for_a_measured_one_again(ctl, crane):
    _move(crane, ctl, (0.2, 1.1))
    ctl.lose_pose('the bridge restarted')
    assert ctl.state == MotionState.WAITING and not ctl.holding
    assert ctl.result == (False, 'the bridge restarted')
    assert ctl.step(0.0, 'exact') is None


def test_a_late_cycle_sends_the_plans_sample_at_the_velocity_it_moved(crane):
    """A cycle 2.5 periods late (the loop skipped ahead, within LATE_CYCLE_REACH): its command
    is the plan's sample at its time, the compensated IK of the plan evaluated here, and its
    velocity field the move since the last command over those 2.5 periods, not over a capped
    time.
    """
    from cdpc_ros.planning.controller import LATE_CYCLE_REACH

    c = MotionController(crane, RATE)
    q0 = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    c.start_from(forward_kinematics(crane, q0, 0.0), q0, 0.0)
    c.set_following(True)
    plan = _move(crane, c, (0.4, 1.1))
    c.plan_t0 = 0.0
    t = 0.0
    while t < 0.4 * plan.duration:             # on time to the middle of the move
        q_prev, _ = c.step(t, 'exact')
        t_prev, t = t, t + T
    late = 2.5 * T
    assert late < LATE_CYCLE_REACH * T
    q, qd = c.step(t_prev + late, 'exact')
    task = plan.sample(t_prev + late)[1]
    ik = inverse_kinematics(crane, (task[0], 0.0), 0.0, task[1], 'exact', hoist_length=task[2])
    assert np.abs(q - q_prev).max() > 0.02                       # the winches are moving
    assert np.allclose(q, ik.motor_angles, atol=1e-9)
    assert np.allclose(qd, (q - q_prev) / late, rtol=1e-12)
    # ten periods late, beyond the reach: the command moves at most the slew rate over the
    # reach (the bridge's jump test), and its velocity field is that move over the ten periods
    later = 10 * T
    q2, qd2 = c.step(t_prev + late + later, 'exact')
    reach = 0.9 * crane.winch_max_velocity * LATE_CYCLE_REACH * T
    assert np.abs(q2 - q).max() <= reach * (1 + 1e-12)
    assert np.allclose(qd2, (q2 - q) / later, rtol=1e-12)
