# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What a recorded run says: the figures of the demo's table, from a rosbag2 bag.

The plant's measurements (``cdpc/payload_measured``, ``cdpc/cable_tensions_measured``) give the
payload's error at the place point and its residual sway over the place dwell, and the tensions;
the controller's own estimate (``cdpc/payload_estimate``, the forward model of the measured winch
angles) is a second column; the winch states give the parasitic inclination through the model.
What the drives were sent at each SYNC (a sniffer's frames of the CAN bus) is compared with the
planned trajectories (``cdpc/planned_trajectory``): the SYNCs held back from the plan.
"""

import math

import numpy as np

from cdpc_ros.ros.conversions import joint_positions, stamp_seconds, WINCH_NAMES
from cdpc_ros.planning.motion import PICK_AND_PLACE_PHASES

#: The phase whose window is the place dwell.
PLACE_DWELL = PICK_AND_PLACE_PHASES[-1]


def _within(messages, lo, hi):
    return [(t, m) for t, m in messages if lo <= t <= hi]


def dwell_window(bag, lo, hi, phase=PLACE_DWELL):
    """(start, end) receive times of a phase within [lo, hi], from cdpc/motion_status.

    Raises
    ------
    ValueError
        If the phase does not appear.
    """
    statuses = _within(bag.get('/cdpc/motion_status', []), lo, hi)
    start = next((t for t, m in statuses if m.detail == phase), None)
    if start is None:
        raise ValueError(f'no "{phase}" phase in the bag between {lo:.1f} and {hi:.1f}')
    end = next((t for t, m in statuses if t > start and m.detail != phase), hi)
    return start, end


def point_series(bag, topic, lo, hi):
    """Return (times, xy array) of a PointStamped topic within [lo, hi]."""
    msgs = _within(bag.get(topic, []), lo, hi)
    return (np.array([t for t, _ in msgs]),
            np.array([[m.point.x, m.point.y] for _, m in msgs]).reshape(-1, 2))


def at_place(bag, topic, window, place):
    """Error (m) of the mean point at the place, and its peak-to-peak sway in x (m)."""
    _, xy = point_series(bag, topic, *window)
    if not len(xy):
        return math.nan, math.nan
    mean = xy.mean(axis=0)
    return float(np.hypot(*(mean - np.asarray(place)))), float(np.ptp(xy[:, 0]))


def tensions(bag, crane, lo, hi):
    """(largest tension, smallest margin to [t_min, t_max]) measured by the plant (N)."""
    msgs = _within(bag.get('/cdpc/cable_tensions_measured', []), lo, hi)
    if not msgs:
        return math.nan, math.nan
    t = np.array([list(m.effort) for _, m in msgs])
    margin = min(float(np.min(t - crane.t_min)), float(np.min(crane.t_max - t)))
    return float(np.max(t)), margin


def parasitic(bag, crane, lo, hi, samples=200):
    """Return the largest parasitic inclination (rad) along the run.

    theta_m - theta_n of the paper's section 5, at the forward model's poses of the measured
    winch angles (``samples`` of them).
    """
    from cdpc_ros.model.inclination import inclination
    from cdpc_ros.model.forward import forward_kinematics

    states = _within(bag.get('/cdpc/winch_states', []), lo, hi)
    masses = bag.get('/cdpc/payload_mass', [])

    def mass_at(t):
        current = 0.0
        for tm, m in masses:
            if tm > t:
                break
            current = m.data
        return current

    worst, guess = 0.0, None
    for t, msg in states[::max(1, len(states) // samples)]:
        m = mass_at(t)
        try:
            f = forward_kinematics(crane, joint_positions(msg, WINCH_NAMES), m, guess)
        except ValueError:
            guess = None
            continue
        guess = [*f.p, f.theta, f.drum_angle]
        if m > 0:
            try:
                worst = max(worst, abs(inclination(crane, f.p, m, f.hoist_length)
                                       .theta_parasitic))
            except ValueError:
                pass
    return worst


def command_periods(bag, lo, hi):
    """(median, p99) of the motor commands' periods (s), by their stamps."""
    stamps = np.array([stamp_seconds(c.header.stamp)
                       for _, c in _within(bag.get('/cdpc/motor_commands_planned', []), lo, hi)])
    if len(stamps) < 3:
        return math.nan, math.nan
    d = np.diff(stamps)
    return float(np.median(d)), float(np.percentile(d, 99))


def trajectory_arrays(msg):
    """(t s, q rad, qd rad/s) of a trajectory_msgs/JointTrajectory, winch_1..3 in order.

    Raises
    ------
    ValueError
        If it does not name the three winches, or a point lacks a position or a velocity.
    """
    try:
        order = [list(msg.joint_names).index(n) for n in WINCH_NAMES]
    except ValueError:
        raise ValueError(f'the trajectory names {list(msg.joint_names)}, not {WINCH_NAMES}')
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
    q = np.array([[p.positions[i] for i in order] for p in msg.points])
    qd = np.array([[p.velocities[i] for i in order] for p in msg.points])
    return t, q, qd


def held_back_cycles(bag, frames, configs, cycle, lo, hi):
    """(held, played, late) SYNCs of the trajectories the bridge started within [lo, hi].

    ``frames``: the bus as a sniffer process recorded it (wall clock, as the stamps of
    ``cdpc/planned_trajectory``: the start the bridge reported); see
    :func:`cdpc_ros.client.sniffer.held_back`.
    """
    from cdpc_ros.client.sniffer import held_back

    out = np.zeros(3, dtype=int)
    for start, msg in _within(bag.get('/cdpc/planned_trajectory', []), lo, hi):
        out += held_back(frames, configs, *trajectory_arrays(msg), start, cycle)
    return tuple(int(x) for x in out)


def run_metrics(crane, bag, run, place, bus=None):
    """Every figure of one run: a dict of the demo's JSON (lengths in mm, times in s).

    ``bus``: (frames, drive configs, SYNC period) of the CAN bus, for the held-back SYNCs.
    """
    lo, hi = run['window']
    window = dwell_window(bag, lo, hi)
    plant_error, sway = at_place(bag, '/cdpc/payload_measured', window, place)
    estimate_error, _ = at_place(bag, '/cdpc/payload_estimate', window, place)
    t_max, margin = tensions(bag, crane, lo, hi)
    p50, p99 = command_periods(bag, lo, hi)
    held, played, late = held_back_cycles(bag, *bus, lo, hi) if bus else (-1, 0, 0)
    return {**{k: v for k, v in run.items() if k != 'window'},
            'plant_error_at_place_mm': plant_error * 1e3, 'residual_sway_mm': sway * 1e3,
            'estimate_error_at_place_mm': estimate_error * 1e3,
            'max_tension_N': t_max, 'min_margin_N': margin,
            'max_parasitic_deg': math.degrees(parasitic(bag, crane, lo, hi)),
            'period_ms_median': p50 * 1e3, 'period_ms_p99': p99 * 1e3,
            'held_back_cycles': held, 'played_cycles': played, 'late_syncs': late,
            'dwell_s': window[1] - window[0], 'window': list(run['window'])}
