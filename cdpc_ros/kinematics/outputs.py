# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the kinematics node publishes: commands, monitors, status, markers, diagnostics."""

import time

from cdpc_interfaces.msg import MotionStatus
from geometry_msgs.msg import PointStamped
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from cdpc_ros.ros.conversions import (CABLE_NAMES, joint_state, planar_pose, stamp_msg,
                                      WINCH_NAMES, xy_to_point)
from cdpc_ros.model import geometry as geo
from cdpc_ros.ros import frames
from cdpc_ros.ros.diagnostics import Diagnostics
from cdpc_ros.ros.qos import CONTROL_QOS, HEARTBEAT_QOS, LATCHED_QOS


class KinematicsOutputs:
    """The kinematics node's publishers, and how each message is built."""

    def __init__(self, node, crane, frame):
        self.node, self.crane, self.frame = node, crane, frame
        pub = node.create_publisher
        self.cmd = pub(JointState, 'cdpc/motor_commands_planned', CONTROL_QOS)
        self.heartbeat = pub(Header, 'cdpc/planner_alive', HEARTBEAT_QOS)
        self.lengths = pub(JointState, 'cdpc/cable_lengths', CONTROL_QOS)
        self.pose = pub(type(planar_pose(node.get_clock().now().to_msg(), '', (0, 0), 0.0)),
                        'cdpc/platform_pose', CONTROL_QOS)
        self.estimate = pub(PointStamped, 'cdpc/payload_estimate', CONTROL_QOS)
        self.target = pub(PointStamped, 'cdpc/payload_target', CONTROL_QOS)
        self.mass = pub(Float64, 'cdpc/payload_mass', LATCHED_QOS)
        self.status = pub(MotionStatus, 'cdpc/motion_status', LATCHED_QOS)
        self.markers = pub(MarkerArray, 'cdpc/markers', LATCHED_QOS)
        self.diagnostics = Diagnostics(node)
        self.tf = pub(TFMessage, '/tf', frames.TF_QOS)
        self.tf_static = pub(TFMessage, '/tf_static', frames.TF_STATIC_QOS)
        self.tf_static.publish(frames.static_frames(crane, self.stamp(), frame))
        self._mass = None
        self._status = None
        self._status_time = 0.0
        self._lengths = (0.0, None)

    def stamp(self):
        """Return now as a message stamp."""
        return self.node.get_clock().now().to_msg()

    def planned(self, q, qd, payload_mass, stamp=None):
        """Publish the commanded winch angles and the payload mass (latched, on change).

        The winch angles go out every cycle: the trajectory's sample the bridge plays, or the
        held pose.
        ``stamp`` (s, time.time()) is the time the sample is for, by default now.
        """
        msg_stamp = self.stamp() if stamp is None else stamp_msg(stamp)
        self.cmd.publish(joint_state(msg_stamp, WINCH_NAMES, q, qd))
        if payload_mass != self._mass:
            self._mass = payload_mass
            self.mass.publish(Float64(data=float(payload_mass)))

    def alive(self, name):
        """Publish the planner's heartbeat (cdpc/planner_alive, frame_id the node's name)."""
        self.heartbeat.publish(Header(stamp=self.stamp(), frame_id=name))

    def monitors(self, ik, estimate):
        """Publish cable lengths, platform pose, payload target and estimate (N-th cycles)."""
        stamp = self.stamp()
        now = time.monotonic()
        last_t, last = self._lengths
        ld = (ik.lengths - last) / (now - last_t) if last is not None and now > last_t \
            else np.zeros(3)
        self._lengths = (now, ik.lengths)
        self.lengths.publish(joint_state(stamp, CABLE_NAMES, ik.lengths, ld))
        self.pose.publish(planar_pose(stamp, self.frame, ik.p, ik.theta))
        target = geo.end_effector(self.crane, ik.p, ik.theta, ik.hoist_length)
        self.target.publish(self._point(stamp, target))
        if estimate is not None:
            self.estimate.publish(self._point(stamp, estimate))
        self.tf.publish(TFMessage(transforms=frames.moving_frames(stamp, ik.p, ik.theta, target,
                                                                  frames.COMMANDED, self.frame)))

    def measured(self, fk):
        """Publish the forward model of the measured winch angles on /tf (``measured/``)."""
        self.tf.publish(TFMessage(transforms=frames.moving_frames(
            self.stamp(), fk.p, fk.theta, fk.end_effector, frames.MEASURED, self.frame)))

    def _point(self, stamp, xy):
        msg = PointStamped()
        msg.header.stamp, msg.header.frame_id = stamp, self.frame
        msg.point = xy_to_point(xy)
        return msg

    def motion_status(self, ctl, force=False):
        """cdpc/motion_status on a change, and at 10 Hz while a goal runs."""
        now = time.monotonic()
        key = (ctl.state, ctl.detail, ctl.goal if ctl.plan is not None else '')
        moving = ctl.plan is not None
        if not force and key == self._status and (not moving or now - self._status_time < 0.1):
            return
        self._status, self._status_time = key, now
        msg = MotionStatus(state=ctl.state.value, detail=ctl.detail,
                           progress=float(ctl.progress), goal=key[2])
        msg.header.stamp = self.stamp()
        self.status.publish(msg)

    def report(self, values, level, message):
        """Publish the motion's status on /diagnostics."""
        self.diagnostics.publish([('motion', level, message, values)])
