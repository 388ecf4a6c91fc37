# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The bridge's command follower with time passed in: every rule, deterministic, no sleeps.

Velocities and accelerations are finite differences of the targets the follower returns at each
SYNC, not its own bookkeeping.
"""

import math

import numpy as np
import pytest

from cdpc_ros.bridge_core.follower import (braking_speed, CommandFollower, FollowerLimits,
                                           stopping_distance)

T = 0.005
VMAX, AMAX = 40.0, 400.0
LIMITS = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, min_angle=-400.0,
                        max_angle=400.0)


class Run:
    """Drive a follower with timed commands; record the targets of every SYNC."""

    def __init__(self, limits=LIMITS, start=(0.0, 0.0, 0.0)):
        self.f = CommandFollower(limits, start)
        self.k = 0
        self.targets = [np.array(start, float)]
        self.halts = []

    def command(self, t, q, qd=None, lost=0, stamp=None):
        """A command arrives at t: SYNCs due before it go out first."""
        self.until(t)
        reason = self.f.on_command(t, q, qd, lost, stamp)
        if reason:
            self.halts.append((t, reason))
        self.f.next_targets(t)
        return reason

    def until(self, t):
        """Every SYNC at k T <= t."""
        while (self.k + 1) * T <= t + 1e-12:
            self.k += 1
            x, _ = self.f.sync(self.k * T)
            self.targets.append(x.copy())

    @property
    def x(self):
        return np.array(self.targets)

    def velocity(self):
        return np.diff(self.x, axis=0) / T

    def acceleration(self):
        return np.diff(self.velocity(), axis=0) / T

    def assert_within_limits(self):
        assert np.max(np.abs(self.velocity())) <= VMAX * (1 + 1e-9)
        if len(self.targets) > 2:
            assert np.max(np.abs(self.acceleration())) <= AMAX * (1 + 1e-9)


def trapezoid(t, dist=18.0, v=30.0, a=300.0):
    """Position and velocity of a rest-to-rest move (a planned command within the limits)."""
    ta = v / a
    tc = dist / v - ta
    if t <= 0:
        return 0.0, 0.0
    if t < ta:
        return 0.5 * a * t * t, a * t
    if t < ta + tc:
        return 0.5 * a * ta * ta + v * (t - ta), v
    if t < 2 * ta + tc:
        s = t - ta - tc
        return 0.5 * a * ta * ta + v * tc + v * s - 0.5 * a * s * s, v - a * s
    return dist, 0.0


def stream(run, times, with_velocity=True, direction=(1.0, -1.0, 0.5)):
    """The trapezoid sampled one cycle ahead, arriving at the given times."""
    d = np.array(direction)
    for k, t in enumerate(times):
        p, v = trapezoid((k + 1) * T)
        run.command(t, p * d, v * d if with_velocity else None)


def jittered(n, seed=1, first=0.001):
    rng = np.random.default_rng(seed)
    return [first + k * T + rng.uniform(0.0, 0.003) for k in range(n)]


@pytest.mark.parametrize('with_velocity', [True, False])
def test_a_planned_stream_with_jitter_is_followed_exactly(with_velocity):
    r = Run()
    stream(r, jittered(200), with_velocity)
    r.until(1.2)
    assert not r.halts
    r.assert_within_limits()
    assert np.allclose(r.x[-1], [18.0, -18.0, 9.0], atol=1e-9)
    if with_velocity:
        # every SYNC applied the command carried to its time on the command clock: within
        # 0.01 rad (0.5 mm of cable); the limits clip a few cycles at the ramps' corners only,
        # where the clock's phase error turns the acceleration step into a larger one
        assert r.f.max_lag_seen < 0.01 and r.f.catch_up_cycles <= 10


@pytest.mark.parametrize('gap', [(0.30, 0.365), (0.64, 0.70)], ids=['cruise', 'braking'])
@pytest.mark.parametrize('with_velocity', [True, False])
def test_a_gap_is_caught_up_within_the_limits_without_overshoot(gap, with_velocity):
    """65 ms of commands lost in the bridge's own time (cruise at 30 rad/s, or braking)."""
    r = Run()
    times = [t for t in jittered(200) if not gap[0] < t < gap[1]]
    d = np.array([1.0, -1.0, 0.5])
    for t in times:
        k = round((t - 0.001) / T)       # the command's own sample, not its arrival
        p, v = trapezoid((k + 1) * T)
        r.command(t, p * d, v * d if with_velocity else None)
    r.until(1.5)
    assert not r.halts, r.halts
    r.assert_within_limits()
    assert np.allclose(r.x[-1], 18.0 * d, atol=1e-9)
    # past the stop: at most 1 mm of cable with the velocity field (the late stream carried on
    # braking), 7.5 mm with the velocity estimated from the positions' arrivals
    assert np.max(r.x[:, 0]) <= 18.0 + (0.02 if with_velocity else 0.15)
    assert r.f.catch_up_cycles > 0


def test_a_burst_reaches_the_drives_within_the_limits():
    """Twelve commands held up (a stalled receiver) and handled at once."""
    r = Run()
    times = [0.36 if 0.30 < t < 0.36 else t for t in jittered(200)]
    stream(r, times)
    r.until(1.5)
    assert not r.halts
    r.assert_within_limits()
    assert np.allclose(r.x[-1], [18.0, -18.0, 9.0], atol=1e-9)
    assert np.max(r.x[:, 0]) <= 18.0 + 0.02             # 1 mm of cable


def test_a_step_after_silence_is_caught_up_at_the_limits_and_stops_on_it():
    """8 rad at once after 0.2 s of silence: reached at the limits, with no overshoot."""
    r = Run()
    for k in range(10):
        r.command(0.001 + k * T, [0.0, 0.0, 0.0])
    t0 = 0.25
    for k in range(60):
        r.command(t0 + k * T, [8.0, 0.0, 0.0])
    r.until(1.0)
    assert not r.halts
    r.assert_within_limits()
    assert r.x[-1, 0] == pytest.approx(8.0, abs=1e-9)
    assert np.max(r.x[:, 0]) <= 8.0 + 1e-9
    # it took the time a 40 rad/s, 400 rad/s^2 profile needs: 0.3 s for 8 rad (in steps of T)
    arrived = next(k for k, x in enumerate(r.x) if abs(x[0] - 8.0) < 1e-9) * T
    assert 0.3 - 2 * T <= arrived - t0 <= 0.3 + 2 * T


def test_a_command_far_ahead_of_the_last_by_the_bridge_clock_is_a_jump():
    """+8 rad one cycle after the last command (whatever its stamp said)."""
    r = Run()
    for k in range(10):
        r.command(0.001 + k * T, [0.0, 0.0, 0.0])
    reason = r.command(0.001 + 10 * T, [8.0, 0.0, 0.0])
    assert 'jumps' in reason and 'bridge' in reason and '0.6 rad' in reason
    for k in range(20):   # a stream at the jump target afterwards changes nothing
        r.command(0.06 + k * T, [8.0, 0.0, 0.0])
    r.until(0.3)
    assert np.all(r.x == 0.0)           # at rest: stayed put
    assert r.f.halted == reason


def test_a_halt_while_moving_decelerates_and_never_moves_toward_the_command():
    r = Run()
    times = jittered(60)                # cruising at 30 rad/s on winch 1 after 0.3 s
    stream(r, times)
    r.until(times[-1])
    x0, v0 = r.x[-1].copy(), r.velocity()[-1].copy()
    assert v0[0] == pytest.approx(30.0, abs=0.5)
    reason = r.command(times[-1] + 0.001, x0 - 5.0)     # a jump backwards
    assert reason
    r.until(times[-1] + 0.3)
    r.assert_within_limits()
    v = r.velocity()[len(times):]
    assert np.all(v[:, 0] >= -1e-12)    # never reverses toward the jump
    assert np.all(np.diff(np.abs(v[:, 0])) <= 1e-12)     # only slows down
    assert v[-1, 0] == 0.0
    # decelerating at the limit from the first SYNC on, all winches together: the cycles' speeds
    # v0 - k a T while positive, summed (the continuous v^2 / (2 a) within a cycle's travel)
    stop = r.x[-1] - x0
    ramp = [v0[0] - k * AMAX * T for k in range(1, 100) if v0[0] - k * AMAX * T > 0]
    assert stop[0] == pytest.approx(sum(ramp) * T, abs=1e-9)
    assert abs(stop[0] - (stopping_distance(v0[0], AMAX, T) - v0[0] * T)) < v0[0] * T
    assert stop[1] / stop[0] == pytest.approx(v0[1] / v0[0])


@pytest.mark.parametrize('jerk', [8000.0, 2000.0])
def test_a_halt_with_a_stop_jerk_ramps_its_deceleration_and_stops_on_the_path(jerk):
    """The halt's deceleration rises by jerk x T per cycle up to the limit (then steps to zero at
    rest); the stop is longer than at the limit at once by about v a / (2 j)."""
    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX,
                            min_angle=-400.0, max_angle=400.0, stop_jerk=jerk)
    r = Run(limits)
    times = jittered(60)
    stream(r, times)
    r.until(times[-1])
    n = len(r.targets)
    x0, v0 = r.x[-1].copy(), r.velocity()[-1].copy()
    assert r.command(times[-1] + 0.001, x0 - 5.0)        # a jump backwards: halt
    r.until(times[-1] + 0.5)
    r.assert_within_limits()
    v = r.velocity()[n - 1:, 0]
    moving = v[v > 0]
    decel = -np.diff(np.concatenate([[v0[0]], moving])) / T
    # by hand: from the deceleration it had (the stream's own, if any), + j T per cycle, capped
    # at the limit (the last cycle may brake less, to rest)
    d0 = max(0.0, (abs(r.velocity()[-len(v) - 2, 0]) - abs(v0[0])) / T)
    want = np.minimum(d0 + jerk * T * np.arange(1, len(decel) + 1), AMAX)
    np.testing.assert_allclose(decel[:-1], want[:-1], rtol=1e-9)
    assert decel[-1] <= want[-1] + 1e-9
    assert np.all(v >= -1e-12) and v[-1] == 0.0          # never toward the jump, stopped
    stop = r.x[-1, 0] - x0[0]
    at_once = v0[0] ** 2 / (2 * AMAX)
    assert at_once < stop < at_once + v0[0] * AMAX / (2 * jerk) + 2 * v0[0] * T
    assert (r.x[-1] - x0)[1] / stop == pytest.approx(v0[1] / v0[0])   # all winches together


def test_chatter_halts_and_a_planned_stream_with_reversals_does_not():
    """Two targets 0.28 rad apart alternating at 200 Hz."""
    r = Run()
    for k in range(40):
        r.command(0.001 + k * T, [0.28 * (k % 2), 0.0, 0.0])
    assert r.halts and 'reversed 5 times' in r.halts[0][1]
    assert r.halts[0][0] < 0.04            # within 8 commands
    r.until(0.3)
    r.assert_within_limits()
    # a winch that goes back and forth twice, rest to rest, within a second: not chatter
    r = Run()
    t = 0.001
    for sign in (1, -1, 1, -1):
        for k in range(40):
            p, v = trapezoid((k + 1) * T, dist=2.0, v=10.0, a=100.0)
            start = 0.0 if sign > 0 else 2.0
            r.command(t, [start + sign * p, 0.0, 0.0], [sign * v, 0.0, 0.0])
            t += T
    assert not r.halts


def test_a_command_outside_the_winch_range_halts():
    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, min_angle=-1.0,
                            max_angle=1.0)
    r = Run(limits)
    r.command(0.001, [0.0, 0.0, 0.0])
    reason = r.command(0.006, [0.0, 1.05, 0.0])
    assert 'winch 2' in reason and 'outside the winch range [-1, 1]' in reason


@pytest.mark.parametrize('qd, words', [
    ([0.0, 99.0, 0.0], 'winch 2: commanded velocity 99 rad/s exceeds'),
    ([math.nan, 0.0, 0.0], 'not 3 finite numbers'),
    ([1e300, 0.0, 0.0], 'velocity 1e+300 rad/s'),      # a number, not 300 digits
])
def test_bad_velocity_fields_halt_with_a_readable_message(qd, words):
    r = Run()
    r.command(0.001, [0.0, 0.0, 0.0])
    reason = r.command(0.006, [0.0, 0.0, 0.0], qd)
    assert words in reason and len(reason) < 200


def test_the_watchdog_stops_within_the_limits_and_a_resumed_stream_is_judged_anew():
    r = Run()
    times = jittered(80)
    stream(r, times)                       # cruising at 30 rad/s, then silence
    r.until(times[-1] + 0.5)
    assert r.f.watchdog and not r.f.halted
    r.assert_within_limits()
    assert np.all(r.velocity()[-10:] == 0.0)
    held = r.x[-1].copy()
    # 7.5 rad further after the silence: within max_lag (10 rad), caught up
    t = times[-1] + 0.5
    end = held + np.array([7.5, -7.5, 3.75])
    for k in range(100):
        r.command(t + k * T, end)
    assert not r.halts and not r.f.watchdog
    assert np.allclose(r.x[-1], end, atol=1e-9)
    r.assert_within_limits()


def test_the_lag_is_bounded_by_max_lag():
    """A commander at 1.3 x max_velocity passes the jump check but falls behind."""
    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, max_lag=0.05)
    r = Run(limits)
    r.command(0.001, [0.0, 0.0, 0.0])
    for k in range(1, 200):
        if r.command(0.001 + k * T, [1.3 * VMAX * k * T, 0.0, 0.0]):
            break
    assert r.halts and 'max_lag' in r.halts[0][1]
    assert r.f.max_lag_seen <= 0.05 * VMAX + VMAX * T


def test_capture_ignores_a_stream_that_does_not_start_at_the_targets():
    r = Run(start=(1.0, 2.0, 3.0))
    for k in range(10):
        r.command(0.001 + k * T, [1.4, 2.0, 3.0])    # 0.4 rad: more than 1.5 x 0.2 rad
    assert r.f.waiting and not r.f.captured
    r.until(0.1)
    assert np.all(r.x == [1.0, 2.0, 3.0])
    r.command(0.101, [1.0, 2.0, 3.0])
    assert r.f.captured and not r.f.waiting


def test_hold_after_a_quick_stop_latches_and_reset_clears():
    r = Run()
    stream(r, jittered(40))
    r.f.hold([0.7, -0.7, 0.35])
    assert r.f.halted == 'quick stop' and r.f.lag == 0.0
    r.until(0.5)
    assert np.all(r.x[-1] == [0.7, -0.7, 0.35])
    r.f.reset([0.7, -0.7, 0.35])
    assert not r.f.halted and not r.f.captured


def test_braking_speed_and_stopping_distance_are_inverse_and_exact_for_discrete_steps():
    for v in (0.0, 1.0, 13.7, 40.0):
        d = stopping_distance(v, AMAX, T)
        assert braking_speed(d, AMAX, T) == pytest.approx(v, abs=1e-9)
    # by hand: from 10 rad/s lowering by a T = 2 rad/s per step: 10 + 8 + 6 + 4 + 2 = 30 rad/s T
    assert stopping_distance(10.0, AMAX, T) == pytest.approx(30.0 * T)


@pytest.mark.parametrize('kwargs, words', [
    (dict(cycle=0.0), 'cycle'), (dict(max_velocity=-1.0), 'max_velocity'),
    (dict(jump_tolerance=0.5), 'jump_tolerance'), (dict(max_lag=math.nan), 'max_lag'),
    (dict(min_angle=1.0, max_angle=0.0), 'min_angle'), (dict(chatter_reversals=0), 'chatter'),
    (dict(stop_jerk=0.0), 'stop_jerk'), (dict(stop_jerk=math.nan), 'stop_jerk'),
])
def test_bad_limits_are_refused(kwargs, words):
    args = dict(cycle=T, max_velocity=VMAX, max_acceleration=AMAX)
    args.update(kwargs)
    with pytest.raises(ValueError, match=words):
        FollowerLimits(**args)


def test_commands_lost_on_the_way_widen_the_jump_window_by_their_count():
    """A starved receiver: five commands of a 30 rad/s stream dropped, the sixth arriving 1 ms
    after the last one seen. Their DDS sequence numbers say five were lost: no jump. Without
    that count the same command is a jump; a forged +8 rad is one either way."""
    def stream(count_lost):
        r = Run()
        t = 0.001
        for k in range(40):
            r.command(t, [30.0 * T * k, 0.0, 0.0], [30.0, 0.0, 0.0])
            t += T
        k = 45
        return r, r.command(t - T + 0.001, [30.0 * T * k, 0.0, 0.0], [30.0, 0.0, 0.0],
                            lost=5 if count_lost else 0)

    r, reason = stream(True)
    assert reason == '' and r.f.lost == 5
    _, reason = stream(False)
    assert 'jumps' in reason
    r = Run()
    for k in range(10):
        r.command(0.001 + k * T, [0.0, 0.0, 0.0])
    assert 'jumps' in r.command(0.051, [8.0, 0.0, 0.0], lost=0)


@pytest.mark.parametrize('stamped', [True, False])
def test_stamped_commands_keep_the_plans_timeline_however_they_arrive(stamped):
    """Arrivals 1 to 9 ms after their stamps, some held up 30 ms and handled in a burst.

    With stamps the drives move at the plan's cruise speed in every cycle (no time warp, which
    would swing a hoisted payload); the arrivals alone give a timeline that wobbles with them.
    """
    rng = np.random.default_rng(3)
    r = Run()
    d = np.array([1.0, -1.0, 0.5])
    held = []
    for k in range(200):
        stamp = (k + 1) * T
        arrive = stamp + 0.001 + rng.uniform(0.0, 0.008)
        if 0.40 < stamp < 0.43:
            held.append((stamp, arrive))
            continue
        for s, _ in held:           # a burst: the held ones go first, at this arrival
            p, v = trapezoid(s)
            r.command(arrive, p * d, v * d, stamp=s if stamped else None)
        held = []
        p, v = trapezoid(stamp)
        r.command(arrive, p * d, v * d, stamp=stamp if stamped else None)
    r.until(1.2)
    assert not r.halts
    r.assert_within_limits()
    assert np.allclose(r.x[-1], 18.0 * d, atol=1e-9)
    v = r.velocity()[:, 0]
    cruise = v[int(0.2 / T):int(0.55 / T)]          # 0.1 to 0.6 s cruises at 30 rad/s
    wobble = np.max(np.abs(cruise - 30.0))
    if stamped:
        assert wobble < 1e-6
        # late commands are carried on at their velocity: while the plan accelerates (300
        # rad/s^2) that falls short by a age^2 / 2 (12 mrad at 9 ms), caught up within the
        # limits; within 0.03 rad (1.5 mm of cable)
        assert r.f.max_lag_seen < 0.03
    else:
        assert wobble > 1e-3


@pytest.mark.parametrize('delay', [0.0, 0.05])
def test_a_command_delay_follows_late_commands_exactly(delay):
    """Arrivals 1 to 46 ms after their stamps (every fifth 46 ms, the ones after it bunched).

    With command_delay 50 ms (a jitter buffer) the drive targets are the plan itself, command_delay
    plus the smallest transport delay later: no cycle held back, no catch-up. Without it the
    late commands are extrapolated and caught up at the limits, off the plan.
    """
    rng = np.random.default_rng(11)
    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, min_angle=-400.0,
                            max_angle=400.0, command_delay=delay)
    r = Run(limits)
    d = np.array([1.0, -1.0, 0.5])
    arrive = 0.0
    for k in range(260):
        stamp = (k + 1) * T
        late = 0.0 if k == 0 else 0.045 if k % 5 == 4 else rng.uniform(0.0, 0.039)
        arrive = max(arrive, stamp + 0.001 + late)          # in order (one reliable stream)
        p, v = trapezoid(stamp)
        r.command(arrive, p * d, v * d, stamp=stamp)
    r.until(1.6)
    assert not r.halts
    r.assert_within_limits()
    assert np.allclose(r.x[-1], 18.0 * d, atol=1e-9)
    t = np.arange(len(r.targets)) * T - 0.001 - delay          # the plan time of each SYNC
    plan = np.array([trapezoid(ti)[0] for ti in t])[:, None] * d
    off = np.abs(r.x - plan)[int(0.06 / T):].max()
    if delay:
        assert r.f.catch_up_cycles == 0
        assert off < 2e-3               # the cubic between 5 ms samples, at the kinks
    else:
        assert r.f.catch_up_cycles > 10 and off > 0.05


def minimum_jerk(t, dist=18.0, duration=1.2):
    """Position (rad) and velocity (rad/s) of a minimum-jerk move, written out here."""
    s = min(max(t / duration, 0.0), 1.0)
    return (dist * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
            dist / duration * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4))


def test_the_jitter_buffer_joins_the_commands_of_a_sender_that_skipped_cycles():
    """A sender whose loop ran late and skipped ahead: stamps 5 ms apart, then 40 to 80 ms gaps.

    Its commands are still samples of one plan, position and velocity: the buffer's cubic
    between them (command_delay 90 ms, more than any gap) is the plan within the cubic's error
    (h^4/384 of the fourth derivative, under 1 mrad over 80 ms here) and no cycle is held
    back. Run ahead to the command after a gap instead, the drives would be up to
    command_delay ahead of the plan, held back at the limits. A pause longer than the
    watchdog's command_timeout is not joined (the test below).
    """
    rng = np.random.default_rng(3)
    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, min_angle=-400.0,
                            max_angle=400.0, command_delay=0.09)
    r = Run(limits)
    d = np.array([1.0, -1.0, 0.5])
    stamp, gaps = T, 0
    while stamp < 1.5:
        p, v = minimum_jerk(stamp)
        r.command(stamp + 0.001 + rng.uniform(0.0, 0.003), p * d, v * d, stamp=stamp)
        if rng.uniform() < 0.08:                    # a late loop: 8 to 16 cycles skipped
            stamp += T * rng.integers(8, 17)
            gaps += 1
        else:
            stamp += T
    r.until(1.8)
    assert gaps >= 5 and not r.halts
    r.assert_within_limits()
    t = np.arange(len(r.targets)) * T - 0.001 - 0.09           # the plan time of each SYNC
    plan = np.array([minimum_jerk(ti)[0] for ti in t])[:, None] * d
    assert r.f.catch_up_cycles == 0
    assert np.abs(r.x - plan)[int(0.1 / T):].max() < 2e-3
    assert np.allclose(r.x[-1], 18.0 * d, atol=1e-9)


def test_the_jitter_buffer_waits_on_its_first_command_and_restarts_without_stamps():
    from cdpc_ros.bridge_core.command_stream import CommandStream

    limits = FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX,
                            command_delay=0.05)
    s = CommandStream(limits)
    s.accept(10.0, [1.0, 2.0], [5.0, 0.0], stamp=1.0)      # placed at 10.05
    assert s.aim(10.02) == ([1.0, 2.0], [0.0, 0.0])          # at rest on it until then
    s.accept(10.005, [1.025, 2.0], [5.0, 0.0], stamp=1.005)
    q, v = s.aim(10.0525)                                     # halfway: on the line of 5 rad/s
    assert q == pytest.approx([1.0125, 2.0]) and v == pytest.approx([5.0, 0.0])
    s.accept(10.3, [3.0, 2.0], [5.0, 0.0], stamp=1.3)          # after a 295 ms pause
    assert s.aim(10.1) == ([3.0, 2.0], [5.0, 0.0])   # no curve across a gap: as unbuffered
    s.accept(10.31, [3.05, 2.0], [5.0, 0.0])                  # no stamp: no buffer
    assert s.aim(10.3100001)[0] == pytest.approx([3.05, 2.0], abs=1e-5)
    with pytest.raises(ValueError, match='command_delay'):
        FollowerLimits(cycle=T, max_velocity=VMAX, max_acceleration=AMAX, command_delay=0.1)


def test_the_command_stream_places_stamped_commands_at_the_smallest_delay_and_counts_lost():
    """CommandStream on its own: the period counts lost commands, the clock is stamp + offset."""
    from cdpc_ros.bridge_core.command_stream import CommandStream
    s = CommandStream(LIMITS)
    rng = np.random.default_rng(5)
    delays = 0.003 + rng.uniform(0.0, 0.004, 40)        # transport delay of each command (s)
    delays[7] = 0.001                                   # the fastest one sets the offset
    for k, d in enumerate(delays):
        stamp = 100.0 + 0.01 * k                          # sender's clock, 100 Hz
        tau = s.arrive(500.0 + 0.01 * k + d, 0, stamp)     # bridge clock 400 s ahead
        offset = 400.0 + min(delays[:k + 1])
        assert tau == pytest.approx(stamp + offset, abs=1e-9)
    # without stamps: 10 commands sent in 0.2 s with every second one lost
    s = CommandStream(LIMITS)
    for k in range(11):
        s.arrive(0.02 * k, lost=0 if k == 0 else 1)
    assert s.period == pytest.approx(0.01)
    assert s.sent == 21


def test_check_command_names_what_is_wrong():
    from cdpc_ros.bridge_core.follower_limits import check_command
    assert check_command(LIMITS, 3, [1, 2, 3], [0, 0, 1])[2] == ''
    assert 'malformed' in check_command(LIMITS, 3, [1, 2], None)[2]
    assert 'malformed' in check_command(LIMITS, 3, ['a', 2, 3], None)[2]
    assert 'outside the winch range' in check_command(LIMITS, 3, [1, 2, 401.0], None)[2]
    assert 'not 3 finite' in check_command(LIMITS, 3, [1, 2, 3], [0, math.nan, 0])[2]
    assert 'not 3 finite' in check_command(LIMITS, 3, [1, 2, 3], ['x', 0, 0])[2]
    assert 'winch 2: commanded velocity' in check_command(LIMITS, 3, [1, 2, 3], [0, -41, 0])[2]


@pytest.mark.parametrize('late', [0.001, 0.002])
def test_syncs_that_go_out_late_step_the_plan_by_one_cycle_and_hold_nothing_back(late):
    """SYNCs late by up to 1 or 2 ms (a loaded bridge), a stamped smooth planned stream with
    velocity fields: no cycle is held back by the limits, and the targets' velocity changes per
    cycle by little more than the plan's own. Stepping each SYNC to its own time asked for up to
    1.4x the plan's velocity and met the acceleration limit (8 and 61 cycles held back)."""
    rng = np.random.default_rng(4)
    f = CommandFollower(LIMITS, [0.0, 0.0, 0.0])
    d = np.array([1.0, -1.0, 0.5])
    span, top = 1.2, 15.0                      # s, rad/s: v = top (1 - cos(2 pi t / span)) / 2

    def plan(t):
        t = min(max(t, 0.0), span)
        w = 2 * math.pi / span
        return top / 2 * (t - math.sin(w * t) / w), top / 2 * (1 - math.cos(w * t))

    events = [(k * T + 0.0005, 'command', k) for k in range(300)]
    events += [(k * T + rng.uniform(0.0, late), 'sync', k) for k in range(1, 300)]
    xs = []
    for t, kind, k in sorted(events):
        if kind == 'command':
            p, v = plan(k * T)
            assert f.on_command(t, p * d, v * d, 0, 50.0 + k * T) == ''
            f.next_targets(t)
        else:
            xs.append(f.sync(t)[0])
    dv = np.max(np.abs(np.diff(np.diff(xs, axis=0), axis=0))) / T
    own = top / 2 * (2 * math.pi / span) * T   # the plan's largest velocity step per cycle
    assert f.catch_up_cycles == 0
    # the grid's phase pull: GRID_GAIN of the SYNC's jitter, at the top speed
    assert dv <= own + CommandFollower.GRID_GAIN * top * late / T * 1.5, dv
    assert np.allclose(xs[-1], plan(span)[0] * d, atol=1e-9)
