# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The MuJoCo plant's parameters (crane.yaml read on its own) and its MJCF model."""

from dataclasses import dataclass

import numpy as np


#: Depth of the site S below the hoist point (m): longer than any hoist cable.
HOIST_DEPTH = 20.0


@dataclass(frozen=True)
class PlantConfig:
    """The crane as the plant sees it (SI units), from crane.yaml and drives.yaml.

    ``from_yaml`` reads the files; every field is the parameter of the same name there
    (``winch_radius``: winches.drum_radius, one per winch; ``hoist``: geometry.hoist_point,
    empty for eq. 71's construction), except ``mass_offset``: where the platform's mass really
    is, relative to the model's C (m, platform frame; C also places an eq. 71 hoist point H,
    which it does not move), for the study of model errors (scripts/sensitivity_table.py).
    """

    exit_points: tuple
    anchor_points: tuple
    loop_drum_radius: float
    center_of_mass: tuple
    hoist_drum_radius: float
    gear_radii: tuple
    gear_ratio: float
    hoist_zero_length: float
    platform_mass: float
    stiffness: tuple
    winch_radius: tuple
    platform_inertia: float = 0.06
    drum_inertia: float = 1e-5
    structural_damping: float = 0.02
    swing_damping: float = 0.0
    timestep: float = 0.00025
    min_payload_mass: float = 1e-6
    mass_offset: tuple = (0.0, 0.0)
    hoist: tuple = ()

    @classmethod
    def from_yaml(cls, crane_yaml, **overrides):
        """Read crane.yaml (its ``/**`` section) into a PlantConfig."""
        import yaml

        with open(crane_yaml, encoding='utf-8') as f:
            p = (yaml.safe_load(f) or {})['/**']['ros__parameters']
        g, dyn = p['geometry'], p.get('dynamics', {})
        values = dict(
            exit_points=tuple(g['exit_points']), anchor_points=tuple(g['anchor_points']),
            loop_drum_radius=g['loop_drum_radius'], center_of_mass=tuple(g['center_of_mass']),
            hoist_drum_radius=g['hoist_drum_radius'], gear_radii=tuple(g['gear_radii']),
            gear_ratio=g['gear_ratio'], hoist_zero_length=g['hoist_zero_length'],
            platform_mass=p['platform']['mass'], stiffness=tuple(p['cables']['stiffness']),
            winch_radius=p['winches']['drum_radius'], hoist=tuple(g.get('hoist_point') or ()),
            platform_inertia=dyn.get('platform_inertia', cls.platform_inertia),
            drum_inertia=dyn.get('drum_inertia', cls.drum_inertia),
            structural_damping=dyn.get('structural_damping', cls.structural_damping),
            swing_damping=dyn.get('swing_damping', cls.swing_damping))
        values.update(overrides)
        for k, v in values.items():
            try:
                values[k] = tuple(float(x) for x in v) if isinstance(v, (list, tuple)) else \
                    float(v)
            except (TypeError, ValueError):
                raise ValueError(f'plant parameter {k} must be numeric, got {v!r}') from None
            if not np.all(np.isfinite(values[k])):
                raise ValueError(f'plant parameter {k} must be finite, got {v!r}')
        radius = values['winch_radius']
        values['winch_radius'] = radius if isinstance(radius, tuple) else (radius,) * 3
        for k, n in (('winch_radius', 3), ('hoist', (0, 2))):
            if len(values[k]) not in (n if isinstance(n, tuple) else (n,)):
                raise ValueError(f'plant parameter {k} must have {n} values, got {values[k]}')
        return cls(**values)

    @property
    def hoist_point(self):
        """H in the platform frame (m): ``hoist``, else eq. 71: c + [r_h, -(r_g1 + r_g2)]."""
        if self.hoist:
            return tuple(self.hoist)
        cx, cy = self.center_of_mass
        return cx + self.hoist_drum_radius, cy - sum(self.gear_radii)

    @property
    def loop_ratio(self):
        """N r_p / r_h: metres of loop strand per metre of hoist cable."""
        return self.gear_ratio * self.loop_drum_radius / self.hoist_drum_radius

    def tendon_offsets(self):
        """Return what each cable tendon measures beyond the cable's effective length (m).

        Cable 1's branch S-E is D - h_l, its effective length has r_p phi = c (h0 - h_l): the
        difference is c (D - h0); cable 2's branch H-E is h_l against -c (h0 - h_l): c h0.
        """
        c = self.loop_ratio
        return (c * (HOIST_DEPTH - self.hoist_zero_length), c * self.hoist_zero_length, 0.0)


def mjcf(cfg, payload_mass):
    """Return the MJCF text of the plant with a payload of payload_mass (kg)."""
    a = np.reshape(cfg.exit_points, (3, 2))
    b = np.reshape(cfg.anchor_points, (3, 2))
    hx, hy = cfg.hoist_point
    cx, cy = np.add(cfg.center_of_mass, cfg.mass_offset)
    d = 1.0 / cfg.loop_ratio
    armature = cfg.drum_inertia * (cfg.gear_ratio / cfg.hoist_drum_radius) ** 2
    ml = max(payload_mass, cfg.min_payload_mass)
    ip = cfg.platform_inertia
    sites = ''.join(f'<site name="A{i + 1}" pos="{x} 0 {y}"/>' for i, (x, y) in enumerate(a))
    bsites = ''.join(f'<site name="B{i + 1}" pos="{x} 0 {y}"/>' for i, (x, y) in enumerate(b))
    k = cfg.stiffness
    return f'''<mujoco model="cdpc_plant">
  <compiler angle="radian"/>
  <option timestep="{cfg.timestep}" gravity="0 0 -9.81" integrator="Euler">
    <flag contact="disable" energy="enable"/>
  </option>
  <worldbody>
    {sites}
    <body name="platform">
      <joint name="px" type="slide" axis="1 0 0"/>
      <joint name="py" type="slide" axis="0 0 1"/>
      <joint name="theta" type="hinge" axis="0 -1 0"/>
      <inertial pos="{cx} 0 {cy}" mass="{cfg.platform_mass}" diaginertia="{ip} {ip} {ip}"/>
      {bsites}
      <body name="rope" pos="{hx} 0 {hy}">
        <joint name="swing" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <site name="H" pos="0 0 0"/>
        <site name="S" pos="0 0 {-HOIST_DEPTH}"/>
        <body name="payload">
          <joint name="hoist" type="slide" axis="0 0 -1" armature="{armature}"/>
          <inertial pos="0 0 0" mass="{ml}" diaginertia="1e-9 1e-9 1e-9"/>
          <site name="E" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="cable1" stiffness="{k[0]}" springlength="0 1">
      <site site="A1"/><site site="B1"/><pulley divisor="{d}"/><site site="S"/><site site="E"/>
    </spatial>
    <spatial name="cable2" stiffness="{k[1]}" springlength="0 1">
      <site site="A2"/><site site="B2"/><pulley divisor="{d}"/><site site="H"/><site site="E"/>
    </spatial>
    <spatial name="cable3" stiffness="{k[2]}" springlength="0 1">
      <site site="A3"/><site site="B3"/>
    </spatial>
  </tendon>
  <actuator>
    <velocity name="damper1" tendon="cable1" kv="1"/>
    <velocity name="damper2" tendon="cable2" kv="1"/>
    <velocity name="damper3" tendon="cable3" kv="1"/>
  </actuator>
</mujoco>'''


__all__ = ['HOIST_DEPTH', 'mjcf', 'PlantConfig']
