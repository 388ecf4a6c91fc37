# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""bag_recorder: a rosbag2 bag (MCAP, version 9) with every message the publishers sent."""

import os
import time

from cdpc_interfaces.msg import MotionStatus
from helpers.ros_fixtures import running_nodes
import numpy as np
import yaml
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from cdpc_ros.ros.conversions import joint_state, WINCH_NAMES
from cdpc_ros.client.calls import spin_until
from cdpc_ros.client.plots import read_bag
from cdpc_ros.ros.qos import LATCHED_QOS

N = 300


def test_records_every_message_and_reads_back(tmp_path):
    out = tmp_path / 'bag'
    args = ['-p', f'output:={out}', '-p', "topics:=['/rec/*']"]
    with running_nodes(tmp_path, ('bag_recorder', args)) as (node, procs):
        deep = QoSProfile(depth=N, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {'/rec/joints': node.create_publisher(JointState, '/rec/joints', deep),
                '/rec/status': node.create_publisher(MotionStatus, '/rec/status', deep),
                '/rec/latched': node.create_publisher(Float64, '/rec/latched', LATCHED_QOS)}
        node.create_publisher(Float64, '/other/not_recorded', deep)
        assert spin_until(node, lambda: all(node.count_subscribers(t) >= 1 for t in pubs), 20.0), \
            procs[0].output()
        sent = {t: [] for t in pubs}
        for k in range(N):
            msg = joint_state(node.get_clock().now().to_msg(), WINCH_NAMES, [k, 2.0 * k, -k])
            pubs['/rec/joints'].publish(msg)
            sent['/rec/joints'].append(msg)
            status = MotionStatus(state='moving', detail=f'step {k}', progress=k / N, goal='t')
            pubs['/rec/status'].publish(status)
            sent['/rec/status'].append(status)
            if k % 100 == 0:
                pubs['/rec/latched'].publish(Float64(data=float(k)))
                sent['/rec/latched'].append(Float64(data=float(k)))
            if k % 20 == 0:
                spin_until(node, lambda: False, 0.01)
        time.sleep(1.0)
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert [f for f in os.listdir(out) if f.endswith('.mcap')] == meta['relative_file_paths']
    bag = read_bag(str(out))
    assert set(bag) == set(pubs)                          # and nothing else
    for topic, msgs in sent.items():
        got = [m for _, m in bag[topic]]
        assert len(got) == len(msgs), topic
        assert got == msgs, topic                          # every message deserializes, equal
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {t: len(m) for t, m in sent.items()}
    q = np.array([m.position for _, m in bag['/rec/joints']])
    assert np.array_equal(q[:, 0], np.arange(N))


def test_a_node_process_asked_for_realtime_runs_every_thread_at_it(tmp_path):
    """The demo's recorder: SCHED_FIFO set in the child before exec, inherited by its threads."""
    from cdpc_ros.client.launching import NodeProcess

    proc = NodeProcess('bag_recorder', None, ['-p', f'output:={tmp_path / "bag"}',
                                              '-p', "topics:=['/rt/*']"],
                       log_dir=str(tmp_path), realtime_priority=7)
    try:
        pid = proc.proc.pid
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and 'recording' not in proc.output():
            time.sleep(0.1)                    # up: rclpy and DDS have started their threads
        tids = os.listdir(f'/proc/{pid}/task')
        assert 'recording' in proc.output() and len(tids) >= 4, proc.output()
        for tid in tids:
            assert os.sched_getscheduler(int(tid)) == os.SCHED_FIFO, tid
            assert os.sched_getparam(int(tid)).sched_priority == 7, tid
    finally:
        assert proc.stop() == 0, proc.output()
