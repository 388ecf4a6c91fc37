# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""statics_node started as ``ros2 run`` does, every service called through DDS."""

import math
import subprocess

from cdpc_interfaces.srv import ComputeInclination, ComputeWorkspace, DistributeTensions
from helpers.ros_fixtures import CONFIG, running_nodes, set_parameter
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters

from cdpc_ros.client.launching import executable, NodeProcess
from cdpc_ros.client.calls import call
from cdpc_ros.model import inclination as inc
from cdpc_ros.model import statics
from cdpc_ros.model import workspace as ws
from cdpc_ros.model.stiffness import stiffness


@pytest.fixture(scope='module')
def statics_node(tmp_path_factory, crane):
    with running_nodes(tmp_path_factory.mktemp('statics'), ('statics_node', [])) as (node, procs):
        clients = {
            'tensions': node.create_client(DistributeTensions, 'cdpc/distribute_tensions'),
            'inclination': node.create_client(ComputeInclination, 'cdpc/compute_inclination'),
            'workspace': node.create_client(ComputeWorkspace, 'cdpc/compute_workspace'),
        }
        for c in clients.values():
            assert c.wait_for_service(timeout_sec=30.0), procs[0].output()
        yield node, clients, procs[0]


def test_distribute_tensions_matches_the_model(statics_node, crane):
    node, clients, _ = statics_node
    res = call(node, clients['tensions'], DistributeTensions.Request(x=0.3, y=2.0,
                                                                     payload_mass=4.0))
    assert res.success, res.message
    eq = statics.stable_equilibrium(crane, (0.3, 2.0), 4.0)
    np.testing.assert_allclose(res.tensions, eq.tensions, rtol=1e-12)
    assert res.theta == pytest.approx(eq.theta, abs=1e-12)
    assert res.delta_t == pytest.approx(eq.tensions[1] - eq.tensions[0])
    margin, feasible = statics.tension_margin(crane, eq.tensions)
    assert res.margin == pytest.approx(margin) and res.feasible == feasible
    np.testing.assert_allclose(np.reshape(res.stiffness, (4, 4)),
                               stiffness(crane, (0.3, 2.0), eq.theta, eq.tensions), rtol=1e-12)
    assert res.stable


def test_statics_node_serves_on_the_single_threaded_executor_too(statics_node, tmp_path, crane):
    """executor:=single (rclpy's SingleThreadedExecutor instead of the EventsExecutor) serves
    the same answers; an unknown executor stops the node at start-up with a message."""
    node = statics_node[0]
    proc = NodeProcess('statics_node', CONFIG, ['-p', 'executor:=single', '-r', '__ns:=/single'],
                       log_dir=str(tmp_path))
    try:
        client = node.create_client(DistributeTensions, '/single/cdpc/distribute_tensions')
        assert client.wait_for_service(timeout_sec=30.0), proc.output()
        res = call(node, client, DistributeTensions.Request(x=-0.2, y=1.6, payload_mass=7.0), 30.0)
        assert res.success, res.message
        eq = statics.stable_equilibrium(crane, (-0.2, 1.6), 7.0)
        np.testing.assert_allclose(res.tensions, eq.tensions, rtol=1e-12)
        assert "spun by rclpy's SingleThreadedExecutor" in proc.output()
        assert "spun by rclpy's EventsExecutor" in statics_node[2].output()
    finally:
        assert proc.stop() in (0, -2), proc.output()[-3000:]
    bad = subprocess.run([executable('statics_node'), '--ros-args', '--params-file', CONFIG,
                          '-p', 'executor:=threads'], capture_output=True, text=True, timeout=30)
    assert bad.returncode != 0
    assert "executor must be one of ('single', 'events'), got 'threads'" in bad.stderr


def test_parameter_changes_are_validated(statics_node, crane):
    """Through statics/set_parameters: an unknown inclination_method, a non-finite
    workspace.y_min and a change of the read-only executor are refused with a reason; a valid
    method is taken and becomes compute_inclination's default."""
    node, clients, _ = statics_node
    params = node.create_client(SetParameters, 'statics/set_parameters')
    assert params.wait_for_service(timeout_sec=10.0)
    bad = set_parameter(node, params, 'inclination_method', 'newton')
    assert not bad.successful and "inclination_method must be one of ('exact', 'icr')" in \
        bad.reason
    bad = set_parameter(node, params, 'workspace.y_min', math.nan)
    assert not bad.successful and 'workspace.y_min must be finite' in bad.reason
    bad = set_parameter(node, params, 'executor', 'single')
    assert not bad.successful and 'read-only' in bad.reason
    # the grid is capped where it still answers in about 1.5 s (10 000 000 points would take
    # about a minute and 3 GB, holding every request behind it)
    bad = set_parameter(node, params, 'workspace.max_points', 10_000_000)
    assert not bad.successful
    # a floor above the exit points: refused with the reason, not an empty grid
    assert set_parameter(node, params, 'workspace.y_min', 1e6).successful
    try:
        res = call(node, clients['workspace'], ComputeWorkspace.Request(
            total_mass=8.0, max_payload_height=1.0, resolution=0.1))
        assert not res.success and 'workspace.y_min 1000000.0 m is not below the exit points' \
            in res.message, res.message
    finally:
        assert set_parameter(node, params, 'workspace.y_min', 0.0).successful
    try:
        assert set_parameter(node, params, 'inclination_method', 'icr').successful
        req = ComputeInclination.Request(x=0.2, y=2.1, payload_mass=3.0, hoist_length=0.9,
                                         method='')
        res = call(node, clients['inclination'], req)
        assert res.success, res.message
        ref = inc.inclination(crane, (0.2, 2.1), 3.0, 0.9, 'icr')
        assert res.theta_loaded == pytest.approx(ref.theta_loaded, abs=1e-12)
        assert res.theta_loaded != pytest.approx(
            inc.inclination(crane, (0.2, 2.1), 3.0, 0.9, 'exact').theta_loaded, abs=1e-9)
    finally:
        assert set_parameter(node, params, 'inclination_method', 'exact').successful


@pytest.mark.parametrize('method', ['exact', 'icr', ''])
def test_compute_inclination_matches_the_model(statics_node, crane, method):
    node, clients, _ = statics_node
    req = ComputeInclination.Request(x=-0.4, y=2.3, payload_mass=6.0, hoist_length=1.1,
                                     method=method)
    res = call(node, clients['inclination'], req)
    assert res.success, res.message
    ref = inc.inclination(crane, (-0.4, 2.3), 6.0, 1.1, method or 'exact')
    assert res.theta_natural == pytest.approx(ref.theta_natural, abs=1e-12)
    assert res.theta_loaded == pytest.approx(ref.theta_loaded, abs=1e-12)
    assert res.theta_parasitic == pytest.approx(ref.theta_parasitic, abs=1e-12)
    np.testing.assert_allclose(res.roots_loaded, ref.roots_loaded)
    np.testing.assert_allclose([res.end_effector_loaded.x, res.end_effector_loaded.y],
                               ref.end_effector_loaded)
    assert res.positioning_error == pytest.approx(ref.positioning_error)


def test_compute_workspace_matches_the_model(statics_node, crane):
    node, clients, _ = statics_node
    req = ComputeWorkspace.Request(total_mass=8.0, max_payload_height=1.0, resolution=0.1)
    res = call(node, clients['workspace'], req, timeout=30.0)
    assert res.success, res.message
    ref = ws.required_height(crane, 8.0, 1.0)
    assert res.required_ceiling_distance == pytest.approx(ref.ceiling_distance)
    assert res.required_building_height == pytest.approx(ref.ceiling_distance + 1.0)
    feasible = np.reshape(res.feasible, (len(res.grid_y), len(res.grid_x)))
    ref_grid, _, _ = ws.workspace_grid(crane, 8.0 - crane.mass, np.array(res.grid_x),
                                       np.array(res.grid_y))
    assert np.array_equal(feasible, ref_grid)
    assert 0 < feasible.mean() < 1
    assert len(res.boundary_x) == len(res.boundary_y12) == len(res.boundary_y3)


@pytest.mark.parametrize('service, fields, words', [
    ('tensions', dict(x=math.nan, y=2.0, payload_mass=1.0), 'platform x must be finite'),
    ('tensions', dict(x=0.0, y=math.inf, payload_mass=1.0), 'platform y must be finite'),
    ('tensions', dict(x=0.0, y=2.0, payload_mass=-2.0), 'payload mass must be >= 0'),
    ('tensions', dict(x=0.0, y=2.0, payload_mass=500.0), 'exceeds the rating'),
    ('tensions', dict(x=9.0, y=2.0, payload_mass=1.0), 'outside the frame'),
    ('tensions', dict(x=0.0, y=3.2, payload_mass=1.0), 'outside the frame'),
    ('inclination', dict(x=0.0, y=2.0, payload_mass=1.0, hoist_length=1.0, method='best'),
     'unknown inclination method'),
    ('inclination', dict(x=0.0, y=2.0, payload_mass=1.0, hoist_length=-1.0, method='icr'),
     'hoist length must be >= 0'),
    ('workspace', dict(total_mass=1.0, max_payload_height=1.0, resolution=0.1),
     'less than the platform mass'),
    ('workspace', dict(total_mass=8.0, max_payload_height=1.0, resolution=0.0),
     'resolution must be > 0'),
    ('workspace', dict(total_mass=8.0, max_payload_height=1.0, resolution=1e-5),
     'workspace.max_points'),
    ('workspace', dict(total_mass=8.0, max_payload_height=math.nan, resolution=0.1),
     'max payload height must be finite'),
])
def test_bad_requests_answer_success_false(statics_node, service, fields, words):
    node, clients, _ = statics_node
    kind = {'tensions': DistributeTensions, 'inclination': ComputeInclination,
            'workspace': ComputeWorkspace}[service]
    res = call(node, clients[service], kind.Request(**fields))
    assert not res.success
    assert words in res.message


POOL = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300, 1e-300, 5e-324]


def _fuzz_value(rng, low, high):
    r = rng.random()
    if r < 0.4:
        return float(rng.choice(POOL))
    if r < 0.5:
        return float(rng.normal(0, 1e6))
    return float(rng.uniform(low, high))


def test_fuzz_every_service_1000_requests(statics_node):
    node, clients, proc = statics_node
    rng = np.random.default_rng(2026)
    answered = {'tensions': 0, 'inclination': 0, 'workspace': 0}
    for _ in range(1000):
        req = DistributeTensions.Request(x=_fuzz_value(rng, -1.2, 1.2),
                                         y=_fuzz_value(rng, -0.5, 3.5),
                                         payload_mass=_fuzz_value(rng, -2, 12))
        res = call(node, clients['tensions'], req)
        assert res.success or res.message
        answered['tensions'] += 1
        method = str(rng.choice(['exact', 'icr', '', 'EXACT', '\x00', 'x' * 300]))
        req = ComputeInclination.Request(x=_fuzz_value(rng, -1.2, 1.2),
                                         y=_fuzz_value(rng, -0.5, 3.5),
                                         payload_mass=_fuzz_value(rng, -2, 12),
                                         hoist_length=_fuzz_value(rng, -1, 3), method=method)
        res = call(node, clients['inclination'], req)
        assert res.success or res.message
        answered['inclination'] += 1
        req = ComputeWorkspace.Request(total_mass=_fuzz_value(rng, 0, 20),
                                       max_payload_height=_fuzz_value(rng, -1, 3),
                                       resolution=_fuzz_value(rng, 0.2, 1.0))
        res = call(node, clients['workspace'], req, timeout=30.0)
        assert res.success or res.message
        answered['workspace'] += 1
    assert answered == {'tensions': 1000, 'inclination': 1000, 'workspace': 1000}
    assert proc.alive()
    res = call(node, clients['tensions'], DistributeTensions.Request(x=0.0, y=2.0,
                                                                     payload_mass=1.0))
    assert res.success
