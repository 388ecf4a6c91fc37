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


def stamp_msg(seconds):
    """Return the builtin_interfaces/Time of a time in seconds (time.time()), to the ns."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(round(float(seconds) * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_seconds(stamp):
    """Return the seconds of a builtin_interfaces/Time (the inverse of :func:`stamp_msg`)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def joint_state(stamp, names, position, velocity=None, effort=None):
    """Build a sensor_msgs/JointState from arrays."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [] if velocity is None else [float(v) for v in velocity]
    msg.effort = [] if effort is None else [float(v) for v in effort]
    return msg


def _index(msg, names):
    """{name: index} of a JointState, checked against the names it must hold."""
    got = list(msg.name)
    if len(set(got)) != len(got):
        dup = sorted({n for n in got if got.count(n) > 1})
        raise ValueError(f'joint state names {dup} more than once: each joint once')
    if len(msg.position) != len(got):
        raise ValueError(f'joint state has {len(got)} names but {len(msg.position)} positions: '
                         'one position per name')
    missing = [n for n in names if n not in got]
    if missing:
        raise ValueError(f'joint state lacks {missing}: expected {list(names)}, has {got}')
    return {n: i for i, n in enumerate(got)}


def joint_positions(msg, names):
    """Positions of a JointState in the order of names.

    Raises
    ------
    ValueError
        If a name is missing or repeated, the positions do not match the names, or a value is
        not finite; the message says which.
    """
    index = _index(msg, names)
    out = np.array([msg.position[index[n]] for n in names], dtype=float)
    if not np.all(np.isfinite(out)):
        raise ValueError(f'joint state has non-finite positions {out.tolist()}')
    return out


def joint_command(msg, names):
    """Positions and velocities of a command JointState; velocities None when it has none.

    Raises
    ------
    ValueError
        As :func:`joint_positions`, and for velocities that are not one finite number per name.
    """
    q = joint_positions(msg, names)
    if not len(msg.velocity):
        return q, None
    if len(msg.velocity) != len(msg.name):
        raise ValueError(f'joint state has {len(msg.name)} names but {len(msg.velocity)} '
                         'velocities: none, or one per name')
    index = {n: i for i, n in enumerate(msg.name)}
    qd = np.array([msg.velocity[index[n]] for n in names], dtype=float)
    if not np.all(np.isfinite(qd)):
        raise ValueError(f'joint state has non-finite velocities {qd.tolist()}')
    return q, qd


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


def trajectory_arrays(msg):
    """Return the arrays of a trajectory_msgs/JointTrajectory.

    (joint names, times s, positions rad (n, k), velocities rad/s (n, k), start s); start 0
    when its header stamp is zero.

    Raises
    ------
    ValueError
        If a point lacks positions or velocities for every joint.
    """
    names = list(msg.joint_names)
    k = len(names)
    t, q, qd = [], [], []
    for i, p in enumerate(msg.points):
        if len(p.positions) != k or len(p.velocities) != k:
            raise ValueError(f'point {i} has {len(p.positions)} positions and '
                             f'{len(p.velocities)} velocities for {k} joints: each point needs '
                             'both for every joint')
        t.append(p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec)
        q.append(list(p.positions))
        qd.append(list(p.velocities))
    return (names, np.array(t, dtype=float), np.array(q, dtype=float).reshape(-1, k),
            np.array(qd, dtype=float).reshape(-1, k), stamp_seconds(msg.header.stamp))


def joint_trajectory(stamp, names, t, q, qd):
    """Build a trajectory_msgs/JointTrajectory of times s, positions rad and velocities rad/s."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp = stamp
    for ti, qi, vi in zip(t, q, qd):
        sec, nanosec = divmod(int(round(float(ti) * 1e9)), 1_000_000_000)
        msg.points.append(JointTrajectoryPoint(
            positions=[float(x) for x in qi], velocities=[float(x) for x in vi],
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg
