# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Motion planning of the kinematics node: requests to checked plans, without ROS.

A request (move_to, pick_and_place) is validated, then planned as a chain of jerk-limited
task-space segments (cdpc_ros.planning.trajectory) through the compensated inverse kinematics;
segments that move the payload horizontally are input-shaped against its pendulum swing at their
hoist length (cdpc_ros.planning.shaping). The planners are generators that yield between inverse
kinematics solutions, so that a control loop can run them in its idle time
(cdpc_ros.timing.loop.IdleJob); their return value is the plan.

Task space: ``(E_x, P_y, h_l)``, payload x, platform height and hoist length (m).
"""

from dataclasses import dataclass
import enum
import math

import numpy as np

from cdpc_ros.planning import shaping
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.model.kinematics import inverse_kinematics, MODES
from cdpc_ros.model.params import check_finite, check_mass


class MotionState(str, enum.Enum):
    """States of the kinematics node's motion; the values are MotionStatus's constants."""

    IDLE = 'idle'
    WAITING = 'waiting'
    MOVING = 'moving'
    STOPPING = 'stopping'
    ABORTED = 'aborted'


#: The phases of a pick-and-place, in order (MotionStatus.detail while it runs).
PICK_AND_PLACE_PHASES = ('lift to clearance', 'traverse to pick', 'lower to pick',
                         'wait at pick', 'take up the payload', 'lift the payload',
                         'traverse to place', 'lower to place', 'wait at place')

#: Smallest payload travel (m) of a segment that is shaped.
SHAPE_TRAVEL = 1e-3

#: Smallest hoist change (m) that makes a shaped move go up first or down last.
HOIST_CHANGE = 0.01

#: Time step (s) of the reference's samples on which a ZV shaper is fitted to the schedule of
#: swing periods (cdpc_ros.planning.shaping.zv_on_schedule).
SCHEDULE_STEP = 0.005

#: Shortest time (s) over which the hoist takes up a payload at the pick: its weight moves from
#: the ground to the cables (their stretch) over it, not in one control cycle.
TAKE_UP = 0.5


@dataclass(frozen=True)
class Planner:
    """What plans are made with.

    Attributes
    ----------
    crane : CraneParams
    mode : str
        Compensation: one of cdpc_ros.model.kinematics.MODES.
    limits : cdpc_ros.planning.trajectory.Limits
        Task-space velocity, acceleration, jerk.
    shaping : str
        Shaper of the horizontal travel: one of cdpc_ros.planning.shaping.SHAPERS.
    travel_height : float
        Platform height P_y of the motions (m).
    clearance : float
        Default lift above the pick and place points (m).
    dwell : float
        Wait at the pick and place points (s).
    """

    crane: object
    mode: str
    limits: object
    shaping: str = 'zv'
    travel_height: float = 2.4
    clearance: float = 0.3
    dwell: float = 0.5

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f'compensation must be one of {MODES}, got {self.mode!r}')
        if self.shaping not in shaping.SHAPERS:
            raise ValueError(f'sway_shaping must be one of {shaping.SHAPERS}, '
                             f'got {self.shaping!r}')
        for name in ('travel_height', 'clearance', 'dwell'):
            check_finite(name, getattr(self, name))
        if self.clearance < 0 or self.dwell < 0:
            raise ValueError('clearance and dwell must be >= 0')

    def task_point(self, xy, payload_mass, py):
        """Return the task state (E_x, P_y, h_l) that puts the payload on xy, with its IK."""
        ik = inverse_kinematics(self.crane, xy, payload_mass, py, self.mode)
        return np.array([xy[0], py, ik.hoist_length]), ik

    def swing_period(self, task, payload_mass, ik=None):
        """Small-swing period (s) of the payload at a task state (:func:`swing_period`)."""
        if ik is None:
            ik = inverse_kinematics(self.crane, (task[0], 0.0), payload_mass, task[1],
                                    self.mode, hoist_length=task[2])
        return swing_period(self.crane, ik, payload_mass)

    def shaper(self, start, end, payload_mass, ik_start=None, ik_end=None):
        """Return the impulses for a segment from start to end, or None if it needs none.

        The period is the mean of the swing periods at both ends (:func:`swing_period`).
        """
        if self.shaping == 'none' or abs(end[0] - start[0]) < SHAPE_TRAVEL:
            return None
        period = 0.5 * (self.swing_period(start, payload_mass, ik_start)
                        + self.swing_period(end, payload_mass, ik_end))
        return shaping.impulses(self.shaping, period)

    def segment(self, label, start, end, payload_mass, mass_end=None, iks=(None, None)):
        """Plan a jerk-limited segment, shaped if it moves the payload horizontally.

        A generator that yields between inverse kinematics solutions (see
        :meth:`scheduled_zv`); returns (through StopIteration) the Segment.
        """
        seg = tj.plan_segment(label, start, end, payload_mass, self.limits,
                              self.shaper(start, end, payload_mass, *iks), mass_end)
        if seg.shaped and self.shaping == 'zv':
            seg = yield from self.scheduled_zv(seg)
        return seg

    #: Poses along a shaped segment at which the swing's period is computed for its schedule.
    SCHEDULE_POSES = 9

    def scheduled_zv(self, seg):
        """Return the segment with its ZV impulses for the period at each pose along it.

        The swing's period (:func:`swing_period`) at SCHEDULE_POSES poses of the ZV-shaped segment,
        evenly in time, interpolated between them, gives the schedule of frequencies on which
        :func:`cdpc_ros.planning.shaping.zv_on_schedule` cancels the swing. A generator that yields
        before each pose; a pose without an inverse kinematics solution keeps the constant-period
        ZV (the plan's check reports that pose).
        """
        times = np.linspace(0.0, seg.duration, self.SCHEDULE_POSES)
        omegas, theta = [], None
        for t in times:
            yield
            task = seg.sample(t)[0]
            try:
                ik = inverse_kinematics(self.crane, (task[0], 0.0), seg.payload_mass, task[1],
                                        self.mode, theta_guess=theta, hoist_length=task[2])
            except ValueError:
                return seg
            theta = ik.theta
            omegas.append(2.0 * math.pi / swing_period(self.crane, ik, seg.payload_mass))
        ref, step = seg.reference, SCHEDULE_STEP
        n = int(math.ceil((ref.duration + 1.3 * seg.shaper[-1][0]) / step)) + 1
        samples = step * np.arange(n + 1)
        reference = np.empty(n + 1)
        for k, t in enumerate(samples):
            if k % 200 == 0:
                yield
            reference[k] = ref.at(min(t, ref.duration))[0][0]
        yield
        omega = np.interp(samples[:-1] + 0.5 * step, times, omegas)
        impulses = shaping.zv_on_schedule(reference, omega, step, seg.shaper)
        return tj.Segment(seg.label, seg.start, seg.end, seg.payload_mass,
                          ref.duration + impulses[-1][0], ref, tuple(impulses), seg.mass_end)

    def move(self, start, target, payload_mass, platform_height=math.nan):
        """Plan a move of the payload to target (a generator: see the module docstring).

        Parameters
        ----------
        start : array_like, shape (3,)
            Present task state.
        target : array_like, shape (2,)
            Payload point (m).
        payload_mass : float
            (kg)
        platform_height : float
            P_y (m); NaN: travel_height.

        Returns (through StopIteration) ``(Plan, IKSolution at the target)``.

        Raises
        ------
        ValueError
            Saying what is wrong with the request, or why it cannot be planned.
        """
        target = _point('target', target)
        ml = check_mass('payload mass', payload_mass, self.crane.max_payload)
        py = self.travel_height if math.isnan(platform_height) else \
            check_finite('platform height', platform_height)
        start = np.asarray(start, float)
        end, ik = self.task_point(target, ml, py)
        yield
        corner = self.corner(start, end, ml)
        if corner is None:
            only = yield from self.segment('move', start, end, ml, iks=(None, ik))
            return tj.Plan([only]), ik
        yield
        up_first = end[2] < start[2]
        labels = ('hoist', 'traverse') if up_first else ('traverse', 'lower')
        first = yield from self.segment(labels[0], start, corner, ml)
        second = yield from self.segment(labels[1], corner, end, ml, iks=(None, ik))
        return tj.Plan([first, second]), ik

    def corner(self, start, end, payload_mass):
        """Where a shaped move turns, or None for a straight one.

        A move that travels horizontally and changes the hoist length would swing at a changing
        period, which no fixed shaper cancels: shaped, it goes up first or down last (a crane
        operator's habit), so that the horizontal travel keeps one hoist length. Up first: the
        hoist and the platform height change at the start, then the traverse; down last: the
        traverse at the start's height, then the rest. None when there is no shaping, no
        horizontal travel, no hoist change, or the corner is not a pose of the crane.
        """
        if self.shaping == 'none' or abs(end[0] - start[0]) < SHAPE_TRAVEL \
                or abs(end[2] - start[2]) < HOIST_CHANGE:
            return None
        corner = np.array([start[0], end[1], end[2]]) if end[2] < start[2] else \
            np.array([end[0], start[1], start[2]])
        try:
            inverse_kinematics(self.crane, (corner[0], 0.0), payload_mass, corner[1],
                               self.mode, hoist_length=corner[2])
        except ValueError:
            return None
        return corner

    def pick_and_place(self, start, mass_now, pick, place, payload_mass, clearance=0.0):
        """Plan a pick-and-place (a generator returning the Plan); phases PICK_AND_PLACE_PHASES.

        ``mass_now`` is the payload on the hook at the start (kg); ``clearance`` <= 0 takes the
        default. Raises ValueError saying what is wrong.
        """
        pick, place = _point('pick', pick), _point('place', place)
        check_finite('clearance', clearance)
        ml = check_mass('payload mass', payload_mass, self.crane.max_payload)
        empty = check_mass('payload on the hook', mass_now, self.crane.max_payload)
        lift = max(pick[1], place[1]) + (clearance if clearance > 0 else self.clearance)
        py = self.travel_height
        start = np.asarray(start, float)
        pt, iks = {}, {}
        for name, xy, mass in (
                ('above_now', (start[0], lift), empty), ('above_pick', (pick[0], lift), empty),
                ('at_pick', pick, empty), ('at_pick_loaded', pick, ml),
                ('above_pick_loaded', (pick[0], lift), ml), ('above_place', (place[0], lift), ml),
                ('at_place', place, ml)):
            pt[name], iks[name] = self.task_point(xy, mass, py)
            yield
        seg = self.segment
        lift_, traverse1, lower1, wait1, take, lift2, traverse2, lower2, wait2 = \
            PICK_AND_PLACE_PHASES
        # the payload is attached: same hook position, to the loaded IK's hoist length, the load
        # taken up as the hoist shortens (its mass ramps from empty to ml, over TAKE_UP at least)
        take_up = yield from seg(take, pt['at_pick'], pt['at_pick_loaded'], empty, ml)
        take_up.duration = max(take_up.duration, TAKE_UP)
        return tj.Plan([
            (yield from seg(lift_, start, pt['above_now'], empty)),
            (yield from seg(traverse1, pt['above_now'], pt['above_pick'], empty,
                            iks=(iks['above_now'], iks['above_pick']))),
            (yield from seg(lower1, pt['above_pick'], pt['at_pick'], empty)),
            tj.dwell(wait1, pt['at_pick'], empty, self.dwell),
            take_up,
            (yield from seg(lift2, pt['at_pick_loaded'], pt['above_pick_loaded'], ml)),
            (yield from seg(traverse2, pt['above_pick_loaded'], pt['above_place'], ml,
                            iks=(iks['above_pick_loaded'], iks['above_place']))),
            (yield from seg(lower2, pt['above_place'], pt['at_place'], ml)),
            tj.dwell(wait2, pt['at_place'], ml, self.dwell),
        ])


def swing_period(crane, ik, payload_mass):
    """Small-swing period (s) of the payload at a pose, with the hoist point's compliance.

    The hoist point H is not a fixed pivot: under a horizontal force F it moves by ``c F`` with
    ``c = J K^-1 J^T``, K the total stiffness (eq. 16 with the load stiffness,
    cdpc_ros.model.stiffness) and J = dH_x/d(p_x, p_y, theta, phi). The swing's restoring force
    ``m g x / h_l`` then also displaces the pivot: the pendulum is ``h_l + m g c`` long,
    ``T = 2 pi sqrt((h_l + m g c) / g)``. Against the MuJoCo plant: within 0.05 %, where
    ``2 pi sqrt(h_l / g)`` is 0.05 to 0.75 % short (test/sim/test_sim.py).
    """
    from cdpc_ros.model import geometry as geo
    from cdpc_ros.model.params import GRAVITY
    from cdpc_ros.model.stiffness import total_stiffness

    k = total_stiffness(crane, ik.p, ik.theta, ik.tensions, payload_mass)
    rh = geo.rotation(ik.theta) @ crane.h
    j = np.array([1.0, 0.0, -rh[1], 0.0])
    try:
        compliance = float(j @ np.linalg.solve(k, j))
    except np.linalg.LinAlgError:
        compliance = 0.0
    length = max(ik.hoist_length + payload_mass * GRAVITY * max(compliance, 0.0), 1e-3)
    return shaping.pendulum_period(length)


def _point(name, xy):
    """Return (x, y) of a point, each finite."""
    xy = np.asarray(xy, dtype=float)
    if xy.shape != (2,):
        raise ValueError(f'{name} must be a point (x, y), got {xy.tolist()!r}')
    check_finite(f'{name} x', xy[0])
    check_finite(f'{name} y', xy[1])
    return xy
