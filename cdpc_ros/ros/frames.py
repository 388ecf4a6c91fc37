# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane's TF frames: /tf_static for the fixed points, /tf for the platform and the payload.

Frames (all right-handed, metres; docs/frames.md):

- ``world``: z up (REP 103). ``cdpc_base`` is the crane's planar frame of the paper (x to the
  right along the frame, y up, z towards the viewer), which every cdpc topic uses; it is
  ``world`` turned +90 deg about x (its y is world's z).
- fixed in ``cdpc_base`` (static): ``cdpc_exit_1..3``, the cable exit points A_i of eq. 1.
- moving (``/tf``), one tree per source, named by a prefix: ``''`` as commanded (the sample the
  bridge plays), ``measured/`` the forward model of the measured winch angles, ``sim/`` the
  simulated plant's truth. ``<prefix>cdpc_platform`` is the platform frame of eq. 2 (origin P,
  turned theta about z); ``<prefix>cdpc_payload`` is the payload point E (eq. 69), its axes those
  of ``cdpc_base`` (the payload hangs on its rope; its own rotation is not modelled).
- fixed on the commanded platform (static): ``cdpc_anchor_1..3`` (B_i, the cable anchors),
  ``cdpc_center_of_mass`` (C) and ``cdpc_hoist`` (H, eq. 70).
"""

import math

from geometry_msgs.msg import TransformStamped
import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from cdpc_ros.model import geometry as geo

WORLD, BASE, PLATFORM, PAYLOAD = 'world', 'cdpc_base', 'cdpc_platform', 'cdpc_payload'
#: The prefixes of the moving frames' trees.
COMMANDED, MEASURED, SIMULATED = '', 'measured/', 'sim/'

#: /tf as tf2_ros.TransformBroadcaster publishes it.
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: /tf_static as tf2_ros.StaticTransformBroadcaster publishes it: latched, all in one message.
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def transform(stamp, parent, child, xy=(0.0, 0.0), theta=0.0, quaternion=None):
    """Build a TransformStamped: ``child``'s origin at ``(x, y, 0)``, turned ``theta`` about z.

    ``quaternion`` (x, y, z, w) replaces the rotation about z when given.
    """
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, parent, child
    msg.transform.translation.x = float(xy[0])
    msg.transform.translation.y = float(xy[1])
    qx, qy, qz, qw = quaternion if quaternion is not None else \
        (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = float(qx), float(qy), float(qz), float(qw)
    return msg


def static_frames(crane, stamp, base=BASE):
    """Return the TFMessage of the fixed frames (``world`` to the exits, the platform's points).

    Parameters
    ----------
    crane : cdpc_ros.model.params.CraneParams
        Its ``a`` (3, 2), ``b`` (3, 2), ``c`` (2,) and ``h`` (2,), m.
    stamp : builtin_interfaces.msg.Time
    base : str
        The crane's planar frame (the nodes' ``frame_id``).
    """
    half = math.sqrt(0.5)
    out = [transform(stamp, WORLD, base, quaternion=(half, 0.0, 0.0, half))]
    out += [transform(stamp, base, f'cdpc_exit_{i + 1}', crane.a[i]) for i in range(3)]
    out += [transform(stamp, PLATFORM, f'cdpc_anchor_{i + 1}', crane.b[i]) for i in range(3)]
    out.append(transform(stamp, PLATFORM, 'cdpc_center_of_mass', crane.c))
    out.append(transform(stamp, PLATFORM, 'cdpc_hoist', crane.h))
    return TFMessage(transforms=out)


def moving_frames(stamp, p, theta, payload, tree=COMMANDED, base=BASE):
    """Return the TransformStamped of a platform pose and its payload, for /tf.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        When the pose was (commanded, measured or sampled).
    p : array_like, shape (2,)
        Platform reference point P in ``cdpc_base`` (m).
    theta : float
        Platform inclination about z (rad, counter-clockwise positive, eq. 2).
    payload : array_like, shape (2,)
        Payload point E in ``cdpc_base`` (m).
    tree : str
        COMMANDED, MEASURED or SIMULATED.
    base : str
        The crane's planar frame.

    Returns
    -------
    list of TransformStamped
        ``cdpc_base -> <tree>cdpc_platform`` and ``<tree>cdpc_platform -> <tree>cdpc_payload``
        (E in the platform frame, turned back by -theta so that its axes are the base's).
    """
    p = np.asarray(p, dtype=float)
    local = geo.to_frame((p[0], p[1], theta), payload)
    platform = tree + PLATFORM
    return [transform(stamp, base, platform, p, theta),
            transform(stamp, platform, tree + PAYLOAD, local, -theta)]


__all__ = ['BASE', 'COMMANDED', 'MEASURED', 'moving_frames', 'PAYLOAD', 'PLATFORM', 'SIMULATED',
           'static_frames', 'TF_QOS', 'TF_STATIC_QOS', 'transform', 'WORLD']
