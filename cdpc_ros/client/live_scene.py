# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""What the live view shows, without ROS or a server: the crane's scene and its plotted values.

:class:`CraneView` keeps the newest value of each crane topic (fed by cdpc_ros.client.live, or
by a bag for a picture) and builds from it the scene (the frame, the static workspace's outline,
the cables, the platform, the hoist line, the payload, the commanded payload and the plant's) as
plain data: :meth:`CraneView.scene` returns entities of lines and spheres in the ``world`` frame
(REP 103, z up; the crane's planar point (x, y) is world (x, 0, y), as cdpc_ros.ros.frames
turns ``cdpc_base``), and :meth:`CraneView.values` the tensions, winch angles, sway and motion
status. The live process turns them into Foxglove messages; :func:`render` draws them.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from cdpc_ros.model import geometry as geo
from cdpc_ros.model import workspace as ws

#: RGBA of each entity.
COLOURS = {'frame': (0.55, 0.55, 0.55, 1.0), 'workspace': (0.35, 0.6, 0.9, 0.8),
           'cables': (0.95, 0.6, 0.1, 1.0), 'platform': (0.2, 0.4, 0.9, 1.0),
           'hoist': (0.1, 0.1, 0.1, 1.0), 'payload': (0.85, 0.1, 0.1, 1.0),
           'target': (0.1, 0.75, 0.2, 0.6), 'plant_payload': (0.6, 0.1, 0.8, 0.9)}
#: The legend of a rendered scene.
LABELS = {'frame': 'frame', 'workspace': 'static workspace, upper boundary of P (eq. 45)',
          'cables': 'cables', 'platform': 'platform', 'hoist': 'hoist line',
          'payload': 'payload as commanded', 'estimate': 'payload from the measured winches',
          'plant_payload': 'payload (plant)'}
#: Sphere diameters (m).
PAYLOAD_SIZE, MARK_SIZE = 0.08, 0.05


def to_world(xy):
    """Crane-plane points (..., 2) in ``cdpc_base`` -> world points (..., 3): (x, 0, y)."""
    xy = np.asarray(xy, dtype=float)
    return np.stack([xy[..., 0], np.zeros(xy.shape[:-1]), xy[..., 1]], -1)


@dataclass
class Entity:
    """One scene entity: ``lines`` (list of (kind, points (k, 3))) and ``spheres`` (centre, d)."""

    id: str
    colour: tuple
    lines: list = field(default_factory=list)
    spheres: list = field(default_factory=list)


@dataclass
class CraneView:
    """The newest state of the crane as its topics tell it (see the module docstring).

    Attributes set by the feeder (None until heard): ``pose`` (p (2,), theta) commanded,
    ``payload`` the commanded payload point (2,), ``estimate`` the payload from the measured
    winch angles, ``plant_pose`` and ``plant_payload`` the plant's truth, ``tensions`` (3,) N,
    ``winch_angles`` (3,) rad, ``status`` (state, detail, progress), ``payload_mass`` kg.
    """

    crane: object
    pose: tuple = None
    payload: np.ndarray = None
    estimate: np.ndarray = None
    plant_pose: tuple = None
    plant_payload: np.ndarray = None
    tensions: np.ndarray = None
    winch_angles: np.ndarray = None
    status: tuple = None
    payload_mass: float = 0.0
    _outline: dict = field(default_factory=dict, repr=False)

    def outline(self, payload_mass):
        """Return the static workspace's upper boundary for a payload (eq. 45: min(y_12, y_3)).

        Points of the platform reference point P, shape (k, 2) in ``cdpc_base`` (m).
        """
        key = round(float(payload_mass), 3)
        if key not in self._outline:
            try:
                x, y12, y3 = ws.boundary_curves(self.crane, self.crane.mass + key)
                pts = np.stack([x, np.minimum(y12, y3)], -1)
                self._outline[key] = pts[np.isfinite(pts).all(axis=1)]
            except ValueError:          # too heavy for the frame: no workspace
                self._outline[key] = np.zeros((0, 2))
        return self._outline[key]

    def scene(self):
        """Build what the view shows: a list of :class:`Entity`."""
        c = self.crane
        lo, hi = c.frame_x
        top = float(np.max(c.a[:, 1]))
        frame = [(lo, 0.0), (lo, top), (hi, top), (hi, 0.0)]
        out = [Entity('frame', COLOURS['frame'], lines=[('strip', to_world(frame))])]
        outline = self.outline(self.payload_mass)
        if len(outline) > 1:
            out.append(Entity('workspace', COLOURS['workspace'],
                              lines=[('strip', to_world(outline))]))
        if self.pose is not None:
            p, theta = np.asarray(self.pose[0], float), float(self.pose[1])
            rot = geo.rotation(theta)
            anchors = np.array([p + rot @ b for b in c.b])
            cables = np.array([pt for i in range(3) for pt in (c.a[i], anchors[i])])
            hoist = geo.hoist_point(c, p, theta)
            out.append(Entity('cables', COLOURS['cables'], lines=[('list', to_world(cables))]))
            out.append(Entity('platform', COLOURS['platform'], lines=[
                ('loop', to_world([*anchors, p + rot @ c.c]))]))
            if self.payload is not None:
                out.append(Entity('hoist', COLOURS['hoist'],
                                  lines=[('list', to_world([hoist, self.payload]))]))
        if self.payload is not None:
            out.append(Entity('payload', COLOURS['payload'],
                              spheres=[(to_world(self.payload), PAYLOAD_SIZE)]))
        if self.estimate is not None:
            out.append(Entity('estimate', COLOURS['target'],
                              spheres=[(to_world(self.estimate), MARK_SIZE)]))
        if self.plant_payload is not None:
            out.append(Entity('plant_payload', COLOURS['plant_payload'],
                              spheres=[(to_world(self.plant_payload), MARK_SIZE)]))
        return out

    def sway(self):
        """Return the plant's payload swing: (angle rad, offset m) from below its hoist point.

        The angle of the rope from the vertical, positive when the payload is on the +x side;
        None without the plant's platform and payload.
        """
        if self.plant_pose is None or self.plant_payload is None:
            return None
        hoist = geo.hoist_point(self.crane, self.plant_pose[0], self.plant_pose[1])
        d = np.asarray(self.plant_payload, float) - hoist
        return math.atan2(d[0], -d[1]), float(d[0])

    def values(self):
        """Return the plotted channels' messages: {name: dict}, those known so far."""
        out = {}
        if self.tensions is not None:
            out['tensions'] = {f'cable_{i + 1}': float(v) for i, v in enumerate(self.tensions)}
        if self.winch_angles is not None:
            out['winch_angles'] = {f'winch_{i + 1}': float(v)
                                   for i, v in enumerate(self.winch_angles)}
        if self.pose is not None:
            out['inclination'] = {'commanded_deg': math.degrees(float(self.pose[1]))}
            if self.plant_pose is not None:
                out['inclination']['plant_deg'] = math.degrees(float(self.plant_pose[1]))
        swing = self.sway()
        if swing is not None:
            out['sway'] = {'angle_deg': math.degrees(swing[0]), 'offset_mm': 1e3 * swing[1]}
        if self.status is not None:
            out['motion_status'] = {'state': self.status[0], 'detail': self.status[1],
                                    'progress': float(self.status[2])}
        return out


#: The JSON schema of each plotted channel (properties: every key of CraneView.values' dicts;
#: all required but those of OPTIONAL, which only the simulated plant gives).
SCHEMAS = {
    'tensions': {'cable_1': 'number', 'cable_2': 'number', 'cable_3': 'number'},
    'winch_angles': {'winch_1': 'number', 'winch_2': 'number', 'winch_3': 'number'},
    'inclination': {'commanded_deg': 'number', 'plant_deg': 'number'},
    'sway': {'angle_deg': 'number', 'offset_mm': 'number'},
    'motion_status': {'state': 'string', 'detail': 'string', 'progress': 'number'},
}


OPTIONAL = {'plant_deg'}


def json_schema(name):
    """Return the JSON schema (dict) of a plotted channel."""
    props = {k: {'type': t} for k, t in SCHEMAS[name].items()}
    return {'type': 'object', 'title': f'cdpc.{name}', 'properties': props,
            'required': [k for k in props if k not in OPTIONAL]}


def render(view, path, title=''):
    """Draw a view's scene (matplotlib, the world's x-z plane) into a PNG; return the path."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    for e in view.scene():
        label = LABELS.get(e.id)
        for kind, pts in e.lines:
            if kind == 'list':
                for a, b in zip(pts[0::2], pts[1::2]):
                    ax.plot([a[0], b[0]], [a[2], b[2]], color=e.colour, lw=2, label=label)
                    label = None
            else:
                pts = np.vstack([pts, pts[:1]]) if kind == 'loop' else pts
                ax.plot(pts[:, 0], pts[:, 2], color=e.colour, lw=2, label=label,
                        ls='--' if e.id == 'workspace' else '-')
        for centre, size in e.spheres:
            ax.plot(centre[0], centre[2], 'o', color=e.colour, label=label,
                    ms=10 if e.id == 'payload' else 6)
    ax.legend(loc='center left', bbox_to_anchor=(1.02, 0.5), fontsize=8)
    ax.set_aspect('equal')
    ax.set_xlabel('world x (m)')
    ax.set_ylabel('world z (m)')
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
