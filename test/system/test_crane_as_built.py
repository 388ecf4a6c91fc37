# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A crane that is not its model: the simulated crane built from a true crane, the nodes not.

The true crane is drawn by cdpc_ros.sim.true_crane from a fixed seed; the kinematics node and the
motor bridge run on the shipped crane.yaml and drives_sim.yaml (bench/soak.start_crane). Where
the payload must land is computed apart from the nodes: the nominal model's winch angles for the
target, paid out by the true winches, settled in a MuJoCo plant of the true crane file (as
scripts/sensitivity_table.py does). The instrument is judged against the plant's truth of the
same sample (both carry the sample's stamp).
"""

import math
import subprocess
import sys
import time

import can
from geometry_msgs.msg import PointStamped, PoseStamped
import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import JointState

from bench import soak
from helpers.drives_process import udp_channel
from cdpc_ros.canopen_master.backends import backend
from cdpc_ros.canopen_master.config import read_drives_yaml
from cdpc_ros.client.commander import CraneCommander, GoalStatus
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.ros.conversions import pose_theta
from cdpc_ros.sim import true_crane as tc
from cdpc_ros.sim.observer import from_frame, ObserverConfig
from cdpc_ros.sim.plant import Plant
from cdpc_ros.sim.plant_model import PlantConfig

SEED = 2
TARGET, HEIGHT = (0.3, 1.0), 2.4


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _where_the_true_crane_puts_it(true, crane_yaml):
    ik = inverse_kinematics(default_crane(), TARGET, 0.0, HEIGHT, 'exact')
    plant = Plant(PlantConfig.from_yaml(crane_yaml), 0.0,
                  (ik.p[0], ik.p[1], ik.theta, ik.hoist_length))
    plant.set_payouts(true.payouts(ik.motor_angles))
    plant.settle(60.0)
    return np.array(plant.payload)


def test_a_true_crane_places_the_payload_off_by_its_model_error_and_the_tracker_sees_it(
        tmp_path):
    true = tc.true_crane(default_crane(), SEED)
    crane_yaml, drives_yaml = tc.write_pair(true, config_path('crane.yaml'),
                                            config_path('drives_sim.yaml'), tmp_path / 'true')
    expected = _where_the_true_crane_puts_it(true, crane_yaml)
    assert np.hypot(*(expected - TARGET)) > 2e-3          # a model error worth the name
    procs = soak.start_crane(str(tmp_path), udp_channel(),
                             ['--crane', crane_yaml, '--drives', drives_yaml])
    rclpy.init()
    crane = CraneCommander('cdpc_true_crane')
    truth, seen = {}, {}
    crane.create_subscription(PointStamped, 'cdpc/payload_measured',
                              lambda m: truth.__setitem__(_stamp(m), m), 200)
    crane.create_subscription(PointStamped, 'cdpc/payload_observed',
                              lambda m: seen.__setitem__(_stamp(m), m), 200)
    try:
        soak.bring_up(crane, procs)
        assert crane.move_to(*TARGET, 0.0, HEIGHT)
        done = crane.wait_until_done(90.0)
        assert done.status == GoalStatus.SUCCEEDED, done
        from std_srvs.srv import Trigger

        res = crane.call_service(Trigger, 'cdpc_plant/steady_payload', Trigger.Request())
        assert res.success, res.message
        t0 = time.time()
        truth.clear()
        seen.clear()
        crane.spin_for(2.0)
        still = [m for t, m in truth.items() if t > t0]
        assert len(still) > 50, len(still)
        at = np.mean([(m.point.x, m.point.y) for m in still], axis=0)
        # where the true crane puts it, to the drives' counts and the plant's settling
        assert np.hypot(*(at - expected)) < 3e-4, (at, expected)
        # the tracker: its frame and the marker taken off, the truth of the same sample
        cfg = ObserverConfig()
        pairs = [(seen[t], truth[t]) for t in seen if t in truth]
        assert len(pairs) > 30, (len(seen), len(truth))
        assert all(o.header.frame_id == cfg.frame for o, _ in pairs)
        back = from_frame(cfg.pose, np.array([(o.point.x, o.point.y) for o, _ in pairs])) \
            - cfg.marker
        err = back - np.array([(m.point.x, m.point.y) for _, m in pairs])
        assert np.abs(err.mean(axis=0)).max() < 4 * cfg.noise / math.sqrt(len(pairs)) + 1e-6
        assert 0.5 * cfg.noise < np.std(err) < 2.0 * cfg.noise, np.std(err)
    finally:
        crane.destroy_node()
        rclpy.try_shutdown()
        for p in reversed(procs):
            p.stop()


def _position_actual(channel, node_ids):
    """Read each drive's 0x6064 by an SDO upload from a bus of the test's own."""
    bus = backend('udp_multicast').open(channel, 1_000_000)
    out = {}
    try:
        for nid in node_ids:
            deadline = time.monotonic() + 5.0
            bus.send(can.Message(arbitration_id=0x600 + nid, is_extended_id=False,
                                 data=bytes([0x40, 0x64, 0x60, 0x00, 0, 0, 0, 0])))
            while nid not in out and time.monotonic() < deadline:
                msg = bus.recv(0.5)
                if msg is not None and msg.arbitration_id == 0x580 + nid \
                        and bytes(msg.data[1:4]) == b'\x64\x60\x00':
                    out[nid] = int.from_bytes(bytes(msg.data[4:8]), 'little', signed=True)
    finally:
        bus.shutdown()
    return out


class _Crane:
    """The simulated crane as a process of its own, with or without its instruments."""

    def __init__(self, channel, args):
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'cdpc_ros.sim.process', '--channel', channel,
             '--realtime-priority', '0', *args], stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == 'ready'

    def close(self):
        self.proc.terminate()
        self.proc.wait(20.0)


def _platform_and_tensions(channel, args):
    """The plant's truth at power-on: the platform's pose and the cable tensions."""
    sim = _Crane(channel, ['--ros', *args])
    node = rclpy.create_node('cdpc_true_crane_probe')
    poses, tensions = [], []
    node.create_subscription(PoseStamped, 'cdpc/platform_measured', poses.append, 50)
    node.create_subscription(JointState, 'cdpc/cable_tensions_measured', tensions.append, 50)
    try:
        deadline = time.monotonic() + 30.0
        while len(poses) < 20 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert len(poses) >= 20 and tensions, 'the simulated crane published nothing'
        p = poses[-1].pose
        return (p.position.x, p.position.y, pose_theta(p)), np.array(tensions[-1].effort)
    finally:
        node.destroy_node()
        sim.close()


def _upward_pull(pose, tensions):
    """Sum of the cables' vertical pull on the platform (N), from the nominal A_i and B_i."""
    crane = default_crane()
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    pull = 0.0
    for a, b, t in zip(crane.a, crane.b, tensions):
        anchor = np.array([x + c * b[0] - s * b[1], y + s * b[0] + c * b[1]])
        u = (a - anchor) / np.linalg.norm(a - anchor)
        pull += t * u[1]
    return pull


def test_the_simulated_crane_is_its_true_files_and_never_the_nodes(tmp_path):
    """Changing only the true files changes the plant and the drives, as they say."""
    true = tc.TrueCrane(default_crane().replace(
        platform__mass=4.5, geometry__hoist_point=[0.05, -0.21]), np.array([0.0, 0.0, 0.0]))
    crane_yaml, _ = tc.write_pair(true, config_path('crane.yaml'),
                                  config_path('drives_sim.yaml'), tmp_path / 'plant')
    shifted = tc.TrueCrane(default_crane(), np.array([0.1, -0.2, 0.3]))
    _, drives_yaml = tc.write_pair(shifted, config_path('crane.yaml'),
                                   config_path('drives_sim.yaml'), tmp_path / 'drives')
    rclpy.init()
    try:
        (x0, y0, th0), t0 = _platform_and_tensions(udp_channel(), [])
        (x1, y1, th1), t1 = _platform_and_tensions(udp_channel(), ['--crane', crane_yaml])
    finally:
        rclpy.try_shutdown()
    # the cables' pull upward, at the pose the plant reports, holds the platform the true file
    # weighs (the plant at rest: an equilibrium residual of the vertical forces)
    for pose, t, mass in (((x0, y0, th0), t0, 3.0), ((x1, y1, th1), t1, 4.5)):
        assert _upward_pull(pose, t) == pytest.approx(mass * 9.81, rel=0.01), (mass, t)
    # the hoist point 2 cm right of eq. 71's: the platform powers on 2 cm left of the payload
    assert x1 - x0 == pytest.approx(-0.02, abs=2e-3)
    # the drives: the same crane's counts, read by SDO, moved by the true offsets
    configs = read_drives_yaml(config_path('drives_sim.yaml'))
    ids = [c.node_id for c in configs]
    counts = []
    for args in ([], ['--drives', drives_yaml]):
        channel = udp_channel()
        sim = _Crane(channel, args)
        try:
            counts.append(_position_actual(channel, ids))
        finally:
            sim.close()
    for cfg, d in zip(configs, shifted.offsets):
        moved = counts[1][cfg.node_id] - counts[0][cfg.node_id]
        assert moved == pytest.approx(-d * cfg.counts_per_rad, abs=2), cfg.node_id
