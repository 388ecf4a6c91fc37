# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc_live: the scene it builds, and what a Foxglove client receives from it, headless.

The scene's points are checked against eq. 2 evaluated here; the server is read by a WebSocket
client of the test's own (helpers.foxglove_client) that decodes every message with the schema
the server advertised, while this process publishes a crane's topics.
"""

import json
import math
import os
import socket
import subprocess
import sys

from builtin_interfaces.msg import Time
from cdpc_interfaces.msg import MotionStatus
from geometry_msgs.msg import PointStamped
from helpers.foxglove_client import FoxgloveClient
from helpers.ros_fixtures import running_nodes
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from cdpc_ros.client.calls import spin_until
from cdpc_ros.client.live_scene import CraneView, SCHEMAS
from cdpc_ros.model import geometry as geo
from cdpc_ros.ros import frames
from cdpc_ros.ros.conversions import CABLE_NAMES, joint_state, planar_pose, xy_to_point
from cdpc_ros.ros.qos import CONTROL_QOS, LATCHED_QOS

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLOTS = {f'/cdpc/{name}' for name in SCHEMAS}
TOPICS = {'/cdpc/scene', '/tf'} | PLOTS


def _entities(view):
    return {e.id: e for e in view.scene()}


def test_the_scene_puts_cables_platform_and_payload_where_eq_2_does(crane):
    p, theta = np.array([0.2, 1.1]), 0.06
    payload = geo.end_effector(crane, p, theta, 0.8)
    view = CraneView(crane, pose=(p, theta), payload=payload)
    scene = _entities(view)
    c, s = math.cos(theta), math.sin(theta)
    anchors = [p + np.array([[c, -s], [s, c]]) @ b for b in crane.b]
    _, cables = scene['cables'].lines[0]
    for i in range(3):            # A_i to B_i, in the world's x-z plane (y = 0), z up
        np.testing.assert_allclose(cables[2 * i], [crane.a[i][0], 0.0, crane.a[i][1]])
        np.testing.assert_allclose(cables[2 * i + 1], [anchors[i][0], 0.0, anchors[i][1]])
    hoist = geo.hoist_point(crane, p, theta)
    _, rope = scene['hoist'].lines[0]
    np.testing.assert_allclose(rope, [[hoist[0], 0, hoist[1]], [payload[0], 0, payload[1]]])
    centre, size = scene['payload'].spheres[0]
    np.testing.assert_allclose(centre, [payload[0], 0.0, payload[1]])
    # the workspace outline lies inside the frame and below the exits, and shrinks (eq. 45)
    # with a heavier payload
    light, heavy = view.outline(0.0), view.outline(0.8 * crane.max_payload)
    assert len(light) > 10
    assert np.all(light[:, 1] <= np.max(crane.a[:, 1]) + 1e-9)
    assert np.mean(heavy[:, 1]) < np.mean(light[:, 1])


def test_the_sway_is_the_ropes_angle_from_the_vertical_under_the_plants_hoist(crane):
    p, theta = np.array([0.0, 1.2]), -0.03
    hoist = geo.hoist_point(crane, p, theta)
    view = CraneView(crane, plant_pose=(p, theta), plant_payload=hoist + [0.05, -0.5])
    angle, offset = view.sway()
    assert angle == pytest.approx(math.atan2(0.05, 0.5)) and offset == pytest.approx(0.05)
    view.plant_payload = hoist + [-0.05, -0.5]
    assert view.sway()[0] < 0
    assert CraneView(crane).sway() is None


def _payload_xs(messages):
    return [e.spheres[0].pose.position.x for _, u in messages.get('/cdpc/scene', [])
            for e in u.entities if e.id == 'payload']


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_a_foxglove_client_receives_the_crane_as_published(tmp_path, crane):
    port = _free_port()
    spec = ('cdpc_live', [], ['--port', str(port), '--rate', '20'])
    with running_nodes(tmp_path, spec) as (node, procs):
        pose = node.create_publisher(type(planar_pose(Time(), '', (0, 0), 0.0)),
                                     'cdpc/platform_pose', CONTROL_QOS)
        target = node.create_publisher(PointStamped, 'cdpc/payload_target', CONTROL_QOS)
        tensions = node.create_publisher(JointState, 'cdpc/cable_tensions_measured',
                                         CONTROL_QOS)
        status = node.create_publisher(MotionStatus, 'cdpc/motion_status', LATCHED_QOS)
        static = node.create_publisher(TFMessage, '/tf_static', frames.TF_STATIC_QOS)
        static.publish(frames.static_frames(crane, node.get_clock().now().to_msg()))
        status.publish(MotionStatus(state='moving', detail='traverse', progress=0.5, goal='g'))
        assert spin_until(node, lambda: node.count_subscribers('cdpc/platform_pose') >= 1,
                          30.0), procs[0].output()
        client = FoxgloveClient(f'ws://127.0.0.1:{port}')
        try:
            client.read_advertisements(TOPICS)
            assert client.info['name'] == 'cdpc_live'
            _layout_names_only_what_is_advertised(client)
            client.subscribe(TOPICS)
            sent = []
            for k in range(60):               # the payload moves 0.3 m to the right in 3 s
                stamp = node.get_clock().now().to_msg()
                p = np.array([-0.15 + 0.005 * k, 1.1])
                e = geo.end_effector(crane, p, 0.0, 0.6)
                pose.publish(planar_pose(stamp, 'cdpc_base', p, 0.0))
                msg = PointStamped()
                msg.header.stamp, msg.header.frame_id, msg.point = stamp, 'cdpc_base', \
                    xy_to_point(e)
                target.publish(msg)
                tensions.publish(joint_state(stamp, CABLE_NAMES, [0.0] * 3, None,
                                             [100.0 + k, 200.0, 300.0]))
                sent.append(e)
                spin_until(node, lambda: False, 0.02)
                client.collect(0.03)
            got = client.collect(10.0, until=lambda c: {'/cdpc/scene', '/tf', '/cdpc/tensions',
                                                        '/cdpc/motion_status'} <= set(c.messages)
                                 and _payload_xs(c.messages) and _payload_xs(c.messages)[-1]
                                 >= sent[-1][0] - 1e-9)
        finally:
            client.close()
    xs = []
    for _, update in got['/cdpc/scene']:
        for entity in update.entities:
            assert entity.frame_id == 'world'
            if entity.id == 'payload':
                pos = entity.spheres[0].pose.position
                assert pos.y == 0.0
                # a payload the test published (x, y) -> world (x, 0, y)
                assert min(np.hypot(pos.x - e[0], pos.z - e[1]) for e in sent) < 1e-9
                xs.append(pos.x)
    assert xs and max(xs) - min(xs) > 0.2, xs           # it moved, as published
    assert got['/cdpc/motion_status'][-1][1] == {'state': 'moving', 'detail': 'traverse',
                                                 'progress': 0.5}
    assert {t for _, m in got['/cdpc/tensions'] for t in m} == set(SCHEMAS['tensions'])
    assert max(m['cable_1'] for _, m in got['/cdpc/tensions']) > 150.0
    tf = {t.child_frame_id: t.parent_frame_id for _, m in got['/tf'] for t in m.transforms}
    assert tf['cdpc_base'] == 'world' and tf['cdpc_hoist'] == 'cdpc_platform'


def _layout_names_only_what_is_advertised(client):
    """Every topic of foxglove/cdpc_layout.json is a channel; every plotted field in its schema."""
    with open(os.path.join(ROOT, 'foxglove', 'cdpc_layout.json'), encoding='utf-8') as f:
        layout = json.load(f)
    by_topic = {c['topic']: c for c in client.channels.values()}
    named = set()
    for panel in layout['configById'].values():
        named |= set(panel.get('topics', {}))
        if 'topicPath' in panel:
            named.add(panel['topicPath'])
        for path in panel.get('paths', []):
            topic, field = path['value'].rsplit('.', 1)
            props = json.loads(by_topic[topic]['schema'])['properties']
            assert field in props, (topic, field)
            named.add(topic)
    assert named and named <= set(by_topic), named - set(by_topic)


def test_without_the_sdk_it_says_how_to_install_it(tmp_path):
    code = ('import sys; sys.modules["foxglove"] = None; '
            'from cdpc_ros.client import live; sys.exit(live.main(["--port", "0"]))')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2 and 'pip install foxglove-sdk' in res.stderr, res
    assert 'Traceback' not in res.stderr


def test_a_bad_option_stops_it_in_one_line(tmp_path):
    res = subprocess.run([sys.executable, '-m', 'cdpc_ros.client.live', '--rate', '0'],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and res.stderr.strip().count('\n') == 0 and '--rate' in res.stderr
    bad = tmp_path / 'crane.yaml'
    bad.write_text('kinematics:\n  ros__parameters:\n    cables:\n      t_max: -1.0\n')
    res = subprocess.run([sys.executable, '-m', 'cdpc_ros.client.live', '--config', str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and 'Traceback' not in res.stderr, res.stderr
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        res = subprocess.run([sys.executable, '-m', 'cdpc_ros.client.live', '--port', str(port)],
                             capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and f'cannot serve on 127.0.0.1:{port}' in res.stderr, res.stderr
    assert res.stderr.strip().count('\n') == 0
