# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""cdpc_ros.ros.spin.run: the Jazzy main() pattern ends when its context is shut down."""

import subprocess
import sys
import textwrap
import time

from conftest import ROOT
import pytest
import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter

from cdpc_ros.ros import spin
from cdpc_ros.ros.parameters import declare_table
from cdpc_ros.ros.spin import executor_row, make_executor

# A node whose context is shut down at the rcl level, as rclpy's SIGTERM handler does, without
# the guard-condition wake that normally follows: a bare executor.spin() then waits forever
# (a SIGTERM's wake was lost once in CI and in 2 of ~45 exits here); run() must still return
# and clean up.
SCRIPT = textwrap.dedent('''
    import sys, threading, time
    import rclpy.node
    from cdpc_ros.ros.parameters import declare_table
    from cdpc_ros.ros.spin import executor_row, run

    class Node(rclpy.node.Node):
        def close_on_exit(self):
            print('closed', flush=True)

    def factory():
        node = Node('run_exit_test')
        declare_table(node, [executor_row(sys.argv[1])])
        ctx = node.context

        def shut():
            time.sleep(0.3)
            with ctx.handle:
                ctx.handle.shutdown()
            print('shut down', flush=True)
        threading.Thread(target=shut, daemon=True).start()
        return node

    run(factory)
    print('returned', flush=True)
''')


@pytest.mark.parametrize('executor', ['single', 'events'])
def test_run_returns_when_the_context_is_shut_down_without_a_wake(executor):
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, '-c', SCRIPT, executor], cwd=ROOT,
                         capture_output=True, text=True, timeout=30)
    elapsed = time.monotonic() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ['shut', 'down', 'closed', 'returned'], res.stdout
    assert elapsed < 20, elapsed   # a lost wake would wait until the 30 s timeout above


def test_make_executor_follows_the_executor_parameter(monkeypatch):
    """'single' and 'events' name rclpy's executors, threads > 1 a MultiThreadedExecutor, no
    parameter the SingleThreadedExecutor; another name is a ValueError that says what is
    allowed."""
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        made, executors = [], []
        for value in ('single', 'events', 'threads', None):
            overrides = [] if value is None else [Parameter('executor', value=value)]
            node = rclpy.create_node('make_executor_test', context=context,
                                     parameter_overrides=overrides)
            if value is not None:
                assert declare_table(node, [executor_row('events')])['executor'] == value
            try:
                executors.append(make_executor(node))
                made.append(type(executors[-1]))
            except ValueError as err:
                made.append(str(err))
            if value is None:
                executors.append(make_executor(node, threads=2))
                made.append(type(executors[-1]))
            node.destroy_node()
        assert made[0] is SingleThreadedExecutor and made[3] is SingleThreadedExecutor
        assert made[1].__name__ == 'EventsExecutor'   # rclpy.experimental's, a C++ class
        assert made[2] == "executor must be one of ('single', 'events'), got 'threads'"
        assert made[4] is MultiThreadedExecutor
        # an rclpy before 7.1.4 has no EventsExecutor: 'events' falls back, with a warning
        monkeypatch.setattr(spin, 'EventsExecutor', None)
        node = rclpy.create_node('make_executor_test', context=context,
                                 parameter_overrides=[Parameter('executor', value='events')])
        declare_table(node, [executor_row('events')])
        executors.append(make_executor(node))
        assert type(executors[-1]) is SingleThreadedExecutor
        node.destroy_node()
        for executor in executors:
            executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize('executor', ['single'])
def test_estop_is_heard_from_volatile_and_latched_publishers_once_in_order(executor):
    """A latched stop sent before the node started, a volatile ``ros2 topic pub``-style one, and
    a latched stop-release pair: each heard, none twice out of order (the release stays last)."""
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Bool

    from cdpc_ros.ros.estop import subscribe_estop
    from cdpc_ros.ros.qos import ESTOP_QOS

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        tool = rclpy.create_node('estop_tool', context=context)
        latched = tool.create_publisher(Bool, 'cdpc/estop', ESTOP_QOS)
        volatile = tool.create_publisher(Bool, 'cdpc/estop', QoSProfile(depth=10))
        latched.publish(Bool(data=True))                 # before the listener exists
        node = rclpy.create_node('estop_listener', context=context)
        heard = []
        subscribe_estop(node, lambda msg: heard.append(msg.data))
        spinner = SingleThreadedExecutor(context=context) if executor == 'single' else \
            spin.EventsExecutor(context=context)
        spinner.add_node(node)

        def spin_until(count, timeout=5.0):
            deadline = time.monotonic() + timeout
            while len(heard) < count and time.monotonic() < deadline:
                spinner.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 0.3          # and a little more: nothing else may come
            while time.monotonic() < end:
                spinner.spin_once(timeout_sec=0.05)

        spin_until(1)
        assert heard == [True]
        while volatile.get_subscription_count() < 1:
            spinner.spin_once(timeout_sec=0.05)
        volatile.publish(Bool(data=False))
        spin_until(2)
        assert heard[1:] == [False]
        latched.publish(Bool(data=True))
        latched.publish(Bool(data=False))
        spin_until(4)
        # both listeners get the latched pair: the stop is heard (a pulse is not lost), the copy
        # of a stop older than the release handed on is dropped (the release stays last)
        assert True in heard[2:] and heard[-1] is False, heard
        assert heard[2:] in ([True, False], [True, True, False], [True, False, False],
                             [True, True, False, False]), heard
        spinner.shutdown()
        node.destroy_node()
        tool.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_side_subscription_hands_on_every_message_with_or_without_info_and_stops():
    """Two SideSubscriptions of one topic in a namespace: every message, in order, the info to
    the callback that takes it (its publication sequence numbers count up); destroy ends the
    thread, and nothing is handed on after it."""
    from std_msgs.msg import Int32

    from cdpc_ros.ros.rclpy_private import SideSubscription

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        owner = rclpy.create_node('side_owner', namespace='/crane', context=context)
        tool = rclpy.create_node('side_tool', context=context)
        pub = tool.create_publisher(Int32, '/crane/numbers', 100)
        plain, infos = [], []
        a = SideSubscription(owner, Int32, 'numbers', lambda msg: plain.append(msg.data), 100,
                             '_side_plain', 'side-plain')
        b = SideSubscription(owner, Int32, 'numbers',
                             lambda msg, info: infos.append((msg.data, info)), 100,
                             '_side_info', 'side-info')
        assert a.topic == b.topic == '/crane/numbers'
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        for k in range(50):
            pub.publish(Int32(data=k))
        deadline = time.monotonic() + 10.0
        while (len(plain) < 50 or len(infos) < 50) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert plain == list(range(50))
        assert [k for k, _ in infos] == list(range(50))
        seq = [info['publication_sequence_number'] for _, info in infos]
        assert seq == list(range(seq[0], seq[0] + 50))
        names = owner.get_node_names()
        assert '_side_plain' in names and '_side_info' in names
        for side in (a, b):
            side.destroy()
            assert not side.thread.is_alive()
            side.destroy()                              # again: nothing
        pub.publish(Int32(data=99))
        time.sleep(0.3)
        assert plain[-1] == 49 and infos[-1][0] == 49
        tool.destroy_node()
        owner.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_every_writable_parameter_says_when_a_change_takes_effect():
    """descriptor refuses a writable row without its effect; ros2 param describe shows it."""
    import pytest

    from cdpc_ros.ros.parameters import descriptor, EFFECT

    with pytest.raises(ValueError, match='when a change takes effect'):
        descriptor('a gain', low=0.0)
    d = descriptor('a gain', values=('a', 'b'), effect='at the next goal')
    assert d.additional_constraints == f'one of: a, b; {EFFECT}at the next goal'
    assert not descriptor('a rate', read_only=True).additional_constraints
    # every node's table: a writable row names its effect, a read-only one none
    from cdpc_ros.client.recorder import PARAMETERS as RECORDER
    from cdpc_ros.kinematics.parameters import PARAMETERS as KINEMATICS
    from cdpc_ros.motor_bridge.parameters import PARAMETERS as BRIDGE
    from cdpc_ros.sim.observer import PARAMETERS as OBSERVER
    from cdpc_ros.statics.node import PARAMETERS as STATICS

    for table in (RECORDER, KINEMATICS, BRIDGE, OBSERVER, STATICS):
        for name, _, text, extra in table:
            assert bool(extra.get('read_only')) != bool(extra.get('effect')), name
