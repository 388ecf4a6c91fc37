# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A bad parameter file after config/crane.yaml: every node that reads it stops in one line.

Each installed node is started as ``ros2 run`` starts it, with a second parameter file as a
careless user would write one: the node must exit non-zero, with one line that names the
parameter, and no traceback.
"""

import subprocess

import pytest

from cdpc_ros.client.launching import executable
from helpers.ros_fixtures import CONFIG

NODES = ('statics_node', 'kinematics_node', 'motor_bridge_node')

CASES = [
    # (parameter file body under ros__parameters, words the one line must hold)
    ('cables:\n      stiffness: "abc"', ['parameter cables.stiffness', "'abc'", 'DOUBLE_ARRAY']),
    ('geometry:\n      hoist_drum_radius: -0.01',
     ['parameter geometry.hoist_drum_radius', '-0.01', 'out of range']),
    ('geometry:\n      loop_drum_radius: 0.0', ['loop_drum_radius']),
    ('geometry:\n      exit_points: [1.0, 3.0, -0.975, 3.0, -1.025, 3.0]',
     ['geometry.exit_points', 'ordered in x']),
    ('payload:\n      max_mass: 1000.0', ['payload.max_mass', 'cannot be held']),
    ('winches:\n      drum_radius: [0.05, 0.05]', ['winches.drum_radius', '3 values']),
    ('geometry:\n      hoist_point: [0.03, 0.1]', ['geometry.hoist_point', 'below P']),
]


@pytest.mark.parametrize('node', NODES)
@pytest.mark.parametrize('body, words', CASES,
                         ids=['type', 'range', 'model', 'order', 'rating', 'drums', 'hoist'])
def test_a_bad_parameter_file_stops_the_node_in_one_line(tmp_path, node, body, words):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(f'/**:\n  ros__parameters:\n    {body}\n')
    done = subprocess.run([executable(node), '--ros-args', '--params-file', CONFIG,
                           '--params-file', str(bad)], capture_output=True, text=True,
                          timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out[-2000:]
    assert 'Traceback' not in out, out[-3000:]
    fatal = [line for line in out.splitlines() if 'cannot start' in line]
    assert len(fatal) == 1, out[-2000:]
    assert all(w in fatal[0] for w in words), fatal[0]


@pytest.mark.parametrize('old, new, words', [
    ('loop_drum_radius: 0.025', 'loop_drum_radius: 0.0', ['geometry.loop_drum_radius', '> 0']),
    ('stiffness: [20000.0, 20000.0, 20000.0]', 'stiffness: "abc"', ['cables.stiffness']),
    ('platform_inertia: 0.06', 'platform_inertia: "heavy"', ['platform_inertia', 'heavy']),
    ('max_mass: 10.0', 'max_mass: 1000.0', ['payload.max_mass', 'cannot be held']),
], ids=['model', 'type', 'plant', 'rating'])
def test_a_bad_crane_file_stops_the_simulated_crane_in_one_line(tmp_path, old, new, words):
    with open(CONFIG, encoding='utf-8') as f:
        text = f.read()
    assert old in text
    bad = tmp_path / 'crane.yaml'
    bad.write_text(text.replace(old, new))
    done = subprocess.run([executable('simulated_crane'), '--crane', str(bad), '--channel',
                           '239.74.163.9:47001'], capture_output=True, text=True, timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out[-2000:]
    assert 'Traceback' not in out and 'ready' not in out.split(), out[-3000:]
    fatal = [line for line in out.splitlines() if 'cannot start' in line]
    assert len(fatal) == 1 and all(w in fatal[0] for w in words), out[-2000:]


@pytest.mark.parametrize('body, words', [
    ('heartbeat_period: 0.0155', ['heartbeat_period 0.0155 s is not a whole number']),
    ('master:\n      consumer_time: 0.04', ['master.consumer_time', 'must exceed']),
], ids=['rounds', 'consumer'])
def test_a_bad_bus_time_stops_the_bridge_at_start(tmp_path, body, words):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(f'/**:\n  ros__parameters:\n    {body}\n')
    done = subprocess.run([executable('motor_bridge_node'), '--ros-args', '--params-file',
                           CONFIG, '--params-file', str(bad)], capture_output=True, text=True,
                          timeout=60)
    out = done.stdout + done.stderr
    assert done.returncode == 1 and 'Traceback' not in out, out[-3000:]
    fatal = [line for line in out.splitlines() if 'cannot start' in line]
    assert len(fatal) == 1 and all(w in fatal[0] for w in words), out[-2000:]


@pytest.mark.parametrize('name, value, words', [
    ('observer.rate', '0.0', ['observer.rate must be > 0 Hz']),
    ('observer.noise', '-1.0', ['parameter observer.noise', 'out of range']),
], ids=['rate', 'noise'])
def test_a_bad_instrument_parameter_stops_the_simulated_crane_in_one_line(name, value, words):
    done = subprocess.run([executable('simulated_crane'), '--ros', '--realtime-priority', '0',
                           '--channel', '239.74.163.9:47002', '--ros-args', '-p',
                           f'{name}:={value}'], capture_output=True, text=True, timeout=90)
    out = done.stdout + done.stderr
    assert done.returncode == 1, out[-2000:]
    assert 'Traceback' not in out, out[-3000:]
    fatal = [line for line in out.splitlines() if 'cannot start' in line]
    assert len(fatal) == 1 and all(w in fatal[0] for w in words), out[-2000:]
