# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane as a ROS 2 user meets it: ros2 launch, then the ros2 command line against it.

One ``ros2 launch cdpc_ros cdpc.launch.py simulate:=true`` (the simulated crane, its drives on a
udp_multicast bus, and the three nodes) for the module, in a domain of its own; every check is a
``ros2 ...`` command run by bash as typed in a terminal, and the last one is the terminal's Ctrl-C
while a pick-and-place moves.
"""

import os
import re
import time

import numpy as np
import pytest

from helpers.ros2cli import field, needs_ros2, Workspace
from cdpc_ros.paths import simulation_rate

pytestmark = needs_ros2

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: The control rate of the launch's simulate:=true (the kinematics node runs at it).
RATE = simulation_rate()

NODES = ('/cdpc_plant', '/kinematics', '/motor_bridge', '/statics')
#: The moving frames of the three trees (commanded, measured, the plant's truth): docs/frames.md.
TF_FRAMES = ('cdpc_platform', 'cdpc_payload', 'measured/cdpc_platform', 'measured/cdpc_payload',
             'sim/cdpc_platform', 'sim/cdpc_payload')
TF_STATIC_FRAMES = ('cdpc_base', 'cdpc_exit_1', 'cdpc_exit_2', 'cdpc_exit_3', 'cdpc_anchor_1',
                    'cdpc_anchor_2', 'cdpc_anchor_3', 'cdpc_center_of_mass', 'cdpc_hoist')
LAUNCH = 'ros2 launch cdpc_ros cdpc.launch.py simulate:=true'
#: Once both nodes' volatile estop listeners have matched, five times.
ESTOP = 'ros2 topic pub -w 2 -r 10 -t 5 /cdpc/estop std_msgs/msg/Bool "{{data: {}}}"'
#: The live view (Foxglove SDK): docs/viewing.md.
LIVE = 'ros2 run cdpc_ros cdpc_live'
PICK_AND_PLACE = ('"{pick: {x: -0.5, y: 0.6}, place: {x: 0.45, y: 0.9}, payload_mass: 5.0, '
                  'clearance: 0.0}"')


@pytest.fixture(scope='module')
def ws(tmp_path_factory):
    ws = Workspace(tmp_path_factory.mktemp('cli'))
    ws.launch = ws.start(LAUNCH, 'launch')
    try:
        ws.wait_for('ros2 lifecycle get /motor_bridge', r'active \[3\]', timeout=90, every=2)
        ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: idle', timeout=30)
        yield ws
    finally:
        ws.close()


def idle(ws, timeout=60):
    """Wait until the kinematics node holds still again (a motion has ended)."""
    return ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: (idle|aborted)',
                       timeout=timeout, every=1).group(1)


def test_the_launch_brings_up_the_nodes_and_activates_the_bridge(ws):
    listed = ws.wait_for('ros2 node list', '(?sm)' + ''.join(f'(?=.*^{n}$)' for n in NODES),
                         timeout=30)
    assert listed
    assert 'active [3]' in ws.run('ros2 lifecycle get /motor_bridge').stdout
    assert ws.launch.poll() is None


def test_interface_show_knows_every_cdpc_type(ws):
    listed = ws.run('ros2 interface package cdpc_interfaces', check=True).stdout.split()
    assert sorted(listed) == sorted([
        'cdpc_interfaces/action/MoveTo', 'cdpc_interfaces/action/PickAndPlace',
        'cdpc_interfaces/action/PlayTrajectory',
        'cdpc_interfaces/msg/BridgeState', 'cdpc_interfaces/msg/MotionStatus',
        'cdpc_interfaces/srv/ComputeInclination', 'cdpc_interfaces/srv/ComputeWorkspace',
        'cdpc_interfaces/srv/DistributeTensions', 'cdpc_interfaces/srv/MoveTo',
        'cdpc_interfaces/srv/PickAndPlace'])
    for name in listed:
        shown = ws.run(f'ros2 interface show {name}', check=True).stdout
        source = (ws.path / 'src' / 'cdpc_ros' / 'cdpc_interfaces' /
                  (name.split('/', 1)[1] + {'msg': '.msg', 'srv': '.srv',
                                            'action': '.action'}[name.split('/')[1]]))
        # every field of the file, with the nested types expanded (geometry_msgs/Point's x)
        for line in source.read_text().splitlines():
            line = line.split('#')[0].strip()
            if line and line != '---':
                assert line.split()[1] in shown, (name, line)
        if 'geometry_msgs/Point' in source.read_text():
            assert '\tfloat64 x' in shown, shown


SERVICES = [
    # (service, type, good request, bad request, what the good answer holds)
    ('/cdpc/distribute_tensions', 'cdpc_interfaces/srv/DistributeTensions',
     '{x: 0.0, y: 1.5, payload_mass: 5.0}', '{x: 0.0, y: 1.5, payload_mass: -1.0}',
     'feasible=True'),
    ('/cdpc/compute_inclination', 'cdpc_interfaces/srv/ComputeInclination',
     '{x: 0.3, y: 1.0, payload_mass: 5.0, method: exact}',
     '{x: 0.3, y: 1.0, payload_mass: 5.0, method: bogus}', 'theta_parasitic='),
    ('/cdpc/compute_workspace', 'cdpc_interfaces/srv/ComputeWorkspace',
     '{total_mass: 5.0, max_payload_height: 0.0, resolution: 0.1}',
     '{total_mass: 5.0, max_payload_height: 0.0, resolution: -1.0}', 'required_building_height='),
]


@pytest.mark.parametrize('service, kind, good, bad, holds', SERVICES,
                         ids=[s[0].rsplit('/', 1)[1] for s in SERVICES])
def test_statics_services_answer_good_and_bad_requests(ws, service, kind, good, bad, holds):
    answer = ws.run(f'ros2 service call {service} {kind} "{good}"', check=True).stdout
    assert field(answer, 'success') == 'True' and holds in answer, answer
    refused = ws.run(f'ros2 service call {service} {kind} "{bad}"', check=True).stdout
    assert field(refused, 'success') == 'False' and field(refused, 'message'), refused
    # the node lives on and still answers
    assert field(ws.run(f'ros2 service call {service} {kind} "{good}"').stdout,
                 'success') == 'True'


def test_motion_services_accept_a_plan_and_refuse_a_target_outside(ws):
    srv = 'ros2 service call /cdpc/move_to cdpc_interfaces/srv/MoveTo'
    refused = ws.run(f'{srv} "{{target: {{x: 5.0, y: 1.0}}, payload_mass: 0.0, '
                     'platform_height: .nan}"', check=True).stdout
    assert field(refused, 'accepted') == 'False' and field(refused, 'message'), refused
    refused = ws.run('ros2 service call /cdpc/pick_and_place cdpc_interfaces/srv/PickAndPlace '
                     '"{pick: {x: -0.5, y: 0.6}, place: {x: 0.45, y: 0.9}, payload_mass: 500.0, '
                     'clearance: 0.0}"', check=True).stdout
    assert field(refused, 'accepted') == 'False' and field(refused, 'message'), refused
    # a pick-and-place (about 18 s): the next CLI call, which takes seconds to start on a
    # loaded machine, surely comes while it runs
    accepted = ws.run('ros2 service call /cdpc/pick_and_place cdpc_interfaces/srv/PickAndPlace '
                      '"{pick: {x: -0.5, y: 0.6}, place: {x: 0.45, y: 0.9}, payload_mass: 0.0, '
                      'clearance: 0.0}"', check=True).stdout
    assert field(accepted, 'accepted') == 'True', accepted
    assert float(field(accepted, 'duration')) > 10.0
    busy = ws.run(f'{srv} "{{target: {{x: 0.0, y: 1.3}}, payload_mass: 0.0, '
                  'platform_height: .nan}"', check=True).stdout
    assert field(busy, 'accepted') == 'False' and 'busy' in field(busy, 'message'), busy
    assert idle(ws) == 'idle'
    estimate = ws.run('ros2 topic echo --once /cdpc/payload_estimate', check=True).stdout
    x = float(re.search(r'x: (\S+)', estimate).group(1))
    assert abs(x - 0.45) < 2e-3, estimate


def test_bridge_services_answer_good_and_bad_requests(ws):
    trigger = 'ros2 service call /motor_bridge/{} std_srvs/srv/Trigger'
    for name in ('halt', 'enable'):
        answer = ws.run(trigger.format(name), check=True).stdout
        assert field(answer, 'success') == 'True', answer
    # recover while the emergency stop is held is refused; released, it re-enables
    ws.run(ESTOP.format('true'), check=True)
    ws.wait_for('ros2 topic echo --once /cdpc/bridge_state', r'state: 5')
    refused = ws.run(trigger.format('recover'), check=True).stdout
    assert field(refused, 'success') == 'False' and 'emergency stop' in refused, refused
    refused = ws.run(trigger.format('enable'), check=True).stdout
    assert field(refused, 'success') == 'False', refused
    ws.run(ESTOP.format('false'), check=True)
    ws.wait_for(trigger.format('recover'), r'success=True', timeout=20, every=1)
    ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: idle', timeout=30)


def test_action_send_goal_gives_feedback_and_a_result(ws):
    goal = ws.run('ros2 action send_goal --feedback /cdpc/move_to cdpc_interfaces/action/MoveTo '
                  '"{target: {x: -0.1, y: 1.2}, payload_mass: 0.0, platform_height: .nan}"',
                  timeout=90, check=True).stdout
    assert 'Goal accepted' in goal and 'Feedback:' in goal, goal
    feedback = re.findall(r'progress: (\S+)', goal)
    assert len(feedback) >= 3 and float(feedback[-1]) > float(feedback[0])
    assert 'Goal finished with status: SUCCEEDED' in goal, goal
    assert re.search(r'success: [Tt]rue', goal), goal
    assert float(re.search(r'error: (\S+)', goal).group(1)) < 2e-3
    rejected = ws.run('ros2 action send_goal /cdpc/move_to cdpc_interfaces/action/MoveTo '
                      '"{target: {x: 5.0, y: 1.2}, payload_mass: 0.0, platform_height: .nan}"',
                      timeout=60).stdout
    assert 'Goal was rejected' in rejected, rejected
    assert 'rejected' in ws.output(ws.launch)


def test_param_set_takes_a_good_value_and_refuses_a_bad_one(ws):
    assert 'Set parameter successful' in ws.run('ros2 param set /kinematics compensation icr',
                                                check=True).stdout
    assert 'icr' in ws.run('ros2 param get /kinematics compensation', check=True).stdout
    refused = ws.run('ros2 param set /kinematics compensation bogus')
    refused = refused.stdout + refused.stderr
    assert 'Setting parameter failed' in refused, refused
    assert 'icr' in ws.run('ros2 param get /kinematics compensation', check=True).stdout
    read_only = ws.run('ros2 param set /motor_bridge realtime_priority 10')
    read_only = read_only.stdout + read_only.stderr
    assert 'Setting parameter failed' in read_only, read_only
    ws.run('ros2 param set /kinematics compensation exact', check=True)
    assert 'exact' in ws.run('ros2 param get /kinematics compensation', check=True).stdout


def test_topic_hz_of_the_planned_motor_commands_is_the_control_rate(ws):
    # until it has printed four windows (a ros2 command starts slowly beside the crane)
    _, out = ws.stream('ros2 topic hz /cdpc/motor_commands_planned --window 400',
                       r'(?:average rate: \S+[\s\S]*?){4}', timeout=90, name='hz')
    rates = [float(r) for r in re.findall(r'average rate: (\S+)', out)]
    assert rates, out
    # ros2 topic hz times arrivals in a normal-priority Python process: on the loaded 2-core
    # machine it reads 7 to 55 % low (it is starved, not the node): none above the rate; the
    # rate itself from the stamps, through ros2 topic echo
    assert max(rates) < 1.05 * RATE, rates
    echo = ws.start('ros2 topic echo /cdpc/motor_commands_planned --field header.stamp', 'stamps')
    stamp = re.compile(r'sec: (\d+)\s+nanosec: (\d+)')
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline and len(stamp.findall(ws.output(echo))) < 201:
        time.sleep(0.5)
    ws.stop(echo)
    stamps = [int(a) + 1e-9 * int(b) for a, b in stamp.findall(ws.output(echo))]
    steps = np.diff(stamps)
    assert len(steps) >= 199 and np.all(steps > 0), steps
    assert abs(np.median(steps) - 1.0 / RATE) < 0.05 / RATE, np.median(steps)


def test_lifecycle_every_valid_transition_and_invalid_ones_refused(ws):
    def state():
        return ws.run('ros2 lifecycle get /motor_bridge', check=True).stdout.split()[0]

    def change(transition_id):
        out = ws.run('ros2 service call /motor_bridge/change_state lifecycle_msgs/srv/ChangeState '
                     f'"{{transition: {{id: {transition_id}}}}}"', check=True).stdout
        return field(out, 'success')

    assert state() == 'active'
    # invalid in 'active': configure (1), cleanup (2), activate (3), unknown (99)
    for tid in (1, 2, 3, 99):
        assert change(tid) == 'False'
        assert state() == 'active'
    # the CLI's set refuses what the state does not offer, before sending
    refused = ws.run('ros2 lifecycle set /motor_bridge configure')
    assert 'Unknown transition' in refused.stdout + refused.stderr
    for transition, after in (('deactivate', 'inactive'), ('activate', 'active'),
                              ('deactivate', 'inactive'), ('cleanup', 'unconfigured'),
                              ('configure', 'inactive'), ('activate', 'active')):
        out = ws.run(f'ros2 lifecycle set /motor_bridge {transition}', timeout=60).stdout
        assert 'Transitioning successful' in out, (transition, out)
        assert state() == after
        if after == 'inactive':
            assert change(4) == 'False'          # deactivate (4) while inactive
            assert state() == 'inactive'         # (the launch activates only at its start)
        if after == 'unconfigured':
            assert change(3) == 'False'          # activate (3) while unconfigured
    listed = ws.run('ros2 lifecycle list /motor_bridge', check=True).stdout
    assert 'deactivate' in listed and 'shutdown' in listed
    assert ws.launch.poll() is None
    ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: idle', timeout=30)


#: The README's commands run against the launch: (what the output shows, a stream to stop).
README_COMMANDS = {
    LAUNCH: ('(the module\'s launch)', False),
    'ros2 lifecycle get /motor_bridge': (r'active \[3\]', False),
    'ros2 action send_goal --feedback /cdpc/pick_and_place cdpc_interfaces/action/PickAndPlace '
    + PICK_AND_PLACE: (r'(?s)Feedback:.*Goal finished with status: SUCCEEDED', False),
    'ros2 service call /cdpc/compute_inclination cdpc_interfaces/srv/ComputeInclination '
    '"{x: 0.3, y: 1.0, payload_mass: 5.0, method: exact}"': (r'success=True', False),
    'ros2 topic echo /cdpc/payload_measured': (r'point:\s+x: ', True),
    'ros2 topic echo /tf': (''.join(f'(?=[\\s\\S]*child_frame_id: {f}\\n)' for f in TF_FRAMES),
                            True),
    LIVE: (r'cdpc_live: serving ws://127\.0\.0\.1:8765', True),
    'ros2 topic echo /tf_static': (''.join(f'(?=[\\s\\S]*child_frame_id: {f}\\n)'
                                           for f in TF_STATIC_FRAMES), True),
    'ros2 topic hz /cdpc/motor_commands_planned': (r'average rate: (%s)\.' % '|'.join(
        str(n) for n in range(int(0.9 * RATE), int(1.1 * RATE) + 1)), True),
    'ros2 param set /kinematics compensation icr': ('Set parameter successful', False),
    ESTOP.format('true'): ('', False),
    ESTOP.format('false'): ('', False),
    'ros2 service call /motor_bridge/recover std_srvs/srv/Trigger': (r'success=True', False),
}


def test_the_readme_commands_run_as_printed(ws):
    for command, (shows, stream) in README_COMMANDS.items():
        if command == LAUNCH:
            continue
        if stream:
            _, out = ws.stream(command, shows, timeout=60, name='readme_stream')
        else:
            done = ws.run(command, timeout=120)
            out = done.stdout + done.stderr
            assert done.returncode == 0, (command, out)
        assert re.search(shows, out), (command, out)
        if 'data: true' in command:
            ws.wait_for('ros2 topic echo --once /cdpc/bridge_state', r'state: 5')
        if 'data: false' in command:
            time.sleep(1.0)
    ws.run('ros2 param set /kinematics compensation exact', check=True)
    ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: idle', timeout=30)


def _rviz_names():
    """The frames and topics rviz/cdpc.rviz names: (frames, {topic: its durability})."""
    import yaml

    with open(os.path.join(ROOT, 'rviz', 'cdpc.rviz'), encoding='utf-8') as f:
        config = yaml.safe_load(f)
    manager = config['Visualization Manager']
    frames = {manager['Global Options']['Fixed Frame']}
    topics = {}
    for display in manager['Displays']:
        if isinstance(display.get('Topic'), dict):
            topics[display['Topic']['Value']] = display['Topic'].get('Durability Policy', '')
        for name in display.get('Frames', {}):
            if name != 'All Enabled':
                frames.add(name)
    return frames, topics


def test_every_frame_and_topic_of_the_rviz_config_is_published_under_the_launch(ws):
    frames, topics = _rviz_names()
    assert {'world', 'cdpc_payload', 'sim/cdpc_payload'} <= frames and '/cdpc/markers' in topics
    seen = set()
    for topic in ('/tf_static', '/tf'):
        _, out = ws.stream(f'ros2 topic echo {topic}',
                           ''.join(f'(?=[\\s\\S]*child_frame_id: {f}\\n)'
                                   for f in (TF_STATIC_FRAMES if topic == '/tf_static'
                                             else TF_FRAMES)),
                           timeout=60, name='tf')
        seen |= set(re.findall(r'(?:frame_id|child_frame_id): (\S+)', out))
    assert frames <= seen, frames - seen
    for topic, durability in topics.items():
        info = ws.run(f'ros2 topic info -v {topic}', timeout=60).stdout
        assert re.search(r'Publisher count: [1-9]', info), info
        if durability == 'Transient Local':      # RViz asks it: a volatile publisher is unseen
            assert 'TRANSIENT_LOCAL' in info, info


def test_the_live_view_shows_the_payload_moving_during_a_pick_and_place(ws):
    """A Foxglove client of cdpc_live, decoding with the advertised schemas, during a motion."""
    from helpers.foxglove_client import FoxgloveClient

    idle(ws)
    live = ws.start(f'{LIVE} --port 8766', 'live')
    client = FoxgloveClient('ws://127.0.0.1:8766', timeout=60)
    topics = {'/cdpc/scene', '/cdpc/sway', '/cdpc/motion_status', '/tf'}
    try:
        client.read_advertisements(topics)
        client.subscribe(topics)
        goal = ws.start('ros2 action send_goal /cdpc/pick_and_place '
                        'cdpc_interfaces/action/PickAndPlace ' + PICK_AND_PLACE, 'live_goal')

        def payload_x(c, entity):
            return [e.spheres[0].pose.position.x for _, u in c.messages.get('/cdpc/scene', [])
                    for e in u.entities if e.id == entity]

        got = client.collect(120.0, until=lambda c: np.ptp(payload_x(c, 'payload') or [0]) > 0.8
                             and np.ptp(payload_x(c, 'plant_payload') or [0]) > 0.8)
        ws.stop(goal)
    finally:
        client.close()
        ws.stop(live)
    # pick at x = -0.5, place at 0.45: the commanded payload and the plant's crossed the frame
    assert np.ptp(payload_x(client, 'payload')) > 0.8, payload_x(client, 'payload')[-5:]
    assert np.ptp(payload_x(client, 'plant_payload')) > 0.8
    states = {m['state'] for _, m in got['/cdpc/motion_status']}
    assert 'moving' in states, states
    assert any(abs(m['angle_deg']) > 0.0 for _, m in got['/cdpc/sway'])
    frames = {t.child_frame_id for _, m in got['/tf'] for t in m.transforms}
    assert {'cdpc_base', 'cdpc_payload', 'measured/cdpc_payload', 'sim/cdpc_payload'} <= frames
    idle(ws, timeout=90)


def test_ctrl_c_while_a_pick_and_place_moves_ends_every_process_cleanly(ws):
    goal = ws.start('ros2 action send_goal --feedback /cdpc/pick_and_place '
                    f'cdpc_interfaces/action/PickAndPlace {PICK_AND_PLACE}', 'goal')
    ws.wait_for('ros2 topic echo --once /cdpc/motion_status', r'state: moving', timeout=30)
    time.sleep(3.0)
    t0 = time.monotonic()
    ws.interrupt(ws.launch)                      # the terminal's Ctrl-C: the whole group
    code = ws.launch.wait(15)
    took = time.monotonic() - t0
    ws.stop(goal)
    log = ws.output(ws.launch)
    assert code == 0, log[-3000:]
    assert took < 5.0, took
    for name in ('simulated_crane', 'statics_node', 'kinematics_node', 'motor_bridge_node'):
        assert re.search(rf'\[INFO\] \[{name}-\d+\]: process has finished cleanly', log), \
            (name, log[-3000:])
    assert 'Traceback' not in log and 'nanobind: leaked' not in log, log[-3000:]
    assert 'goodbye: drives quick-stopped, disabled and pre-operational' in log, log[-3000:]
