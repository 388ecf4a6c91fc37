# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""How a goal starts on the bridge: its refusals, with the bridge played by a stand-in.

GoalInterface.begin runs on a stand-in for the node that carries the real motion controller
and winch-state watch; the bridge's answer is its own trajectory check of what was sent.
"""

import threading
from types import SimpleNamespace

import numpy as np
import pytest

from cdpc_ros.bridge_core import trajectory as bridge_trajectory
from cdpc_ros.kinematics.goals import GoalInterface
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.controller import MotionController
from cdpc_ros.planning.motion import MotionState, Planner
from cdpc_ros.planning.tracking import WinchWatch
from cdpc_ros.timing.loop import run_to_end

RATE = 200.0
LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


class Bridge:
    """The bridge's acceptance of a trajectory: its own check against the drives' targets."""

    def __init__(self, crane, present):
        self.present = np.asarray(present, float)
        self.limits = bridge_trajectory.TrajectoryLimits(
            min_angle=-1e3, max_angle=1e3, max_velocity=crane.winch_max_velocity,
            max_acceleration=crane.winch_max_acceleration, cycle=1.0 / RATE,
            start_tolerance=0.01)
        self.played = []

    def play(self, samples):
        t, q, qd = samples.winch_trajectory()
        bridge_trajectory.validate(bridge_trajectory.JOINTS, t, q, qd, self.limits,
                                   self.present)
        self.played.append(samples)
        return 0.0


def _node(crane, held_q, present):
    ctl = MotionController(crane, RATE)
    ctl.start_from(forward_kinematics(crane, held_q, 0.0), held_q, 0.0)
    ctl.set_following(True)
    watch = WinchWatch(crane.winch_max_velocity)
    for k in range(5):
        watch.add(0.005 * k, held_q)
    node = SimpleNamespace(ctl=ctl, watch=watch, _lock=threading.RLock(),
                           bridge=Bridge(crane, present),
                           get_logger=lambda: SimpleNamespace(info=lambda *a, **k: None))
    return SimpleNamespace(node=node)


def _plan(crane, ctl, target):
    plan, _ = run_to_end(Planner(crane, 'exact', LIMITS, 'none').move(ctl.task, target, 0.0))
    return plan, tj.check_plan(crane, plan, 1.0 / RATE, 'exact').plan_samples


def test_a_start_off_the_drives_drops_the_pose_held_to_measure_it_again(crane):
    q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    goals = _node(crane, q, q + np.array([0.0, 0.3, 0.0]))     # the drives are elsewhere
    ctl = goals.node.ctl
    plan, samples = _plan(crane, ctl, (0.2, 1.1))
    with pytest.raises(ValueError, match=r'refused: winch 2: the trajectory starts 0\.3 rad'):
        GoalInterface.begin(goals, 'move_to', plan, samples, (0.2, 1.1))
    assert not goals.node.bridge.played
    assert not ctl.holding and ctl.state == MotionState.WAITING
    assert 'measured again' in ctl.detail and ctl.refusal().startswith('refused: no pose yet')
    assert goals.node.watch.run == 0 and goals.node.watch.latest is None


def test_a_start_at_the_drives_is_played_and_the_pose_kept(crane):
    q = inverse_kinematics(crane, (-0.2, 1.2), 0.0, 2.4).motor_angles
    goals = _node(crane, q, q + 1e-4)
    ctl = goals.node.ctl
    plan, samples = _plan(crane, ctl, (0.2, 1.1))
    GoalInterface.begin(goals, 'move_to', plan, samples, (0.2, 1.1))
    assert len(goals.node.bridge.played) == 1 and ctl.state == MotionState.MOVING
    assert goals.node.watch.run == 5
