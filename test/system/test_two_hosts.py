# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane across two hosts: the launch's ``nodes:=crane`` on the host of the CAN bus, its
``nodes:=operator`` on another, joined by a veth pair (network namespaces, test/helpers/two_hosts).

Skipped with the reason where the namespaces cannot be made (not root), except with CI=true.
"""

import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from helpers.ros2cli import fresh_domain, IN_CI, needs_ros2, ROOT
from helpers.two_hosts import HostsUnavailable, TwoHosts

pytestmark = needs_ros2

LAUNCH = 'ros2 launch cdpc_ros cdpc.launch.py simulate:=true'


def _announcement_period(profile=os.path.join(ROOT, 'config', 'fastdds.xml')):
    """The period of participant announcements the crane's profile sets (leaseAnnouncement, s)."""
    ns = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    sec = ET.parse(profile).find('.//dds:leaseAnnouncement/dds:sec', ns)
    return float(sec.text)


#: Fast DDS's period of participant announcements (s): a late participant whose first
#: announcements go unanswered discovers the others at their next periodic one.
ANNOUNCEMENT = _announcement_period()


@pytest.fixture
def hosts():
    try:
        with TwoHosts() as h:
            yield h
    except HostsUnavailable as err:
        if IN_CI:
            raise
        pytest.skip(str(err))


def _on(hosts, ns, command, log, env):
    """Start a command line on one host (its network namespace), its own process group."""
    out = open(log, 'w')
    proc = subprocess.Popen(['ip', 'netns', 'exec', ns, 'bash', '-c', f'exec {command}'],
                            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)
    proc.log = log
    return proc


def _stop(proc):
    import signal

    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode


def test_an_operator_started_late_sees_the_crane_within_two_seconds(hosts, tmp_path):
    """The crane host up alone for 10 s (bridge configured and active, drives enabled), then the
    operator host's nodes and a watcher: discovery across the link, the latched bridge state and
    the drives' winch states within a participant announcement period of the watcher's start;
    the kinematics node's estimate of the payload (from those winch states) once it is up."""
    env = dict(hosts.env(), ROS_DOMAIN_ID=str(fresh_domain()), PYTHONUNBUFFERED='1',
               PYTHONPATH=os.pathsep.join([os.path.join(ROOT, 'test'), ROOT,
                                           os.environ.get('PYTHONPATH', '')]))
    channel = f'239.74.163.5:{44000 + os.getpid() % 500}'
    crane = _on(hosts, hosts.crane, f'{LAUNCH} nodes:=crane sim_channel:={channel}',
                tmp_path / 'crane.log', env)
    operator = None
    try:
        time.sleep(10.0)
        assert crane.poll() is None, crane.log.read_text()[-3000:]
        operator = _on(hosts, hosts.operator, f'{LAUNCH} nodes:=operator',
                       tmp_path / 'operator.log', env)
        watch = subprocess.run(['ip', 'netns', 'exec', hosts.operator, sys.executable, '-m',
                                'helpers.operator_watch', '30'], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=90)
        seen = json.loads(watch.stdout.strip().splitlines()[-1])
    finally:
        codes = {'operator': _stop(operator) if operator else None, 'crane': _stop(crane)}
    logs = {p: p.log.read_text()[-3000:] for p in [crane] + ([operator] if operator else [])}
    print('seen from the operator host', seen)
    assert seen.get('state') == 'READY', (seen, logs)
    # discovery: at once when the crane's participants answer the watcher's first
    # announcements, else at their next periodic one (config/fastdds.xml: every second)
    bound = ANNOUNCEMENT + 1.0
    assert seen['bridge_state'] < bound and seen['winch_states'] < bound, seen
    assert 'payload_estimate' in seen, (seen, logs)
    # nodes:=crane ran no kinematics node, nodes:=operator no bridge and no simulated crane
    crane_log, operator_log = (p.log.read_text() for p in (crane, operator))
    assert 'motor_bridge_node' in crane_log and 'kinematics_node' not in crane_log
    assert 'kinematics_node' in operator_log and 'motor_bridge_node' not in operator_log \
        and 'simulated_crane' not in operator_log
    assert codes == {'operator': 0, 'crane': 0}, (codes, logs)
