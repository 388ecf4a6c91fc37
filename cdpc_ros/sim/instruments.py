# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated crane's instruments: the ROS side of the simulated hardware, a process of its own.

``python -m cdpc_ros.sim.instruments --ipc-fd N`` is started by the simulated crane
(cdpc_ros.sim.process, ``--ros``), which runs the drives and the plant without rclpy: an rclpy
publish can hold its process for hundreds of milliseconds (the DDS stall), which the drives'
heartbeats and SYNC handling must never wait for. The crane hands this process a sample of the
plant at ``--rate`` over the pipe (cdpc_ros.ipc); this process publishes what measuring
instruments would, in frame ``cdpc_base`` (node ``cdpc_plant``), stamped when the plant was
sampled:

- ``cdpc/payload_measured`` (geometry_msgs/PointStamped, a motion-capture system),
- ``cdpc/platform_measured`` (geometry_msgs/PoseStamped),
- ``cdpc/cable_tensions_measured`` (sensor_msgs/JointState efforts, load cells),
- ``/tf``: ``sim/cdpc_platform`` and ``sim/cdpc_payload`` (cdpc_ros.ros.frames);

these are the plant's truth, for judging. What a real instrument would give, a camera or a laser
tracker with its noise, rate and latency, seeing a marker on the payload from a frame of its own
(cdpc_ros.sim.observer, parameters ``observer.*``), is published as

- ``cdpc/payload_observed`` (geometry_msgs/PointStamped, in frame ``observer.frame``),
- ``cdpc/platform_observed`` (geometry_msgs/PoseStamped, with ``observer.platform``);

it hands the crane the payload on the hook from ``cdpc/payload_mass`` (the gripper), and serves
``cdpc_plant/steady_payload`` (std_srvs/Trigger), which stills the payload's swing as a hand on
the rope would, and ``cdpc_plant/timing`` (std_srvs/Trigger), whose message is a JSON object of
how late the simulation ran since the last call (cdpc_ros.sim.timing). It ends when the crane
does.
"""

import argparse
import collections
import json
import math
import os
import sys
import threading
import time


def main(argv=None):
    """Publish the samples of the pipe of ``--ipc-fd`` until the crane closes it."""
    argv = sys.argv if argv is None else ['instruments', *argv]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--ipc-fd', type=int, required=True)
    p.add_argument('--priority', type=int, default=0,
                   help='SCHED_FIFO priority of its threads (0: normal scheduling)')
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    args = p.parse_args(own)
    # not the crane's priority, which it inherits: below the nodes' (DDS threads and all), set
    # before any import starts a thread
    policy = os.SCHED_FIFO if args.priority > 0 else os.SCHED_OTHER
    try:
        os.sched_setscheduler(0, policy, os.sched_param(max(args.priority, 0)))
    except OSError:
        pass

    from geometry_msgs.msg import PointStamped, PoseStamped
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.time import Time
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage

    from cdpc_ros.ipc import child_link
    from cdpc_ros.ros import frames
    from cdpc_ros.ros.conversions import CABLE_NAMES, joint_state, planar_pose, xy_to_point
    from cdpc_ros.ros.parameters import declare_table
    from cdpc_ros.ros.qos import CONTROL_QOS, LATCHED_QOS
    from cdpc_ros.ros.spin import start_error
    from cdpc_ros.sim.observer import Observer, observer_config, PARAMETERS

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('cdpc_plant')
    try:
        observer = Observer(observer_config(declare_table(node, PARAMETERS)))
    except (ValueError, ParameterException) as err:
        print(f'simulated_crane: cannot start: {start_error(err)}', file=sys.stderr, flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
        return 1
    observed = node.create_publisher(PointStamped, 'cdpc/payload_observed', CONTROL_QOS)
    observed_platform = node.create_publisher(PoseStamped, 'cdpc/platform_observed',
                                              CONTROL_QOS)
    pending = collections.deque()      # observations taken, waiting out their latency
    payload = node.create_publisher(PointStamped, 'cdpc/payload_measured', CONTROL_QOS)
    platform = node.create_publisher(PoseStamped, 'cdpc/platform_measured', CONTROL_QOS)
    tensions = node.create_publisher(JointState, 'cdpc/cable_tensions_measured', CONTROL_QOS)
    tf = node.create_publisher(TFMessage, '/tf', frames.TF_QOS)
    done = threading.Event()

    def sample(name, a):
        if name != 'sample':
            return
        xy, p_xy, theta, t, when = a
        stamp = Time(seconds=when).to_msg()     # when the plant was sampled, not published
        msg = PointStamped()
        msg.header.stamp, msg.header.frame_id = stamp, 'cdpc_base'
        msg.point = xy_to_point(xy)
        payload.publish(msg)
        platform.publish(planar_pose(stamp, 'cdpc_base', p_xy, theta))
        tensions.publish(joint_state(stamp, CABLE_NAMES, [0.0] * 3, None, t))
        tf.publish(TFMessage(transforms=frames.moving_frames(stamp, p_xy, theta, xy,
                                                             frames.SIMULATED)))
        seen = observer.observe(when, xy, p_xy, theta)
        if seen is not None:
            pending.append(seen)
        publish_observations()

    def publish_observations():
        """Publish the observations whose latency is over (to within a sample's period)."""
        frame = observer.cfg.frame
        while pending and pending[0].publish_at <= time.time() + 1e-4:
            seen = pending.popleft()
            stamp = Time(seconds=seen.stamp).to_msg()
            msg = PointStamped()
            msg.header.stamp, msg.header.frame_id = stamp, frame
            msg.point = xy_to_point(seen.marker)
            observed.publish(msg)
            if seen.platform is not None:
                observed_platform.publish(planar_pose(stamp, frame, *seen.platform))

    link = child_link(args.ipc_fd, on_message=sample, on_lost=lambda why: done.set(),
                      timeout=2.0, name='cdpc-plant')
    node.create_subscription(Float64, 'cdpc/payload_mass',
                             lambda m: link.send('payload_mass', float(m.data)), LATCHED_QOS)

    def steady(req, res):
        try:
            swing, rate = link.request('steady', timeout=10.0)
        except (ConnectionError, RuntimeError) as err:
            res.success, res.message = False, f'the simulated crane did not answer: {err}'
            return res
        res.success = True
        res.message = (f'payload steadied: swing {math.degrees(swing):.3f} deg, '
                       f'{math.degrees(rate):.3f} deg/s taken away')
        return res

    node.create_service(Trigger, 'cdpc_plant/steady_payload', steady)

    def timing(req, res):
        try:
            report = link.request('timing', timeout=5.0)
        except (ConnectionError, RuntimeError) as err:
            res.success, res.message = False, f'the simulated crane did not answer: {err}'
            return res
        res.success, res.message = True, json.dumps(report)
        return res

    node.create_service(Trigger, 'cdpc_plant/timing', timing)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not done.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        link.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
