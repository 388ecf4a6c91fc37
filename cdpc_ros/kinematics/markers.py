# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""RViz markers of the crane (visualization_msgs/MarkerArray) in the base frame.

Frame, cables, platform, hoist line and payload of a commanded pose; the kinematics node builds
them in its control loop's idle time, one marker per slice (:func:`marker_steps`).
"""

from geometry_msgs.msg import Point
import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from cdpc_ros.timing.loop import run_to_end
from cdpc_ros.model import geometry as geo

#: (id, type, colour, line width) of each marker; ids are stable for RViz.
FRAME, CABLES, PLATFORM, HOIST, PAYLOAD = range(5)


def _marker(mid, kind, points, rgb, scale, frame, stamp):
    m = Marker(id=mid, type=kind, action=Marker.ADD, ns='cdpc')
    m.header.frame_id, m.header.stamp = frame, stamp
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = scale
    m.color.r, m.color.g, m.color.b, m.color.a = (*rgb, 1.0)
    m.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in points]
    return m


def marker_steps(crane, ik, frame, stamp):
    """Build the MarkerArray of a pose (an IKSolution) in slices: a generator returning it."""
    rot = geo.rotation(ik.theta)
    anchors = [ik.p + rot @ b for b in crane.b]
    hoist = geo.hoist_point(crane, ik.p, ik.theta)
    payload = hoist - np.array([0.0, ik.hoist_length])
    lo, hi = crane.frame_x
    top = float(np.max(crane.a[:, 1]))
    specs = [
        (FRAME, Marker.LINE_STRIP, [(lo, 0.0), (lo, top), (hi, top), (hi, 0.0)],
         (0.5, 0.5, 0.5), 0.02),
        (CABLES, Marker.LINE_LIST, [pt for i in range(3) for pt in (crane.a[i], anchors[i])],
         (0.9, 0.6, 0.1), 0.01),
        (PLATFORM, Marker.LINE_STRIP, [*anchors, ik.p + rot @ crane.c, anchors[0]],
         (0.2, 0.4, 0.9), 0.015),
        (HOIST, Marker.LINE_LIST, [hoist, payload], (0.1, 0.1, 0.1), 0.01),
        (PAYLOAD, Marker.SPHERE, [], (0.8, 0.1, 0.1), 0.08),
    ]
    arr = MarkerArray()
    for spec in specs:
        arr.markers.append(_marker(*spec, frame, stamp))
        yield
    arr.markers[-1].pose.position = Point(x=float(payload[0]), y=float(payload[1]), z=0.0)
    return arr


def crane_markers(crane, ik, frame, stamp):
    """Build the MarkerArray of a pose at once (see marker_steps)."""
    return run_to_end(marker_steps(crane, ik, frame, stamp))
