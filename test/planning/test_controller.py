# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The kinematics node's motion controller and winch-state check, with time passed in.

The motor bridge is played here as it behaves: it starts the trajectory, reports the seconds it
played, and ends it; ideal drives measure the trajectory's sample of each SYNC (stamped then).
"""

import math

import numpy as np
import pytest

from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.controller import MotionController
from cdpc_ros.planning.motion import MotionState, Planner
from cdpc_ros.planning.tracking import WinchWatch
from cdpc_ros.timing.loop import run_to_end

LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))
RATE = 200.0
T = 1.0 / RATE
START = 1000.0          # when the bridge starts the trajectory, by its clock (s)


run = run_to_end          # the return value of a planning generator


def _holding(crane, **kwargs):
    """A controller holding the measured pose of payload (-0.2, 1.2), the bridge ready."""
    c = MotionController(crane, RATE, **kwargs)
    q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    c.start_from(forward_kinematics(crane, q, 0.0), q, 0.0)
    c.set_following(True)
    return c


@pytest.fixture
def ctl(crane):
    return _holding(crane)


def _move(crane, c, target, mass=0.0, shaping='none', now=0.0):
    planner = Planner(crane, 'exact', LIMITS, shaping)
    plan, _ = run(planner.move(c.task, target, mass))
    samples = tj.check_plan(crane, plan, T, 'exact').plan_samples
    c.begin(plan, samples, 'move_to', target, now)
    return plan, samples


def _bridge(crane, c, samples, until, t0=0.0, measured=lambda t, q: q, arrive=lambda t: t,
            end=True):
    """Play the bridge and the drives from t0 to until: the trajectory starts at t0 (START by
    the bridge's clock), the bridge reports the seconds played every cycle and its end; each
    SYNC's sample is measured (``measured(t, q)``), stamped then, arriving at ``arrive(t)``."""
    c.on_started(START, t0)
    t, out = t0, []
    while t < until and c.state in (MotionState.MOVING, MotionState.STOPPING):
        played = min(t - t0, samples.duration)
        c.on_progress(played, t)
        if end and played >= samples.duration and c._ended is None:
            c.on_ended(True, '', t)
        cmd = c.step(t, 'exact')
        q = measured(t, samples.pose(played).motor_angles)
        c.on_measured(arrive(t), q, START + played)
        c.on_estimate(t, forward_kinematics(crane, q, c.payload_mass).end_effector)
        if cmd is not None:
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


def test_watch_counts_the_samples_at_rest_after_a_stop_decelerates():
    """A jerk-limited stop's tail (a winch still creeping) is not at rest; an encoder count is."""
    w = WinchWatch(40.0)
    q, t = np.zeros(3), 0.0
    for v in (2.0, 1.0, 0.5, 0.1):                 # decelerating (rad/s), at 200 Hz
        t += 0.005
        q = q + [0.0, 0.0, v * 0.005]
        assert w.add(t, q) == ''
    assert w.run == 4 and w.steady == 0
    for k in range(3):                              # still, but for a count of jitter
        t += 0.005
        assert w.add(t, q + [0.0, 1.5e-4 * (k % 2), 0.0]) == ''
    assert w.steady == 3
    t += 0.005
    w.add(t, q + [0.0, 0.0, 1e-3])                  # it moves again
    assert w.steady == 0
    w.reset()
    assert w.steady == 0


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


def _stream(w, t0, n, skew, q=np.zeros(3), period=0.005, latency=0.001):
    """n samples of a live stream from t0 (bridge time), the receiver's clock skew ahead."""
    return [w.add(t0 + k * period, q, clock=t0 + k * period + skew + latency)
            for k in range(n)]


@pytest.mark.parametrize('skew', [2.0, -5.0, 0.0])
def test_watch_takes_the_bridges_clock_from_its_stream_whatever_the_receivers(skew):
    """The operator's PC seconds ahead of the crane's, or behind: judged by the stream's clock."""
    w = WinchWatch(40.0, slack=0.0, max_ahead=0.5, max_age=2.0)
    assert _stream(w, 1000.0, 100, skew) == [''] * 100
    assert w.offset == pytest.approx(skew + 0.001)
    last = 1000.0 + 99 * 0.005
    clock = last + skew + 0.001
    assert 'stamped +0.596 s' in w.add(last + 0.6, np.zeros(3), clock=clock + 0.004)  # ahead
    assert 'stamped -2.104 s' in w.add(last - 2.1, np.zeros(3), clock=clock + 0.004)  # late
    assert w.add(last + 0.005, np.zeros(3), clock=clock + 0.005) == ''


def test_a_burst_of_samples_delivered_late_is_refused_and_leaves_the_clock_alone():
    w = WinchWatch(40.0, slack=0.0)
    _stream(w, 1000.0, 100, 0.0)
    clock = 1000.5
    late = [w.add(970.0 + 0.005 * k, np.zeros(3), clock=clock + 1e-5 * k) for k in range(100)]
    assert all('stamped -30' in why for why in late)      # 100 queued states, 30 s old
    assert w.offset == pytest.approx(0.001)
    assert w.add(1000.499, np.zeros(3), clock=clock + 0.002) == ''


@pytest.mark.parametrize('first, step', [(1e6, 0.0), (0.0, -3.0)])
def test_a_stream_at_odds_with_the_clock_for_half_a_second_is_the_clock(first, step):
    """The first sample far ahead, or the bridge's clock stepped back 3 s (NTP): the true
    stream is refused for REANCHOR s, then followed, the samples before forgotten."""
    w = WinchWatch(40.0, slack=0.0)
    if first:
        assert w.add(first, np.zeros(3), clock=1000.0) == ''
    else:
        _stream(w, 1000.0, 100, 0.0)
    t0 = 1000.5 + step
    why = _stream(w, t0, 200, -step)                     # on the receiver's clock, from 1000.5
    accepted = [k for k, y in enumerate(why) if y == '']
    assert accepted == list(range(accepted[0], 200))
    assert 0.5 <= accepted[0] * 0.005 < 0.51
    assert w.offset == pytest.approx(-step + 0.001) and w.stamp == t0 + 199 * 0.005


def test_the_clock_follows_deliveries_that_grow_lastingly_slower():
    w = WinchWatch(40.0, slack=0.0)
    _stream(w, 1000.0, 10, 0.0)
    # from now on 0.1 s later: the offset rises to it once the window of delays has seen it
    assert _stream(w, 1000.05, 3000, 0.0, latency=0.101) == [''] * 3000
    assert w.offset == pytest.approx(0.101)


def test_before_a_pose_it_waits_and_refuses(crane):
    c = MotionController(crane, RATE)
    assert c.state == MotionState.WAITING and c.step(0.0, 'exact') is None
    c.set_following(True)
    assert 'no pose yet' in c.refusal()


def test_it_refuses_while_the_bridge_is_not_ready_and_on_estop(ctl):
    assert ctl.refusal() == ''
    ctl.set_following(False, 'halted')
    assert 'not ready' in ctl.refusal()
    ctl.set_following(True)
    ctl.set_estop(True)
    assert 'emergency stop' in ctl.refusal() and ctl.state == MotionState.ABORTED
    ctl.set_estop(False)
    assert ctl.state == MotionState.IDLE and ctl.refusal() == ''


def test_the_commanded_sample_is_the_checked_plans_at_the_bridges_time(ctl, crane):
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    assert 'busy' in ctl.refusal()
    # what it publishes each cycle is the checked sample of the time the bridge plays
    check = tj.check_plan(crane, plan, T, 'exact').plan_samples
    assert np.abs(check.q - samples.q).max() < 1e-9
    ctl.on_started(START, 0.0)
    for played in (0.0, 0.3, 1.234, samples.duration - 0.01):
        ctl.on_progress(played, 5.0)
        q, qd, pose = ctl.step(5.0, 'exact')
        k = samples.index(played)
        assert np.array_equal(q, check.q[k]) and np.allclose(pose.lengths, check.lengths[k])
    ctl.on_progress(1.0, 5.0)                 # 20 ms after the bridge's word: 20 ms on
    assert np.array_equal(ctl.step(5.02, 'exact')[0], check.q[samples.index(1.0 + (5.02 - 5.0))])
    assert samples.index(1.0 + (5.02 - 5.0)) > samples.index(1.0)


def test_a_goal_is_done_only_on_the_measured_payload(ctl, crane):
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    _bridge(crane, ctl, samples, plan.duration + 0.2)
    assert ctl.state == MotionState.IDLE and ctl.result == (True, '')
    assert ctl.goal_error() < ctl.goal_tolerance
    # it holds the plan's end: the pose of the trajectory's last sample
    q, qd, ik = ctl.step(plan.duration + 1.0, 'exact')
    assert np.abs(q - samples.q[-1]).max() < 1e-9 and not np.any(qd)


def test_a_payload_off_target_aborts_after_the_settle_timeout(ctl, crane):
    """Drives 0.05 rad off on every winch (a calibration error): the goal is not done."""
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    ctl.tracking.tolerance = 1.0
    _bridge(crane, ctl, samples, plan.duration + ctl.settle_timeout + 0.1,
            measured=lambda t, q: q + 0.05)
    assert ctl.state == MotionState.ABORTED
    assert 'mm from the target' in ctl.detail and ctl.result[0] is False
    assert ctl.cancel is False and not ctl.holding       # measured again


def test_without_a_bridge_goals_play_on_its_own_clock_and_end_with_the_plan(ctl, crane):
    ctl.verify_goals = False
    plan, samples = _move(crane, ctl, (0.2, 1.1), now=10.0)
    q, _, _ = ctl.step(10.0 + 0.5, 'exact')
    assert np.array_equal(q, samples.q[samples.index(0.5)])
    ctl.step(10.0 + plan.duration + 0.01, 'exact')
    assert ctl.state == MotionState.IDLE and 'by the plan' in ctl.result[1]


def test_a_bridge_that_stops_aborts_the_goal_and_asks_to_cancel(ctl, crane):
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    _bridge(crane, ctl, samples, 0.5)
    ctl.set_following(False, 'halted: jump')
    assert ctl.state == MotionState.ABORTED and 'halted: jump' in ctl.detail
    assert ctl.cancel and not ctl.holding and ctl.step(0.6, 'exact') is None


def test_winches_that_stop_following_abort_after_the_tracking_timeout(ctl, crane):
    plan, samples = _move(crane, ctl, (0.4, 1.1))
    stuck = samples.pose(1.0).motor_angles.copy()
    _bridge(crane, ctl, samples, plan.duration,
            measured=lambda t, q: q if t < 1.0 else stuck)     # the drives stopped there
    assert ctl.state == MotionState.ABORTED and 'do not follow' in ctl.detail
    off = float(ctl.detail.split('trajectory: ')[1].split(' rad')[0])
    assert off > ctl.tracking.tolerance and ctl.cancel


@pytest.mark.parametrize('window, aborts', [(0.1, True), (0.3, False)])
def test_measured_angles_may_trail_the_trajectory_by_the_tracking_window(crane, window, aborts):
    """Drives that follow 0.2 s late: a 0.3 s window takes them, a 0.1 s window aborts."""
    def run_with(tolerance, window):
        c = _holding(crane, tracking_tolerance=tolerance, tracking_window=window)
        plan, samples = _move(crane, c, (0.4, 1.1))
        _bridge(crane, c, samples, plan.duration,
                measured=lambda t, q: samples.pose(max(t - 0.2, 0.0)).motor_angles)
        return c, samples

    _, samples = run_with(100.0, 1.0)
    k = round(0.2 / T)                        # what the trajectory moves in 0.2 s, at most
    moved = float(np.abs(samples.q[k:] - samples.q[:-k]).max())
    assert moved > 0.1
    c, _ = run_with(moved / 3, window)      # the 0.1 s window: half of the 0.2 s off
    assert c.tracking.window == pytest.approx(window)
    assert (c.state == MotionState.ABORTED) is aborts, c.detail
    if aborts:
        assert 'do not follow' in c.detail and 'of the 100 ms before each' in c.detail


def test_samples_are_judged_by_when_they_were_measured_not_when_they_arrived(ctl, crane):
    """Winch states 0.6 s late on their way (a starved receiver) are not a lag of the winches:
    each is compared with the trajectory at its stamp."""
    plan, samples = _move(crane, ctl, (0.4, 1.1))
    _bridge(crane, ctl, samples, plan.duration + 0.2, arrive=lambda t: t + 0.6)
    assert ctl.state == MotionState.IDLE and ctl.result == (True, '')


def test_cancel_stops_on_the_bridge_and_reports_canceled(ctl, crane):
    plan, samples = _move(crane, ctl, (0.5, 1.1), shaping='zv')
    t, _ = _bridge(crane, ctl, samples, 0.7, end=False)
    assert ctl.stop() and ctl.state == MotionState.STOPPING and ctl.cancel
    assert 'busy' in ctl.refusal()
    ctl.on_ended(False, 'canceled', t + 0.1)         # the bridge: at rest
    assert ctl.state == MotionState.IDLE and ctl.result == (False, 'canceled')
    assert 'canceled' in ctl.detail and not ctl.holding
    q = inverse_kinematics(crane, (0.1, 1.15), 0.0, 2.4).motor_angles
    ctl.start_from(forward_kinematics(crane, q, 0.0), q, 0.0)      # measured where it stopped
    assert ctl.holding and 'canceled' in ctl.detail and ctl.refusal() == ''


def test_a_stop_with_a_reason_ends_aborted_with_it(ctl, crane):
    plan, samples = _move(crane, ctl, (0.5, 1.1))
    _bridge(crane, ctl, samples, 0.4, end=False)
    assert ctl.stop('stopped: an impostor on cdpc/bridge_state')
    ctl.on_ended(False, 'canceled', 0.5)
    assert ctl.state == MotionState.ABORTED and ctl.result == (
        False, 'stopped: an impostor on cdpc/bridge_state')


def test_a_trajectory_the_bridge_stops_by_itself_aborts_with_its_reason(ctl, crane):
    plan, samples = _move(crane, ctl, (0.5, 1.1))
    _bridge(crane, ctl, samples, 0.4, end=False)
    ctl.on_ended(False, 'the planner /kinematics is silent', 0.5)
    assert ctl.state == MotionState.ABORTED and 'the planner /kinematics is silent' in \
        ctl.result[1]


def test_lose_pose_waits_for_a_measured_one_again(ctl, crane):
    _move(crane, ctl, (0.2, 1.1))
    ctl.lose_pose('the bridge restarted')
    assert ctl.state == MotionState.ABORTED and not ctl.holding
    assert ctl.result == (False, 'the bridge restarted')
    assert ctl.step(0.0, 'exact') is None
    c = MotionController(crane, RATE)
    c.start_home(np.array([0.0, 2.4, 1.0]), None, 0.0)
    c.lose_pose('the bridge restarted')
    assert c.state == MotionState.WAITING


def test_the_progress_of_a_goal_never_goes_back(ctl, crane):
    """The bridge's word can put the played time before the time extrapolated from its last
    one: the commanded sample follows the word, the goal's progress stays where it was."""
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    d = samples.duration
    ctl.on_started(START, 0.0)
    ctl.on_progress(0.2 * d, 5.0)
    ctl.step(5.0 + 0.3 * d, 'exact')                # half of it played, by the extrapolation
    ahead = ctl.progress
    assert ahead == pytest.approx(0.5)
    ctl.on_progress(0.35 * d, 5.0 + 0.3 * d)        # the bridge: 35 %
    q, _, _ = ctl.step(5.0 + 0.3 * d, 'exact')
    assert np.array_equal(q, samples.q[samples.index(0.35 * d)])
    assert ctl.progress == ahead
    ctl.step(5.0 + 0.55 * d, 'exact')               # 60 %: on again
    assert ctl.progress == pytest.approx(0.6)


def test_stale_winch_states_refuse_goals_and_abort_a_running_one_with_the_reason(ctl, crane):
    why = 'no fresh winch state (the last 0.61 s old); the motor bridge: drive 2 NMT STOPPED'
    ctl.set_stale(why)
    assert ctl.refusal() == f'refused: {why}' and ctl.state == MotionState.IDLE
    ctl.set_stale('')
    assert ctl.refusal() == ''
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    _bridge(crane, ctl, samples, 0.5)
    assert ctl.state == MotionState.MOVING
    ctl.set_stale(why)
    assert ctl.state == MotionState.ABORTED and ctl.detail.endswith(why)
    assert ctl.result == (False, ctl.detail)
    assert ctl.cancel and not ctl.holding and ctl.step(0.6, 'exact') is None


def test_staleness_names_the_age_the_limit_and_the_bridges_word():
    from cdpc_ros.planning.tracking import staleness
    assert staleness(10.0, (9.8, None), 0.5) == ''
    assert staleness(10.0, (9.3, None), 0.5, 'drive 2: NMT state STOPPED') == (
        'no fresh winch state (the last 0.70 s old, winch_state_timeout 0.5 s); the motor '
        'bridge: drive 2: NMT state STOPPED')
    assert staleness(10.0, None, 0.5).startswith('no fresh winch state (none yet')


def test_staleness_restarts_its_count_after_the_node_itself_was_stopped():
    from cdpc_ros.planning.tracking import Staleness
    s = Staleness(pause=0.1)
    assert all(s.judge(0.01 * k, None, 0.5) == '' for k in range(50))   # starting: not stale
    assert s.judge(0.5, None, 0.5).startswith('no fresh winch state (none yet')
    s = Staleness(pause=0.1)
    for k in range(100):                                       # cycles every 10 ms, fresh
        assert s.judge(0.01 * k, (0.01 * k, None), 0.5) == ''
    assert s.judge(1.6, (0.99, None), 0.5) == ''               # frozen 0.6 s: counts from now
    for k in range(1, 50):                                     # running again, nothing arrives
        assert s.judge(1.6 + 0.01 * k, (0.99, None), 0.5) == ''
    assert s.judge(2.11, (0.99, None), 0.5).startswith(
        'no fresh winch state (the last 0.51 s old, winch_state_timeout 0.5 s)')


def test_a_pose_held_at_rest_that_the_winches_left_is_measured_again(ctl, crane):
    """Another commander moved the winches while the pose was held: forget it (not in a goal)."""
    held = ctl.held_q.copy()
    assert ctl.leave_if_moved(held + [0.0, 0.04, 0.0], 0.05) == 0.0 and ctl.holding
    plan, samples = _move(crane, ctl, (0.2, 1.1))
    # a goal runs: its own tracking check judges the winches, not this
    assert ctl.leave_if_moved(held + 1.0, 0.05) == 0.0 and ctl.state == MotionState.MOVING
    _bridge(crane, ctl, samples, plan.duration + 0.2)
    assert ctl.state == MotionState.IDLE
    end = samples.q[-1]
    assert ctl.leave_if_moved(end + [0.0, 0.0, -0.3], 0.05) == pytest.approx(0.3)
    assert not ctl.holding and ctl.state == MotionState.WAITING
    assert '0.300 rad from the pose held' in ctl.detail
    assert ctl.refusal()                           # no goal until the pose is measured again
