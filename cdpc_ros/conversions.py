# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Messages <-> numpy for the cdpc nodes."""

import math

from geometry_msgs.msg import Point, PoseStamped
import numpy as np
from sensor_msgs.msg import JointState

CABLE_NAMES = ('cable_1', 'cable_2', 'cable_3')
WINCH_NAMES = ('winch_1', 'winch_2', 'winch_3')


def point_to_xy(point):
    """geometry_msgs/Point -> ndarray (2,) of x, y (z ignored)."""
    return np.array([point.x, point.y], dtype=float)


def xy_to_point(xy):
    """Array-like (x, y) -> geometry_msgs/Point with z = 0."""
    return Point(x=float(xy[0]), y=float(xy[1]), z=0.0)


def joint_state(stamp, names, position, velocity=None, effort=None):
    """Build a sensor_msgs/JointState from arrays."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [] if velocity is None else [float(v) for v in velocity]
    msg.effort = [] if effort is None else [float(v) for v in effort]
    return msg


def joint_positions(msg, names):
    """Positions of a JointState in the order of names.

    Raises
    ------
    ValueError
        If a name is missing or a value is not finite.
    """
    index = {n: i for i, n in enumerate(msg.name)}
    try:
        out = np.array([msg.position[index[n]] for n in names], dtype=float)
    except (KeyError, IndexError):
        raise ValueError(f'joint state lacks one of {list(names)}: has {list(msg.name)}') from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f'joint state has non-finite positions {out.tolist()}')
    return out


def planar_pose(stamp, frame_id, p, theta):
    """Build the platform PoseStamped: position (p_x, p_y, 0), rotation theta about z."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position = xy_to_point(p)
    msg.pose.orientation.z = math.sin(theta / 2)
    msg.pose.orientation.w = math.cos(theta / 2)
    return msg


def pose_theta(pose):
    """Rotation about z of a geometry_msgs/Pose (planar: x, y of the quaternion are zero)."""
    return 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
