# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The TF frames (cdpc_ros.ros.frames), composed here by hand from their quaternions.

A chain world -> cdpc_base -> cdpc_platform -> child must put each child where the paper's
equations put its point: the exits at A_i, the anchors at p + R(theta) b_i (eq. 2), the hoist at
eq. 70 and the payload at eq. 69, and world's z must be the crane's height (REP 103).
"""

import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest

from cdpc_ros.model import geometry as geo
from cdpc_ros.paths import default_crane
from cdpc_ros.ros import frames


def _matrix(tf):
    """The 4x4 homogeneous matrix of a geometry_msgs/Transform (unit quaternion x, y, z, w)."""
    q = tf.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    assert abs(x * x + y * y + z * z + w * w - 1.0) < 1e-12
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = tf.translation.x, tf.translation.y, tf.translation.z
    return m


def _tree(transforms):
    """child -> (parent, matrix)."""
    return {t.child_frame_id: (t.header.frame_id, _matrix(t.transform)) for t in transforms}


def _in(tree, frame, root):
    """The matrix of ``frame`` in ``root``, walking the parents."""
    m = np.eye(4)
    while frame != root:
        parent, step = tree[frame]
        m = step @ m
        frame = parent
    return m


@pytest.fixture
def crane():
    return default_crane()


def _all(crane, p, theta, payload, tree=frames.COMMANDED):
    stamp = Time(sec=5)
    static = frames.static_frames(crane, stamp).transforms
    moving = frames.moving_frames(stamp, p, theta, payload, tree)
    return _tree([*static, *moving])


def test_world_is_z_up_and_the_crane_stands_in_its_xz_plane(crane):
    tree = _all(crane, (0.1, 1.2), 0.0, (0.1, 0.5))
    base = _in(tree, frames.BASE, frames.WORLD)
    # the crane's x is the world's x, its y (up, against gravity) the world's z
    np.testing.assert_allclose(base[:3, :3] @ [1, 0, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(base[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    for i in range(3):
        exit_ = _in(tree, f'cdpc_exit_{i + 1}', frames.WORLD)[:3, 3]
        np.testing.assert_allclose(exit_, [crane.a[i][0], 0.0, crane.a[i][1]], atol=1e-12)


@pytest.mark.parametrize('theta', [0.0, 0.08, -0.05])
def test_the_platform_points_are_where_eq_2_puts_them(crane, theta):
    p = np.array([0.25, 1.1])
    hoist_length = 0.7
    payload = geo.end_effector(crane, p, theta, hoist_length)
    tree = _all(crane, p, theta, payload)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])          # eq. 2, counter-clockwise positive
    for i in range(3):
        anchor = _in(tree, f'cdpc_anchor_{i + 1}', frames.BASE)[:2, 3]
        np.testing.assert_allclose(anchor, p + rot @ crane.b[i], atol=1e-12)
    np.testing.assert_allclose(_in(tree, 'cdpc_center_of_mass', frames.BASE)[:2, 3],
                               p + rot @ crane.c, atol=1e-12)
    hoist = _in(tree, 'cdpc_hoist', frames.BASE)[:2, 3]
    np.testing.assert_allclose(hoist, geo.hoist_point(crane, p, theta), atol=1e-12)
    # the payload hangs straight below the hoist point (eq. 69), its axes the base's
    e = _in(tree, frames.PAYLOAD, frames.BASE)
    np.testing.assert_allclose(e[:2, 3], hoist - [0.0, hoist_length], atol=1e-12)
    np.testing.assert_allclose(e[:3, :3], np.eye(3), atol=1e-12)
    # the platform frame is turned by theta about z: its x axis points along (cos, sin)
    plat = _in(tree, frames.PLATFORM, frames.BASE)
    np.testing.assert_allclose(plat[:2, 0], [c, s], atol=1e-12)


def test_each_source_has_a_tree_of_its_own(crane):
    stamp = Time(sec=5)
    names = {t.child_frame_id: t.header.frame_id for tree in (frames.COMMANDED, frames.MEASURED,
                                                              frames.SIMULATED)
             for t in frames.moving_frames(stamp, (0.0, 1.0), 0.0, (0.0, 0.4), tree)}
    assert names == {'cdpc_platform': 'cdpc_base', 'cdpc_payload': 'cdpc_platform',
                     'measured/cdpc_platform': 'cdpc_base',
                     'measured/cdpc_payload': 'measured/cdpc_platform',
                     'sim/cdpc_platform': 'cdpc_base', 'sim/cdpc_payload': 'sim/cdpc_platform'}
    # every static child has one parent, and every parent is world or a frame of the tree
    static = frames.static_frames(crane, stamp).transforms
    children = [t.child_frame_id for t in static]
    assert len(children) == len(set(children)) == 9
    assert {t.header.frame_id for t in static} <= {'world', 'cdpc_base', 'cdpc_platform'}
