# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Soak: random hostile traffic on every topic the crane's nodes subscribe, during pick-and-place.

``scripts/with_env.sh python -m bench.soak [--duration 600] [--seed 1] [--json soak.json]``;
the tests run it for 60 s (test/system/test_soak.py).

The simulated crane (three CiA 402 drives and the MuJoCo plant), the motor bridge and the
kinematics node run as their own processes, as in ``make demo``. This process sends random
pick-and-place goals and, in bursts at random times during them, random messages on the topics
the nodes subscribe: cdpc/motor_commands (the bridge), cdpc/winch_states and cdpc/bridge_state
(the kinematics node) and cdpc/estop (both). They come from a node that calls itself
``motor_bridge``, with reliable or best-effort and volatile or latched QoS: jumps, plausible
streams, chatter, NaN, infinities, 1e300, too few or too many or duplicate names, velocities of
garbage, stamps far in the future or at zero, random bridge states with long reasons, estop
releases and flapping. (cdpc/payload_mass, which the simulated crane subscribes, is the
simulator's hook for the payload it hangs on the hoist, not an input of the crane's nodes.)

The winches are measured where no ROS message can lie about them: the drives' position actual in
their TPDO1 frames, heard by a listener on the CAN bus. The plan is what a commander asked:
every winch trajectory the bridge started from the kinematics node, whole
(cdpc/planned_trajectory, stamped with its start), the commands the kinematics node publishes
every cycle (cdpc/motor_commands_planned: the held pose between motions; a node the hostile
traffic keeps busy publishes them late or not at all, while the bridge plays the trajectory on
its own clock), and the impostor's cdpc/motor_commands that start at the drives (the bridge's
streamed interface follows one commander; ``FOLLOWABLE``). Every sample must lie within the
envelope of the plan over +-``WINDOW`` s, or where the winch stopped inside it (a halt stops
short of the plan), widened by the tracking bound (the kinematics node's ``tracking_tolerance``;
it covers a halt's braking at the winch limits, v^2 / (2 a), 0.5 rad from 20 rad/s): no
unplanned motion. At the end every process must still run, exit cleanly and have logged no
traceback, and a clean pick-and-place must succeed.
"""

import argparse
import json
import math
import os
import string
import struct
import sys
import tempfile
import time

import can
import numpy as np

#: frame_id of every hostile message: this process tells its own messages from the plan by it
HOSTILE_TAG = 'cdpc_soak_hostile'
#: the topics the crane's nodes subscribe, attacked here
TOPICS = ('cdpc/motor_commands', 'cdpc/winch_states', 'cdpc/bridge_state', 'cdpc/estop')
#: half-width of the plan's envelope around a measured sample (s): transport and SYNC latency
WINDOW = 0.5
#: the kinematics node's tracking_tolerance (rad, config/crane.yaml default)
TRACKING_BOUND = 2.0
#: the kinds of a hostile JointState
JOINT_KINDS = ('jump', 'plausible', 'chatter', 'nan', 'inf', 'huge', 'short', 'duplicate',
               'unknown', 'empty', 'long', 'future', 'past', 'velocity')
#: where the random picks and places are drawn (m): inside the default crane's workspace
PICK_X, PICK_Y = (-0.5, 0.5), (0.6, 0.95)


class WinchTap(can.Listener):
    """The drives' position actual (TPDO1: statusword, then 0x6064), as a third device hears it.

    ``samples`` holds ``(wall time the frame reached the socket, winch index, angle in rad)``;
    ``last`` the newest angles.
    """

    def __init__(self, channel, configs):
        from cdpc_ros.canopen_master.backends import backend

        self.by_cob = {0x180 + cfg.node_id: (i, cfg) for i, cfg in enumerate(configs)}
        self.samples = []
        self.last = np.full(3, math.nan)
        self.bus = backend('udp_multicast').open(channel, 1_000_000)
        self.notifier = can.Notifier(self.bus, [self])

    def on_message_received(self, msg):
        """Decode one TPDO1 of a winch drive."""
        hit = self.by_cob.get(msg.arbitration_id)
        if hit is not None and len(msg.data) >= 6:
            q = hit[1].to_rad(struct.unpack_from('<i', msg.data, 2)[0])
            # the socket's receive time (SO_TIMESTAMPNS, wall clock), not this thread's: at
            # normal priority beside the crane it reads the frames up to a second late
            self.samples.append((msg.timestamp or time.time(), hit[0], q))
            self.last[hit[0]] = q

    def close(self):
        """Stop listening."""
        self.notifier.stop()
        self.bus.shutdown()


def trajectory_points(msg):
    """Return a planned trajectory's points as rows ``(wall time, q1, q2, q3)`` (s, rad).

    Its stamp is the start the bridge reported; the bridge interpolates between the points,
    which are one plan sample apart, so the points bound it.
    """
    t0 = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
    return np.array([(t0 + p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec,
                      *p.positions) for p in msg.points]).reshape(-1, 4)


def envelope_excursion(plan_t, plan_q, samples, window=WINDOW):
    """How far each measured winch sample lies outside what the plan allows (rad).

    A winch may be anywhere between the commands of the plan within [t - window, t + window]
    (and the last one before: the held command), or stay where it last was inside them: a winch
    that stopped short of its plan (a halt) has not moved where no plan asked; one that moves
    away from both has.

    Parameters
    ----------
    plan_t : array, shape (n,)
        Stamps of the plan's commands (s, wall clock), increasing.
    plan_q : array, shape (n, 3)
        The commanded winch angles (rad).
    samples : list of (t, winch index, q)
        Measured angles (s, -, rad), in arrival order.
    window : float
        Half-width of the plan's window (s): transport and SYNC latency.

    Returns
    -------
    excursion : array, shape (len(samples),)
        0 where allowed. Before the first command a winch must stay where it was first measured.
    """
    out = np.zeros(len(samples))
    anchor = {}            # winch -> its last position inside the plan's window (or its first)
    for k, (t, i, q) in enumerate(samples):
        i = int(i)
        ref = anchor.setdefault(i, q)
        lo_k = np.searchsorted(plan_t, t - window)
        hi_k = np.searchsorted(plan_t, t + window, side='right')
        if hi_k == 0:             # no plan yet: the winch stays where it was
            out[k] = abs(q - ref)
            continue
        seg = plan_q[max(lo_k - 1, 0):hi_k, i]
        lo, hi = seg.min(), seg.max()
        if lo <= q <= hi:
            anchor[i] = q
            continue
        out[k] = max(min(lo, ref) - q, q - max(hi, ref), 0.0)
    return out


#: A hostile command within this of the measured winch angles (rad) is one the bridge's follower
#: may take (a stream that starts at the drives, within its velocity and jump limits): the
#: streamed interface is for other commanders, and the impostor is one. Farther ones (jumps,
#: 1e300) it must refuse, and they widen no envelope.
FOLLOWABLE = 0.2


def followable(msg, measured):
    """Whether a hostile cdpc/motor_commands message is one the bridge may follow."""
    from cdpc_ros.ros.conversions import WINCH_NAMES

    q = np.asarray(msg.position, dtype=float)
    return list(msg.name) == list(WINCH_NAMES) and q.shape == (3,) and bool(
        np.all(np.isfinite(q)) and np.all(np.isfinite(measured))
        and np.max(np.abs(q - measured)) <= FOLLOWABLE)


class Hostile:
    """Random messages on the crane's subscribed topics from an impostor node."""

    def __init__(self, rclpy_node_factory, rng, tap):
        self.node = rclpy_node_factory()
        self.rng, self.tap = rng, tap
        self.pubs = {}
        self.sent = {t: 0 for t in TOPICS}
        self.kinds = {}
        self.commands = []     # (send time, q1, q2, q3): cdpc/motor_commands the bridge may follow
        self._flip = 1.0

    def start(self, topics):
        """Create a publisher on each topic, with random QoS."""
        from cdpc_interfaces.msg import BridgeState
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool

        kinds = {'cdpc/motor_commands': JointState, 'cdpc/winch_states': JointState,
                 'cdpc/bridge_state': BridgeState, 'cdpc/estop': Bool}
        for topic in topics:
            reliable = self.rng.random() < 0.5
            latched = reliable and self.rng.random() < 0.5
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            self.pubs[topic] = self.node.create_publisher(kinds[topic], topic, qos)
        self.estop_flapping = self.rng.random() < 0.2

    def stop(self):
        """Destroy every publisher (the impostor leaves the graph)."""
        for pub in self.pubs.values():
            self.node.destroy_publisher(pub)
        self.pubs = {}

    def send(self, probability):
        """Publish one message on each active topic with the given probability."""
        for topic, pub in self.pubs.items():
            if self.rng.random() >= probability:
                continue
            if topic == 'cdpc/bridge_state':
                msg = self._bridge_state()
            elif topic == 'cdpc/estop':
                from std_msgs.msg import Bool

                msg = Bool(data=bool(self.estop_flapping and self.rng.random() < 0.5))
            else:
                msg = self._joint_state(topic)
                if topic == 'cdpc/motor_commands' and followable(msg, self.tap.last):
                    self.commands.append((time.time(), *msg.position))
            pub.publish(msg)
            self.sent[topic] += 1

    def _stamp(self, kind=''):
        from builtin_interfaces.msg import Time

        now = time.time()
        if kind == 'future':
            now += 1e6
        elif kind == 'past':
            now = 0.0
        return Time(sec=int(now), nanosec=int((now % 1.0) * 1e9))

    def _joint_state(self, topic):
        from sensor_msgs.msg import JointState

        from cdpc_ros.ros.conversions import WINCH_NAMES

        rng = self.rng
        kind = JOINT_KINDS[rng.integers(len(JOINT_KINDS))]
        key = (topic, kind)
        self.kinds[key] = self.kinds.get(key, 0) + 1
        q = np.where(np.isfinite(self.tap.last), self.tap.last, 0.0)
        names = list(WINCH_NAMES)
        pos = q + rng.normal(0.0, 0.005, 3)
        vel = np.zeros(3)
        if kind == 'jump':
            pos = q + rng.uniform(-10.0, 10.0, 3)
        elif kind == 'plausible':
            pos = q + rng.uniform(-0.05, 0.05, 3)
        elif kind == 'chatter':
            self._flip = -self._flip
            pos = q + 0.14 * self._flip
        elif kind == 'nan':
            pos[rng.integers(3)] = math.nan
        elif kind == 'inf':
            pos[rng.integers(3)] = math.inf if rng.random() < 0.5 else -math.inf
        elif kind == 'huge':
            pos = np.full(3, 1e300) * rng.choice([-1.0, 1.0], 3)
        elif kind == 'short':
            pos = pos[:2]
        elif kind == 'duplicate':
            names = [names[0], names[0], names[2]]
        elif kind == 'unknown':
            names = ['winch_a', 'winch_b', 'winch_c']
        elif kind == 'empty':
            names, pos, vel = [], np.zeros(0), np.zeros(0)
        elif kind == 'long':
            names = [f'winch_{k}' for k in range(1, 501)]
            pos, vel = rng.uniform(-1e3, 1e3, 500), np.zeros(500)
        elif kind == 'velocity':
            vel = np.array([math.nan, 1e9, -math.inf])
        msg = JointState(name=names, position=[float(x) for x in pos],
                         velocity=[float(x) for x in vel])
        msg.header.stamp = self._stamp(kind)
        msg.header.frame_id = HOSTILE_TAG
        return msg

    def _bridge_state(self):
        from cdpc_interfaces.msg import BridgeState

        rng = self.rng
        length = int(rng.integers(0, 2000))
        reason = ''.join(rng.choice(list(string.printable), length))
        msg = BridgeState(state=int(rng.integers(0, 256)), reason=reason,
                          watchdog=bool(rng.random() < 0.5))
        msg.header.stamp = self._stamp()
        msg.header.frame_id = HOSTILE_TAG
        return msg


def start_crane(out, channel, sim_args=()):
    """Start the simulated crane, the motor bridge and the kinematics node as processes.

    ``sim_args``: more arguments of the simulated crane (a true crane's ``--crane --drives``).
    """
    from cdpc_ros.client.launching import NodeProcess
    from cdpc_ros.paths import config_path, simulation_rate

    crane = config_path('crane.yaml')
    return [
        NodeProcess('simulated_crane', None, [], log_dir=out,
                    args=['--ros', '--channel', channel, *sim_args]),
        NodeProcess('kinematics_node', crane, ['-p', f'control_rate:={simulation_rate()}'],
                    log_dir=out),
        NodeProcess('motor_bridge_node', crane, ['--params-file', config_path('drives_sim.yaml'),
                                                 '-p', f'can.channel:={channel}'], log_dir=out),
    ]


def bring_up(crane, procs, timeout=60.0):
    """Wait for start_crane's processes, configure and activate the bridge, wait for a pose.

    Raises
    ------
    AssertionError
        Saying which step failed, with the end of the process's output.
    """
    if not crane.wait_until_ready(timeout):
        raise AssertionError(f'the crane is not ready: {[p.output()[-2000:] for p in procs]}')
    for transition in ('configure', 'activate'):
        if not crane.bridge_transition(transition):
            raise AssertionError(f'bridge {transition} failed: {procs[2].output()[-3000:]}')
    if not crane.wait_for_state(('idle',), 20.0, 'measured'):
        raise AssertionError(f'no measured pose: {crane.status()}')


def make_ready(crane, timeout=20.0, steady=1.0):
    """Release the estop and recover the bridge until goals can start; True if so.

    The conditions must hold for ``steady`` s: the kinematics node takes the bridge's state again
    at its next repetition (every 0.5 s) after an impostor left.
    """
    from cdpc_interfaces.msg import BridgeState

    def ready():
        return crane.status() is not None and crane.status().state in ('idle', 'aborted') \
            and crane.bridge() is not None and crane.bridge().state == BridgeState.READY \
            and crane.bridge().header.frame_id != HOSTILE_TAG

    deadline = time.monotonic() + timeout
    crane.estop(False)
    while time.monotonic() < deadline:
        bridge = crane.bridge()
        if bridge is not None and bridge.header.frame_id != HOSTILE_TAG:
            if bridge.state in (BridgeState.STOPPED, BridgeState.HALTED):
                crane.bridge_service('recover' if bridge.state == BridgeState.STOPPED
                                     else 'enable')
            elif bridge.state == BridgeState.FOLLOWING and bridge.watchdog:
                crane.bridge_service('halt')      # a stream the soak started, gone silent
        if crane.spin_until(ready, 1.0):
            since = time.monotonic()
            while ready() and time.monotonic() - since < steady:
                crane.spin_for(0.05)
            if ready():
                return True
    return False


def run(duration, seed, out, channel):
    """Run the soak; returns the report (dict)."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from cdpc_ros.client.commander import CraneCommander
    from cdpc_ros.ros.conversions import WINCH_NAMES
    from cdpc_ros.paths import config_path
    from cdpc_ros.sim.crane import read_drives_yaml

    rng = np.random.default_rng(seed)
    os.makedirs(out, exist_ok=True)
    tap = WinchTap(channel, read_drives_yaml(config_path('drives_sim.yaml')))
    procs = start_crane(out, channel)
    rclpy.init()
    crane = CraneCommander('cdpc_soak')
    plan = []

    def on_command(msg):
        if msg.header.frame_id != HOSTILE_TAG and list(msg.name) == list(WINCH_NAMES) \
                and len(msg.position) == 3:
            plan.append((msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                         *msg.position))
    crane.create_subscription(JointState, 'cdpc/motor_commands_planned', on_command,
                              QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    trajectories = []

    def on_trajectory(msg):
        if list(msg.joint_names) == list(WINCH_NAMES):
            trajectories.append(trajectory_points(msg))
    crane.create_subscription(JointTrajectory, 'cdpc/planned_trajectory', on_trajectory,
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                         durability=DurabilityPolicy.TRANSIENT_LOCAL))
    hostile = Hostile(lambda: rclpy.create_node('motor_bridge', start_parameter_services=False),
                      rng, tap)
    report = {'seed': seed, 'duration_s': duration, 'channel': channel, 'cycles': [],
              'errors': []}
    try:
        if not crane.wait_until_ready(60.0):
            raise RuntimeError('the kinematics node did not come up within 60 s')
        for transition in ('configure', 'activate'):
            if not crane.bridge_transition(transition):
                raise RuntimeError(f'motor_bridge {transition} failed')
        if not crane.wait_for_state(('idle',), 20.0, 'measured'):
            raise RuntimeError('the kinematics node did not start from the measured angles')
        t_end = time.monotonic() + duration
        while time.monotonic() < t_end:
            report['cycles'].append(one_cycle(crane, hostile, rng, t_end,
                                              every_topic=not report['cycles']))
        hostile.stop()
        # the bridge refuses a trajectory while it sees another commander: wait until the
        # impostor's publishers have left the graph, as the bridge will see it
        if not crane.spin_until(
                lambda: not crane.get_publishers_info_by_topic('cdpc/motor_commands'), 20.0):
            report['errors'].append('the impostor publisher stayed in the graph for 20 s')
        if not make_ready(crane):
            raise RuntimeError(f'the crane did not recover after the soak: {crane.status()}, '
                               f'{crane.bridge()}')
        ok = crane.pick_and_place((-0.3, 0.7), (0.3, 0.8), 2.0)
        result = crane.wait_until_done(90.0) if ok else None
        report['clean_cycle'] = result.status.value if result else 'refused'
        crane.spin_for(1.0)
        # the plan as far as the winches were measured: a starved harness takes the commands
        # late (the kinematics node sends one every cycle, holding or not)
        measured_until = tap.samples[-1][0] if tap.samples else 0.0
        if not crane.spin_until(lambda: plan and plan[-1][0] >= measured_until, 60.0):
            report['errors'].append('the harness did not take the commands up to the last '
                                    'measured winch sample within 60 s')
    except (RuntimeError, TimeoutError) as err:
        report['errors'].append(str(err))
    finally:
        hostile.stop()
        report['alive'] = {p.name: p.alive() for p in procs}
        crane.destroy_node()
        hostile.node.destroy_node()
        rclpy.try_shutdown()
        report['exit_codes'] = {p.name: p.stop() for p in reversed(procs)}
        tap.close()
    report['tracebacks'] = [p.name for p in procs if 'Traceback' in p.output()]
    report['sent'] = hostile.sent
    report['kinds'] = {f'{t}:{k}': n for (t, k), n in sorted(hostile.kinds.items())}
    stream = np.array(sorted(plan)) if plan else np.zeros((0, 4))
    report['trajectories'] = len(trajectories)
    # samples after the last command taken cannot be judged (their plan is unknown)
    until = stream[-1, 0] + WINDOW if len(stream) else math.inf
    followed = np.array(hostile.commands).reshape(-1, 4)
    report['followable_commands'] = len(followed)
    plan_arr = np.concatenate([stream, *trajectories, followed])
    plan_arr = plan_arr[np.argsort(plan_arr[:, 0], kind='stable')]
    report['unjudged_samples'] = sum(1 for t, _, _ in tap.samples if t > until)
    tap.samples = [x for x in tap.samples if x[0] <= until]
    excursion = envelope_excursion(plan_arr[:, 0], plan_arr[:, 1:], tap.samples)
    np.savez_compressed(os.path.join(out, 'soak_samples.npz'), plan=plan_arr,
                        measured=np.array(tap.samples).reshape(-1, 3), excursion=excursion)
    report['winch_samples'] = len(tap.samples)
    report['plan_samples'] = len(plan)
    report['max_excursion_rad'] = float(excursion.max()) if len(excursion) else math.nan
    if len(excursion):
        k = int(np.argmax(excursion))
        report['max_excursion_at'] = {'time': tap.samples[k][0], 'winch': tap.samples[k][1] + 1}
    report['winch_travel_rad'] = [float(np.ptp([q for _, j, q in tap.samples if j == i] or [0]))
                                  for i in range(3)]
    return report


def one_cycle(crane, hostile, rng, t_end, every_topic=False):
    """One pick-and-place with one burst of hostile traffic; what happened.

    ``every_topic``: the burst goes to every topic, for at least 1.5 s at 100 messages/s or
    more (the first cycle: every topic and kind gets traffic however few cycles fit).
    """
    cycle = {'ready': make_ready(crane), 'start': time.time()}
    pick = (float(rng.uniform(*PICK_X)), float(rng.uniform(*PICK_Y)))
    place = (float(rng.uniform(*PICK_X)), float(rng.uniform(*PICK_Y)))
    mass = float(rng.uniform(0.0, 8.0))
    topics = [t for t in TOPICS if rng.random() < 0.5] or [TOPICS[rng.integers(len(TOPICS))]]
    burst_at, burst_len = rng.uniform(0.3, 6.0), rng.uniform(0.2, 3.0)
    probability = rng.uniform(0.2, 1.0)       # per topic per 5 ms: 40 to 200 messages/s
    if every_topic:
        topics, burst_len, probability = list(TOPICS), max(burst_len, 1.5), max(probability, 0.5)
    cycle.update(pick=pick, place=place, mass=mass, topics=topics,
                 burst=(float(burst_at), float(burst_len)))
    accepted = crane.pick_and_place(pick, place, mass)
    cycle['accepted'] = accepted
    t0 = time.monotonic()
    started = stopped = False
    while True:
        t = time.monotonic() - t0
        if not started and t >= burst_at:
            hostile.start(topics)
            started = True
        if started and not stopped:
            if t >= burst_at + burst_len:
                hostile.stop()
                stopped = True
            else:
                hostile.send(probability)
        crane.spin_for(0.005)
        done = crane.is_done() if accepted else t > burst_at + burst_len
        if (done and stopped) or t > 90.0 or (time.monotonic() > t_end + 30.0):
            break
    if not stopped:
        hostile.stop()
    if accepted:
        result = crane.wait_until_done(0.1)
        cycle['result'] = result.status.value
        cycle['message'] = result.message[:200]
    return cycle


def main(argv=None):
    """Run the soak and print its report; exit status 1 if a check fails."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=600.0, help='soak time (s)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--out', default=None, help='folder for the node logs')
    p.add_argument('--channel', default=None, help='udp_multicast CAN channel (group:port)')
    p.add_argument('--json', help='also write the report here')
    args = p.parse_args(argv)
    channel = args.channel or f'239.74.163.3:{44113 + int(os.environ.get("ROS_DOMAIN_ID", "0"))}'
    out = args.out or tempfile.mkdtemp(prefix='cdpc_soak_')
    report = run(args.duration, args.seed, out, channel)
    failures = check(report)
    report['failures'] = failures
    outcomes = {}
    for c in report['cycles']:
        key = c.get('result', 'refused' if not c['accepted'] else '?')
        outcomes[key] = outcomes.get(key, 0) + 1
    print(f'[soak] {args.duration:.0f} s, seed {args.seed}: {len(report["cycles"])} '
          f'pick-and-place cycles {outcomes}; hostile messages {report["sent"]}')
    print(f'[soak] winches: {report["winch_samples"]} measured samples (CAN), '
          f'{report["plan_samples"]} planned commands, {report["trajectories"]} planned '
          f'trajectories, {report["followable_commands"]} impostor commands the bridge may '
          f'follow; largest excursion outside the plan '
          f'envelope {report["max_excursion_rad"]:.4f} rad (bound {TRACKING_BOUND} rad)')
    print(f'[soak] clean cycle after the soak: {report.get("clean_cycle")}; exit codes '
          f'{report["exit_codes"]}; logs in {out}')
    for f in failures:
        print(f'[soak] FAILED: {f}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(report, f, indent=1, default=str)
    return 1 if failures else 0


def check(report):
    """Judge a soak's report: the list of what failed (empty if nothing)."""
    failures = list(report['errors'])
    if not all(report['alive'].values()):
        failures.append(f'a process died during the soak: {report["alive"]}')
    if any(code != 0 for code in report['exit_codes'].values()):
        failures.append(f'unclean exits: {report["exit_codes"]}')
    if report['tracebacks']:
        failures.append(f'tracebacks in the logs of {report["tracebacks"]}')
    if not report['winch_samples'] or not report['plan_samples'] \
            or not report['trajectories']:
        failures.append('no winch samples, no planned commands or no planned trajectory '
                        'recorded')
    elif not report['max_excursion_rad'] <= TRACKING_BOUND:
        failures.append(f'unplanned motion: a winch went {report["max_excursion_rad"]:.3f} rad '
                        f'outside the plan envelope (bound {TRACKING_BOUND} rad)')
    if not all(report['sent'].values()):
        failures.append(f'a topic received no hostile traffic: {report["sent"]}')
    if report.get('clean_cycle') != 'succeeded':
        failures.append(f'the clean pick-and-place after the soak: {report.get("clean_cycle")}')
    return failures


if __name__ == '__main__':
    sys.exit(main())
