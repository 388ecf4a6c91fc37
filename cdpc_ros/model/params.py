# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Crane parameters: one validated, immutable description of a CDPC.

The parameter names are those of ``config/crane.yaml`` (dotted ROS parameter names such as
``geometry.exit_points``); :func:`load_yaml` reads such a file and
:meth:`CraneParams.from_parameters` builds the crane from a flat ``{dotted name: value}`` dict,
which is what the nodes pass.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
import math

import numpy as np

#: Gravity acceleration used by the paper (m/s^2), ``g`` of eq. 4.
GRAVITY = 9.81

#: Every parameter of a crane, with its expected length (None for scalars) and a short doc.
PARAMETERS = {
    'geometry.exit_points': (6, 'A_1, A_2, A_3 in the base frame, [a1x, a1y, ..., a3y] (m)'),
    'geometry.anchor_points': (6, 'B_1, B_2, B_3 in the platform frame, [b1x, b1y, ...] (m)'),
    'geometry.loop_drum_radius': (None, 'radius r_p of the loop drum D_p (m)'),
    'geometry.center_of_mass': (2, 'platform centre of mass c in the platform frame (m)'),
    'geometry.hoist_drum_radius': (None, 'radius r_h of the hoist drum D_h (m)'),
    'geometry.gear_radii': (2, 'gear radii r_g1, r_g2 of eq. 71 (m)'),
    'geometry.gear_ratio': (None, 'reduction from the loop drum to the hoist drum (-)'),
    'geometry.hoist_zero_length': (None, 'hoist length h_l at zero drum angle (m)'),
    'geometry.hoist_point': (2, 'hoist point H in the platform frame (m); empty: eq. 71, '
                                'c + [r_h, -(r_g1 + r_g2)]'),
    'platform.mass': (None, 'platform mass m (kg)'),
    'payload.max_mass': (None, 'largest payload mass (kg)'),
    'cables.t_min': (None, 'smallest admissible cable tension (N)'),
    'cables.t_max': (None, 'largest admissible cable tension (N)'),
    'cables.stiffness': (3, 'cable stiffness k_1, k_2, k_3 of eq. 17 (N/m)'),
    'winches.drum_radius': (3, 'winch drum radii r_w1, r_w2, r_w3: cable paid out per radian '
                               '(m)'),
    'winches.max_velocity': (None, 'largest winch angular velocity (rad/s)'),
    'winches.max_acceleration': (None, 'largest winch angular acceleration (rad/s^2)'),
    'winches.min_angle': (None, 'smallest winch angle (rad)'),
    'winches.max_angle': (None, 'largest winch angle (rad)'),
}


#: Parameters that may be left out or empty (their default is a construction of the others).
OPTIONAL = {'geometry.hoist_point'}
#: Per-winch parameters that accept one value for all three winches.
PER_WINCH = {'winches.drum_radius'}


def _vector(params, name):
    length, _ = PARAMETERS[name]
    if name in OPTIONAL and np.size(params.get(name, [])) == 0:
        return None
    try:
        value = np.asarray(params[name], dtype=float)
    except KeyError:
        raise ValueError(f'missing crane parameter {name!r}') from None
    except (TypeError, ValueError):
        raise ValueError(
            f'crane parameter {name!r} must be numeric, got {params[name]!r}') from None
    if name in PER_WINCH and value.ndim == 0:
        value = np.full(3, float(value))
    if length is None:
        if value.ndim != 0:
            raise ValueError(f'crane parameter {name!r} must be a number, got {params[name]!r}')
    elif value.shape != (length,):
        raise ValueError(
            f'crane parameter {name!r} must have {length} values, got {np.size(value)}')
    if not np.all(np.isfinite(value)):
        raise ValueError(f'crane parameter {name!r} must be finite, got {params[name]!r}')
    return value


#: How far the loop strands' exit points may be from 2 r_p apart, as a fraction of 2 r_p: the
#: model takes the strands as nearly parallel (eq. 57).
LOOP_SPACING_TOLERANCE = 0.25


@dataclass(frozen=True)
class CraneParams:
    """Geometry, masses and limits of one cable-driven parallel crane.

    Attributes
    ----------
    a : ndarray, shape (3, 2)
        Cable exit points A_i in the base frame (m).
    b : ndarray, shape (3, 2)
        Cable anchor points B_i in the platform frame (m). B_1, B_2 are where the loop strands
        leave the drum D_p: ``b2 - b1 = [2 r_p, 0]`` (strand 1 on the left of the drum).
    r_p, r_h : float
        Loop drum and hoist drum radii (m).
    c : ndarray, shape (2,)
        Platform centre of mass in the platform frame (m).
    h : ndarray, shape (2,)
        Hoist point H in the platform frame (m): ``hoist_point`` where given, else eq. 71's
        construction ``c + [r_h, -(r_g1 + r_g2)]``.
    hoist_point : ndarray, shape (2,), or None
        H as given (``geometry.hoist_point``), None for eq. 71's construction.
    gear_ratio : float
        Loop drum angle per hoist drum angle (-).
    hoist_zero_length : float
        Hoist length at zero drum angle (m).
    mass, max_payload : float
        Platform mass and largest payload mass (kg).
    t_min, t_max : float
        Admissible cable tensions (N).
    k : ndarray, shape (3,)
        Cable stiffness (N/m), eq. 17.
    winch_radius : ndarray, shape (3,)
        Winch drum radius of each cable's winch (m): cable paid out per radian.
    winch_max_velocity, winch_max_acceleration, winch_min_angle, winch_max_angle
        Winch limits (rad/s, rad/s^2, rad), the same for the three winches.
    """

    a: np.ndarray
    b: np.ndarray
    r_p: float
    c: np.ndarray
    r_h: float
    gear_radii: np.ndarray
    gear_ratio: float
    hoist_zero_length: float
    mass: float
    max_payload: float
    t_min: float
    t_max: float
    k: np.ndarray
    winch_radius: np.ndarray
    winch_max_velocity: float
    winch_max_acceleration: float
    winch_min_angle: float
    winch_max_angle: float
    hoist_point: np.ndarray | None = None
    h: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.hoist_point is None:
            hoist = self.c + np.array([self.r_h, -float(np.sum(self.gear_radii))])  # eq. 71
        else:
            hoist = np.array(self.hoist_point, dtype=float)
        object.__setattr__(self, 'h', hoist)
        radius = np.broadcast_to(np.asarray(self.winch_radius, dtype=float), (3,)).copy()
        object.__setattr__(self, 'winch_radius', radius)
        for arr in (self.a, self.b, self.c, self.h, self.k, self.gear_radii, self.winch_radius):
            arr.setflags(write=False)
        self._validate()

    @classmethod
    def from_parameters(cls, params: Mapping[str, object]) -> CraneParams:
        """Build a crane from a flat dict of dotted parameter names (see :data:`PARAMETERS`).

        Raises
        ------
        ValueError
            Naming the parameter that is missing, of the wrong length, or not physical.
        """
        v = {name: _vector(params, name) for name in PARAMETERS}
        return cls(
            a=v['geometry.exit_points'].reshape(3, 2), b=v['geometry.anchor_points'].reshape(3, 2),
            r_p=float(v['geometry.loop_drum_radius']), c=v['geometry.center_of_mass'],
            r_h=float(v['geometry.hoist_drum_radius']), gear_radii=v['geometry.gear_radii'],
            gear_ratio=float(v['geometry.gear_ratio']),
            hoist_zero_length=float(v['geometry.hoist_zero_length']),
            mass=float(v['platform.mass']), max_payload=float(v['payload.max_mass']),
            t_min=float(v['cables.t_min']), t_max=float(v['cables.t_max']),
            k=v['cables.stiffness'], winch_radius=v['winches.drum_radius'],
            winch_max_velocity=float(v['winches.max_velocity']),
            winch_max_acceleration=float(v['winches.max_acceleration']),
            winch_min_angle=float(v['winches.min_angle']),
            winch_max_angle=float(v['winches.max_angle']),
            hoist_point=v['geometry.hoist_point'])

    def to_parameters(self) -> dict[str, object]:
        """Return the flat ``{dotted name: value}`` dict that :meth:`from_parameters` reads."""
        return {
            'geometry.exit_points': self.a.ravel().tolist(),
            'geometry.anchor_points': self.b.ravel().tolist(),
            'geometry.loop_drum_radius': self.r_p, 'geometry.center_of_mass': self.c.tolist(),
            'geometry.hoist_drum_radius': self.r_h,
            'geometry.gear_radii': self.gear_radii.tolist(),
            'geometry.gear_ratio': self.gear_ratio,
            'geometry.hoist_zero_length': self.hoist_zero_length,
            'platform.mass': self.mass, 'payload.max_mass': self.max_payload,
            'cables.t_min': self.t_min, 'cables.t_max': self.t_max,
            'geometry.hoist_point': [] if self.hoist_point is None else self.h.tolist(),
            'cables.stiffness': self.k.tolist(),
            'winches.drum_radius': self.winch_radius.tolist(),
            'winches.max_velocity': self.winch_max_velocity,
            'winches.max_acceleration': self.winch_max_acceleration,
            'winches.min_angle': self.winch_min_angle, 'winches.max_angle': self.winch_max_angle,
        }

    def replace(self, **dotted: object) -> CraneParams:
        """Return a copy with some parameters changed, given by dotted name with '.' as '__'."""
        params = self.to_parameters()
        for key, value in dotted.items():
            name = key.replace('__', '.')
            if name not in PARAMETERS:
                raise ValueError(f'unknown crane parameter {name!r}')
            params[name] = value
        return CraneParams.from_parameters(params)

    def _validate(self):
        def positive(name, value):
            if not value > 0:
                raise ValueError(f'crane parameter {name!r} must be > 0, got {value}')

        positive('geometry.loop_drum_radius', self.r_p)
        positive('geometry.hoist_drum_radius', self.r_h)
        positive('geometry.gear_ratio', self.gear_ratio)
        positive('platform.mass', self.mass)
        if np.any(self.winch_radius <= 0):
            raise ValueError(f"crane parameter 'winches.drum_radius' must be > 0, "
                             f'got {self.winch_radius.tolist()}')
        positive('winches.max_velocity', self.winch_max_velocity)
        positive('winches.max_acceleration', self.winch_max_acceleration)
        if np.any(self.gear_radii <= 0):
            raise ValueError(f"crane parameter 'geometry.gear_radii' must be > 0, "
                             f'got {self.gear_radii.tolist()}')
        if np.any(self.k <= 0):
            raise ValueError(
                f"crane parameter 'cables.stiffness' must be > 0, got {self.k.tolist()}")
        if self.max_payload < 0:
            raise ValueError(
                f"crane parameter 'payload.max_mass' must be >= 0, got {self.max_payload}")
        if self.t_min < 0:
            raise ValueError(f"crane parameter 'cables.t_min' must be >= 0, got {self.t_min}")
        if not self.t_min < self.t_max:
            raise ValueError(f"crane parameters 'cables.t_min' ({self.t_min}) must be smaller "
                             f"than 'cables.t_max' ({self.t_max})")
        if not self.winch_min_angle < self.winch_max_angle:
            raise ValueError("crane parameter 'winches.min_angle' must be smaller than "
                             "'winches.max_angle'")
        for i in range(3):
            for j in range(i + 1, 3):
                if np.linalg.norm(self.a[i] - self.a[j]) < 1e-6:
                    raise ValueError(f"crane parameter 'geometry.exit_points': A_{i + 1} and "
                                     f'A_{j + 1} coincide')
        if min(np.linalg.norm(self.b[2] - self.b[j]) for j in (0, 1)) < 1e-6:
            raise ValueError("crane parameter 'geometry.anchor_points': B_3 coincides with a loop "
                             'anchor point')
        loop = self.b[1] - self.b[0]
        if abs(loop[0] - 2 * self.r_p) > 1e-6 or abs(loop[1]) > 1e-6:
            raise ValueError(
                "crane parameters 'geometry.anchor_points' and 'geometry.loop_drum_radius': the "
                'loop strands leave the drum at B_1, B_2 = B_1 + [2 r_p, 0]; got B_2 - B_1 = '
                f'{loop.tolist()} with r_p = {self.r_p}')
        check_geometry(self)     # the rules of the model's geometry (docs/model.md)

    @cached_property
    def scalars(self) -> dict:
        """Plain-float copies of the geometry for the scalar kernels (computed once)."""
        return {
            'a': [tuple(map(float, ai)) for ai in self.a],
            'b': [tuple(map(float, bi)) for bi in self.b],
            'c': tuple(map(float, self.c)), 'h': tuple(map(float, self.h)),
            'k': tuple(map(float, self.k)),
            # a_1x, a_1y, b_1x, b_1y, ..., b_3y for the float kernels of statics
            'flat': tuple(float(v) for ai, bi in zip(self.a, self.b) for v in (*ai, *bi)),
            'frame_x': (float(self.a[:, 0].min()), float(self.a[:, 0].max())),
            'b_norm': tuple(float(np.hypot(*bi)) for bi in self.b),   # |b_i| (m)
        }

    @cached_property
    def tables(self) -> dict:
        """Per-crane cache of derived tables, filled by the model modules (e.g. the scan)."""
        return {}

    @property
    def frame_x(self) -> tuple[float, float]:
        """Horizontal extent of the frame (min, max of the exit points' x), m."""
        return float(self.a[:, 0].min()), float(self.a[:, 0].max())

    @property
    def loop_delta_t_per_kg(self) -> float:
        """Cable-loop tension difference per kg of hoisted payload, g r_h / (ratio r_p), N/kg."""
        return GRAVITY * self.r_h / (self.gear_ratio * self.r_p)


def check_geometry(crane: CraneParams) -> None:
    """Raise ValueError for the first geometric rule ``crane`` breaks (section 2, Fig. 2).

    - exit points ordered in x, A_1 < A_2 (the loop strands) < A_3, all above the floor (y > 0);
    - A_1 and A_2 2 r_p apart, within :data:`LOOP_SPACING_TOLERANCE` (the loop drum feeds them);
    - B_3 right of the loop drum, and the platform (B_12 to B_3) narrower than the frame (A_12
      to A_3): a platform wider than its frame cannot hang between its cables;
    - the centre of mass below P (c_y < 0: P is on the top edge), horizontally between B_1 and
      B_3, and closer to P than the exit points are to the floor;
    - the hoist point H below P (h_y < 0);
    - hoist_zero_length >= 0 (a length).
    """
    a, b, c, r_p = crane.a, crane.b, crane.c, crane.r_p
    if not a[0, 0] < a[1, 0] < a[2, 0]:
        raise ValueError("crane parameter 'geometry.exit_points' must be ordered in x: A_1 < A_2 "
                         f'(the loop strands) < A_3; got x = {a[:, 0].tolist()}')
    if not np.all(a[:, 1] > 0.0):
        raise ValueError("crane parameter 'geometry.exit_points' must lie above the floor "
                         f'(y > 0); got y = {a[:, 1].tolist()}')
    spacing = float(np.linalg.norm(a[1] - a[0]))
    if abs(spacing - 2.0 * r_p) > LOOP_SPACING_TOLERANCE * 2.0 * r_p:
        raise ValueError(
            "crane parameters 'geometry.exit_points' and 'geometry.loop_drum_radius': the loop "
            f'strands leave the drum 2 r_p = {2 * r_p:g} m apart, so A_1 and A_2 must be as far '
            f'apart within {LOOP_SPACING_TOLERANCE:.0%}; got {spacing:g} m')
    if not b[2, 0] > b[1, 0]:
        raise ValueError("crane parameter 'geometry.anchor_points': B_3 must be right of the "
                         f'loop drum (b_3x > b_2x); got x = {b[:, 0].tolist()}')
    l_p = float(b[2, 0] - 0.5 * (b[0, 0] + b[1, 0]))
    l_b = float(a[2, 0] - 0.5 * (a[0, 0] + a[1, 0]))
    if not l_p < l_b:
        raise ValueError(
            "crane parameters 'geometry.anchor_points' and 'geometry.exit_points': the platform "
            f'(l_p = {l_p:g} m from B_12 to B_3) must be narrower than the frame (l_b = {l_b:g} '
            'm from A_12 to A_3)')
    com = "crane parameter 'geometry.center_of_mass' must lie on the platform:"
    if not c[1] < 0.0:
        raise ValueError(f'{com} below P, which is on its top edge (c_y < 0); got {c.tolist()}')
    if not b[0, 0] <= c[0] <= b[2, 0]:
        raise ValueError(f'{com} between B_1 and B_3 in x ({b[0, 0]:g} .. {b[2, 0]:g} m); got '
                         f'{c.tolist()}')
    if not np.hypot(*c) < float(a[:, 1].min()):
        raise ValueError(f'{com} closer to P than the exit points are to the floor '
                         f'({float(a[:, 1].min()):g} m); got {c.tolist()}')
    if not crane.h[1] < 0.0:
        raise ValueError("crane parameter 'geometry.hoist_point' must lie below P, which is on "
                         f'the platform\'s top edge (h_y < 0); got {crane.h.tolist()}')
    if crane.hoist_zero_length < 0.0:
        raise ValueError("crane parameter 'geometry.hoist_zero_length' is a length (>= 0 m), "
                         f'got {crane.hoist_zero_length}')


def flatten_ros_parameters(tree: Mapping[str, object], prefix: str = '') -> dict[str, object]:
    """Flatten a nested ``ros__parameters`` dict into dotted names."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten_ros_parameters(value, name + '.'))
        else:
            flat[name] = value
    return flat


def load_yaml(path: str, node_name: str | None = None) -> CraneParams:
    """Read a crane from a ROS 2 parameter file (``/**: ros__parameters:`` or ``<node>: ...``).

    Parameters
    ----------
    path : str or path-like
        The YAML parameter file.
    node_name : str, optional
        Also merge the section of this node over the ``/**`` section.

    Returns
    -------
    CraneParams
    """
    import yaml

    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f) or {}
    params = {}
    for section in ('/**', node_name):
        if section and section in doc:
            params.update(flatten_ros_parameters(doc[section].get('ros__parameters', {})))
    crane_params = {k: v for k, v in params.items() if k in PARAMETERS}
    return CraneParams.from_parameters(crane_params)


def check_finite(name: str, value: float) -> float:
    """Raise a ValueError naming ``name`` unless ``value`` is a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(x):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return x


def check_mass(name: str, value: float, upper: float | None = None) -> float:
    """Raise a ValueError unless ``value`` is a finite mass >= 0 (and <= upper when given)."""
    x = check_finite(name, value)
    if x < 0:
        raise ValueError(f'{name} must be >= 0 kg, got {x}')
    if upper is not None and x > upper:
        raise ValueError(f'{name} {x} kg exceeds the rating of {upper} kg')
    return x
