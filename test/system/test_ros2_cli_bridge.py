# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge alone, brought up by hand as docs/hardware.md and the drives YAML files print.

The simulated crane (``ros2 run cdpc_ros simulated_crane --ros``) stands in for the drives on the
bus; every command is the documented one, run by bash as printed, with the winch angles of its
placeholders read from ``ros2 topic echo``.
"""

import time

import pytest

from helpers.ros2cli import field, needs_ros2, Workspace

pytestmark = needs_ros2

SHARE = '$(ros2 pkg prefix --share cdpc_ros)/config'
SIM_CRANE = 'ros2 run cdpc_ros simulated_crane --ros'
SIM_BRIDGE = (f'ros2 run cdpc_ros motor_bridge_node --ros-args --params-file {SHARE}/crane.yaml '
              f'--params-file {SHARE}/drives_sim.yaml')
VIRTUAL_BRIDGE = (f'ros2 run cdpc_ros motor_bridge_node --ros-args --params-file '
                  f'{SHARE}/crane.yaml --params-file {SHARE}/drives.yaml '
                  '-p can.interface:=virtual -p simulate_drives:=true')
STEP = ('ros2 topic pub -r 200 /cdpc/motor_commands sensor_msgs/msg/JointState "{name: '
        '[winch_1, winch_2, winch_3], position: [Q1 + 0.05, Q2, Q3]}"')
ESTOP = 'ros2 topic pub -r 10 -t 5 /cdpc/estop std_msgs/msg/Bool "{{data: {}}}"'
SET = 'ros2 lifecycle set /motor_bridge {}'
TRIGGER = 'ros2 service call /motor_bridge/{} std_srvs/srv/Trigger'

#: The commands of docs/hardware.md and the YAML comments that these tests run as printed.
BRIDGE_COMMANDS = (SIM_CRANE, SIM_BRIDGE, VIRTUAL_BRIDGE, STEP, ESTOP.format('true'),
                   SET.format('configure'), SET.format('activate'), TRIGGER.format('halt'),
                   TRIGGER.format('recover'), 'ros2 topic echo /diagnostics',
                   'ros2 topic echo /cdpc/winch_states')


@pytest.fixture
def ws(tmp_path):
    ws = Workspace(tmp_path)
    try:
        yield ws
    finally:
        ws.close()


def _angles(ws):
    echoed, _ = ws.stream('ros2 topic echo /cdpc/winch_states',
                          r'position:\n- (\S+)\n- (\S+)\n- (\S+)')
    return [float(v) for v in echoed.groups()]


def test_the_wiring_check_of_docs_hardware_on_the_simulated_drives(ws):
    crane = ws.start(SIM_CRANE, 'simulated_crane')
    bridge = ws.start(SIM_BRIDGE, 'motor_bridge')
    ws.wait_for('ros2 lifecycle get /motor_bridge', r'unconfigured \[1\]', timeout=60, every=2)
    assert 'Transitioning successful' in ws.run(SET.format('configure'), timeout=60).stdout
    ws.stream('ros2 topic echo /diagnostics', r'(?i)winch_1|drive 1|node 1')
    assert 'Transitioning successful' in ws.run(SET.format('activate'), timeout=60).stdout
    q = _angles(ws)
    # the step of step 5, its placeholders filled with the measured angles
    command = STEP.replace('Q1 + 0.05', repr(q[0] + 0.05)).replace('Q2', repr(q[1])) \
        .replace('Q3', repr(q[2]))
    step = ws.start(command, 'step')
    time.sleep(3.0)
    moved = _angles(ws)
    ws.stop(step)
    assert moved[0] == pytest.approx(q[0] + 0.05, abs=2e-3), (q, moved)
    assert moved[1:] == pytest.approx(q[1:], abs=2e-3), (q, moved)
    # step 6: halt holds; the estop quick-stops; released, recover re-enables
    assert field(ws.run(TRIGGER.format('halt'), check=True).stdout, 'success') == 'True'
    ws.run(ESTOP.format('true'), check=True)
    ws.wait_for('ros2 topic echo --once /cdpc/bridge_state', r'state: 5')
    refused = ws.run(TRIGGER.format('recover'), check=True).stdout
    assert field(refused, 'success') == 'False', refused
    ws.run(ESTOP.format('false'), check=True)
    ws.wait_for(TRIGGER.format('recover'), r'success=True', timeout=20)
    assert ws.stop(bridge) == 0, ws.output(bridge)[-3000:]
    assert 'goodbye: drives quick-stopped, disabled and pre-operational' in ws.output(bridge)
    assert ws.stop(crane) == 0, ws.output(crane)[-3000:]


def test_drives_yaml_overrides_on_the_command_line_win(ws):
    bridge = ws.start(VIRTUAL_BRIDGE, 'motor_bridge')
    ws.wait_for('ros2 lifecycle get /motor_bridge', r'unconfigured \[1\]', timeout=60, every=2)
    assert 'virtual' in ws.run('ros2 param get /motor_bridge can.interface', check=True).stdout
    assert 'True' in ws.run('ros2 param get /motor_bridge simulate_drives', check=True).stdout
    assert 'Transitioning successful' in ws.run(SET.format('configure'), timeout=60).stdout
    assert 'Transitioning successful' in ws.run(SET.format('activate'), timeout=60).stdout
    assert 'state: 2' in ws.run('ros2 topic echo --once /cdpc/bridge_state', check=True).stdout
    assert ws.stop(bridge) == 0, ws.output(bridge)[-3000:]


@pytest.mark.parametrize('signals', [('SIGTERM',), ('SIGINT', 'SIGINT')],
                         ids=['sigterm', 'sigint-twice'])
def test_sigterm_and_a_double_ctrl_c_end_the_active_bridge_cleanly(ws, signals):
    """As ros2 launch escalates (SIGTERM) and a terminal sends a second Ctrl-C: exit 0 within
    5 s, the drives quick-stopped, disabled and pre-operational first."""
    import signal

    crane = ws.start(SIM_CRANE, 'simulated_crane')
    bridge = ws.start(SIM_BRIDGE, 'motor_bridge')
    ws.wait_for('ros2 lifecycle get /motor_bridge', r'unconfigured \[1\]', timeout=60, every=2)
    assert 'Transitioning successful' in ws.run(SET.format('configure'), timeout=60).stdout
    assert 'Transitioning successful' in ws.run(SET.format('activate'), timeout=60).stdout
    import os
    import subprocess

    # ros2 run's child, the node itself: what ros2 launch signals (SIGINT, then SIGTERM)
    node = int(subprocess.check_output(['pgrep', '-P', str(bridge.pid)]).split()[0])
    t0 = time.monotonic()
    for name in signals:
        os.kill(node, getattr(signal, name))
        time.sleep(0.05)
    code = bridge.wait(15)
    took = time.monotonic() - t0
    out = ws.output(bridge)
    assert code == 0 and took < 5.0, (code, took, out[-3000:])
    assert 'goodbye: drives quick-stopped, disabled and pre-operational' in out, out[-3000:]
    assert 'Traceback' not in out and 'nanobind: leaked' not in out, out[-3000:]
    assert ws.stop(crane) == 0
