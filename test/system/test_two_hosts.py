# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane across two hosts: the launch's ``nodes:=crane`` on the host of the CAN bus, its
``nodes:=operator`` on another, joined through a switch (network namespaces,
test/helpers/two_hosts).

Skipped with the reason where the namespaces cannot be made (not root), except with CI=true.
"""

import bisect
import json
import os
import select
import signal
import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from helpers.ros2cli import fresh_domain, IN_CI, needs_ros2, ROOT
from helpers.sync_grid import grid_accelerations, planner_loss_window, PLANNER_TIMEOUT
from helpers.two_hosts import clock_ahead, HostsUnavailable, PROFILE, TwoHosts
import numpy as np

from cdpc_ros.canopen_master.config import read_drives_yaml
from cdpc_ros.client.sniffer import held_back, read_frames, targets_per_sync
from cdpc_ros.paths import simulation_rate

pytestmark = needs_ros2

LAUNCH = 'ros2 launch cdpc_ros cdpc.launch.py simulate:=true'


def _announcement_period(profile=PROFILE):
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


def _env(hosts):
    """A process's environment on either host: a ROS domain of the test's own, the helpers."""
    return dict(hosts.env(), ROS_DOMAIN_ID=str(fresh_domain()), PYTHONUNBUFFERED='1',
                PYTHONPATH=os.pathsep.join([os.path.join(ROOT, 'test'), ROOT,
                                            os.environ.get('PYTHONPATH', '')]))


def _crane_host(hosts, env, tmp_path, channel, cobs):
    """The crane host: a sniffer on its bus (``tmp_path/bus.txt``, COB-IDs ``cobs``), then
    ``nodes:=crane``; {'sniffer': ..., 'crane': ...}."""
    return {'sniffer': _on(hosts, hosts.crane, f'{sys.executable} -m cdpc_ros.client.sniffer '
                           f'--channel {channel} --out {tmp_path / "bus.txt"} --cobs {cobs}',
                           tmp_path / 'sniffer.log', env),
            'crane': _on(hosts, hosts.crane, f'{LAUNCH} nodes:=crane sim_channel:={channel}',
                         tmp_path / 'crane.log', env)}


def _on(hosts, ns, command, log, env):
    """Start a command line on one host (its network namespace), its own process group."""
    out = open(log, 'w')
    proc = subprocess.Popen(['ip', 'netns', 'exec', ns, 'bash', '-c', f'exec {command}'],
                            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)
    proc.log = log
    return proc


def _stop(proc):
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
    env = _env(hosts)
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


def _event(proc, name, timeout):
    """The next JSON line of helpers.operator_pick, which must be event ``name``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            line = proc.stdout.readline()
            if not line:
                break
            if line.startswith('{'):
                event = json.loads(line)
                assert event['event'] == name, event
                return event
    raise AssertionError(f'no {name!r} from the operator client within {timeout} s')


def _bus_targets(path):
    """The drives' targets (rad) at each SYNC the crane host's bus carried, and its times."""
    configs = read_drives_yaml(os.path.join(ROOT, 'config', 'drives_sim.yaml'))
    rows = targets_per_sync(read_frames(path), [c.node_id for c in configs])
    t = np.array([ts for ts, _ in rows])
    q = np.array([[c.to_rad(counts[c.node_id]) for c in configs] for _, counts in rows])
    return t, q


def _client(hosts, env, log, mode):
    return subprocess.Popen(['ip', 'netns', 'exec', hosts.operator, sys.executable, '-m',
                             'helpers.operator_pick', mode], cwd=ROOT, env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=open(log, 'a'), start_new_session=True)


def _next_goal(client, pose_timeout):
    """Tell the client to go on: (sending, accepted, second) of its next goal; it then ends."""
    client.stdin.write('go on\n')
    client.stdin.flush()
    sending = _event(client, 'sending', pose_timeout)['at']
    accepted = _event(client, 'accepted', 60.0)['at']
    second = _event(client, 'second', 120.0)
    client.wait(timeout=30)
    return sending, accepted, second


def _stop_all(client, procs):
    """Stop the client, then the hosts' processes: (their exit codes, the end of their logs)."""
    if client.poll() is None:
        os.killpg(client.pid, signal.SIGKILL)
    codes = {name: _stop(p) for name, p in reversed(list(procs.items()))}
    return codes, {name: p.log.read_text()[-3000:] for name, p in procs.items()}


@pytest.mark.parametrize('fault', ['link down 2 s', 'link down 30 s', 'operator killed'])
def test_a_fault_mid_traverse_stops_the_winches_on_the_crane_host(hosts, tmp_path, crane, fault):
    """While the traverse runs fast: the link cut for 2 s or for 30 s (past the DDS lease:
    each host forgets the other), or every process of the operator host killed (SIGKILL). The
    bridge, on its own host, stops the trajectory jerk-limited after planner_timeout (the
    planner's heartbeat no longer arrives), and nothing moves until the next goal. Over a cut,
    the goal ends aborted saying why, and once the link is back the next goal works, no process
    restarted; after the kill, the operator host started again does the next goal. Judged from
    the crane host's bus (a sniffer there: the drives' targets at every SYNC)."""
    env = _env(hosts)
    bus = tmp_path / 'bus.txt'
    procs = _crane_host(hosts, env, tmp_path, f'239.74.163.6:{44500 + os.getpid() % 500}',
                        '80 201 202 203')
    procs['operator'] = _on(hosts, hosts.operator, f'{LAUNCH} nodes:=operator',
                            tmp_path / 'operator.log', env)
    client = _client(hosts, env, tmp_path / 'client.log', 'pick')
    result = None
    try:
        planned = _event(client, 'planned', 150.0)
        start, tp, qp = planned['start'], np.array(planned['t']), np.array(planned['q'])
        speed_plan = np.max(np.abs(np.diff(qp, axis=0)), axis=1) / np.diff(tp)
        fastest = tp[np.argmax(np.where(tp[1:] > 3.0, speed_plan, 0.0))]
        while time.time() < start + fastest - 0.3:
            time.sleep(0.005)
        if fault.startswith('link'):
            hosts.link(False)
            down = time.time()
            time.sleep(float(fault.split()[2]))
            hosts.link(True)
            back = time.time()
            result = _event(client, 'result', 30.0)
        else:
            for proc in (client, procs['operator']):
                os.killpg(proc.pid, signal.SIGKILL)
            down = time.time()
            killed = procs['operator'].wait(timeout=10), client.wait(timeout=10)
            assert killed == (-signal.SIGKILL, -signal.SIGKILL), killed
            time.sleep(3.0)
            back = time.time()
            procs['operator'] = _on(hosts, hosts.operator, f'{LAUNCH} nodes:=operator',
                                    tmp_path / 'operator2.log', env)
            client = _client(hosts, env, tmp_path / 'client.log', 'move')
        sending, accepted, second = _next_goal(client, 120.0)
    finally:
        codes, logs = _stop_all(client, procs)
    print(f'{fault}: the goal through it {result}; the next {second}')
    if result is not None:
        assert result['status'] == 'aborted' and result['message'], (result, logs)
    assert second['status'] == 'succeeded', (second, logs)
    assert codes == {'operator': 0, 'crane': 0, 'sniffer': 0}, (codes, logs)

    t, q = _bus_targets(bus)
    period = np.median(np.diff(t))
    step = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    speed = step / np.maximum(np.round(np.diff(t) / period), 1) / period
    before = (t[1:] > down - 0.3) & (t[1:] <= down)
    assert np.max(speed[before]) > 1.0, np.max(speed[before])        # cut while moving fast
    moved = np.flatnonzero((step > 0) & (t[1:] < sending))
    rest = t[moved[-1] + 1]                 # the last SYNC that moved before the next goal
    a_max = crane.winch_max_acceleration
    v, (earliest, latest) = planner_loss_window(t, q, period, down, a_max)
    span = (t > down - 1.0) & (t < rest + 0.5)
    accel = grid_accelerations(t[span], q[span], period)
    print(f'{fault}: at rest {rest - down:.3f} s after it (planner_timeout {PLANNER_TIMEOUT} s, '
          f'at rest by {latest - down:.3f} s from {v:.1f} rad/s), accelerations within '
          f'{np.max(np.abs(accel)):.0f} rad/s^2, next goal sent {sending - rest:.1f} s after the '
          f'stop, accepted {accepted - sending:.2f} s after that')
    assert earliest < rest < latest, (rest - down, v)
    assert np.max(np.abs(accel)) <= 1.05 * a_max, np.max(np.abs(accel))
    # from the stop to the next goal, over the fault's end (the link back, and what was queued
    # for it delivered; the operator host started again): not a count
    held = q[(t >= rest) & (t < sending)]
    assert rest < back < sending and np.abs(held - held[0]).max() == 0.0, (rest, back, sending)


def test_an_operator_clock_two_seconds_ahead_moves_the_crane_when_asked_as_planned(
        hosts, tmp_path):
    """The operator host's processes on a wall clock 2 s ahead of the crane host's (libfaketime;
    the namespaces share the machine's clock). The bridge starts a trajectory by its own clock:
    the move goal is accepted, the winches leave their pose within a second of the acceptance
    (crane time), every SYNC carries the plan's sample at its time on the bridge's clock, and
    the goal succeeds, judged by the kinematics node on the winch states it measures."""
    ahead = 2.0
    env = _env(hosts)
    try:
        operator_env = clock_ahead(env, ahead)
    except HostsUnavailable as err:
        if IN_CI:
            raise
        pytest.skip(str(err))
    bus = tmp_path / 'bus.txt'
    procs = _crane_host(hosts, env, tmp_path, f'239.74.163.8:{45500 + os.getpid() % 500}',
                        '80 201 202 203')
    procs['operator'] = _on(hosts, hosts.operator, f'{LAUNCH} nodes:=operator',
                            tmp_path / 'operator.log', operator_env)
    client = _client(hosts, operator_env, tmp_path / 'client.log', 'move')
    try:
        sending, accepted, second = _next_goal(client, 150.0)
    finally:
        codes, logs = _stop_all(client, procs)
    sending, accepted = sending - ahead, accepted - ahead     # the crane's clock
    assert second['status'] == 'succeeded' and second['plan'], (second, logs)
    assert codes == {'operator': 0, 'crane': 0, 'sniffer': 0}, (codes, logs)
    plan = second['plan']
    (tmp_path / 'plan.json').write_text(json.dumps(plan))
    t, q = _bus_targets(bus)
    moving = np.flatnonzero(np.max(np.abs(np.diff(q, axis=0)), axis=1) > 0)
    first = t[moving[0] + 1]
    print(f'operator {ahead:+.0f} s: the winches moving {first - sending:.2f} s after the goal '
          f'was sent (crane clock), the goal accepted {accepted - first:.2f} s after that')
    # the kinematics node accepts the goal once the bridge started its trajectory
    assert sending < first <= accepted, (sending, first, accepted)
    assert abs(plan['start'] - first) < 0.1, (plan['start'], first)
    configs = read_drives_yaml(os.path.join(ROOT, 'config', 'drives_sim.yaml'))
    held, played, late = held_back(read_frames(bus), configs, np.array(plan['t']),
                                   np.array(plan['q']), np.array(plan['qd']), plan['start'],
                                   1.0 / simulation_rate())
    print(f'operator {ahead:+.0f} s: {played} SYNCs of the plan, {held} off its samples, '
          f'{late} late')
    # a clock misjudged would put every SYNC off its sample; a SYNC held back by a stall of this
    # busy machine is the bridge's own figure (test_storm)
    assert played > 0.9 * plan['t'][-1] * simulation_rate() and held <= 0.01 * played, \
        (held, played)


def test_an_emergency_stop_from_the_operator_host_reaches_the_drives_within_100_ms(
        hosts, tmp_path):
    """100 emergency stops published on the operator host (cdpc/estop, each released and the
    drives recovered before the next): from each publication to the quick-stop controlword of
    every drive on the crane host's bus (a sniffer there: the frames' kernel receive times, the
    same clock on both hosts), at most 100 ms in 99 of 100."""
    env = _env(hosts)
    bus = tmp_path / 'bus.txt'
    procs = _crane_host(hosts, env, tmp_path, f'239.74.163.7:{45000 + os.getpid() % 500}',
                        '201 202 203')
    try:
        watch = subprocess.run(['ip', 'netns', 'exec', hosts.operator, sys.executable, '-m',
                                'helpers.operator_estop', '100'], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=600)
    finally:
        codes = {name: _stop(p) for name, p in reversed(list(procs.items()))}
    logs = {name: p.log.read_text()[-3000:] for name, p in procs.items()}
    out = json.loads(watch.stdout.strip().splitlines()[-1])
    assert 'error' not in out and len(out['published']) == 100, (out, watch.stderr[-2000:], logs)
    assert codes == {'crane': 0, 'sniffer': 0}, (codes, logs)
    frames = read_frames(bus)
    times = [t for t, _, _ in frames]
    latencies = []
    for published in out['published']:
        first = {}
        for t, cob, data in frames[bisect.bisect_right(times, published):]:
            nid = cob - 0x200
            if t > published and nid not in first and \
                    struct.unpack_from('<H', data)[0] & 0x0006 == 0x0002:   # quick stop
                first[nid] = t
            if len(first) == 3:
                break
        assert len(first) == 3, (published, first)
        latencies.append(max(first.values()) - published)
    ms = np.sort(np.array(latencies)) * 1e3
    print('emergency stop, publication to the last drive\'s quick stop on the bus (ms): '
          f'median {np.median(ms):.1f}, 99th {ms[98]:.1f}, max {ms[-1]:.1f}')
    assert ms[98] <= 100.0, ms[-5:]
