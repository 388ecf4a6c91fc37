# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A simulated measuring instrument: a camera or laser tracker that sees a marker on the payload.

It sees what a real one would, not the plant's truth: a marker mounted on the payload at
``marker`` from its reference point (m, base-frame axes: the payload hangs plumb, its swing of a
fraction of a degree neglected), in a frame of its own placed at ``pose`` = (x, y, angle) in
``cdpc_base`` (m, m, rad about the base frame's z: X_base = R(angle) X_frame + (x, y)), every
coordinate with Gaussian noise of ``noise`` (m, standard deviation), at ``rate`` Hz, each
observation stamped when it was taken and published ``latency`` s later. With ``platform`` it
also sees the platform's reference point P and inclination (``angle_noise``, rad).
"""

from dataclasses import dataclass
import math

import numpy as np

from cdpc_ros.model.geometry import from_frame, to_frame


@dataclass(frozen=True)
class ObserverConfig:
    """What the instrument is and where it stands (see the module docstring)."""

    frame: str = 'cdpc_tracker'
    pose: tuple = (1.6, 0.3, -0.15)
    marker: tuple = (0.0, 0.05)
    noise: float = 0.0003
    angle_noise: float = 0.0015
    rate: float = 50.0
    latency: float = 0.02
    platform: bool = True
    seed: int = 0

    def __post_init__(self):
        if not self.frame or not self.frame.replace('_', '').replace('/', '').isalnum():
            raise ValueError(f"observer.frame must be a frame name, got {self.frame!r}")
        for name, n in (('pose', 3), ('marker', 2)):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(float(x)) for x in v):
                raise ValueError(f'observer.{name} must be {n} finite numbers, got {list(v)}')
        for name in ('noise', 'angle_noise', 'latency'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'observer.{name} must be a finite number >= 0, got {v}')
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f'observer.rate must be > 0 Hz, got {self.rate}')


#: The instrument's parameters (node ``cdpc_plant``, read at start): rows of
#: cdpc_ros.ros.parameters.declare_table.
PARAMETERS = [
    ('observer.frame', ObserverConfig.frame,
     "frame_id of cdpc/payload_observed and cdpc/platform_observed: the instrument's own",
     dict(read_only=True)),
    ('observer.pose', list(ObserverConfig.pose),
     'where that frame is in cdpc_base: x, y (m) and its angle about z (rad)',
     dict(read_only=True)),
    ('observer.marker', list(ObserverConfig.marker),
     "the marker seen, from the payload's reference point in base-frame axes (m)",
     dict(read_only=True)),
    ('observer.noise', ObserverConfig.noise,
     'standard deviation of each observed coordinate (m)', dict(read_only=True, low=0.0)),
    ('observer.angle_noise', ObserverConfig.angle_noise,
     "standard deviation of the platform's observed inclination (rad)",
     dict(read_only=True, low=0.0)),
    ('observer.rate', ObserverConfig.rate,
     'observations per second (Hz), at most the simulated crane\'s --rate',
     dict(read_only=True, low=0.0)),
    ('observer.latency', ObserverConfig.latency,
     'from taking an observation (its stamp) to publishing it (s), to within a period of the '
     'simulated crane\'s --rate',
     dict(read_only=True, low=0.0)),
    ('observer.platform', ObserverConfig.platform,
     "also publish the platform's observed pose (cdpc/platform_observed)",
     dict(read_only=True)),
    ('observer.seed', ObserverConfig.seed, 'seed of the noise', dict(read_only=True)),
]


def observer_config(values):
    """Build the ObserverConfig of ``{parameter name: value}`` (:data:`PARAMETERS`' names).

    Raises
    ------
    ValueError
        Naming the parameter that is not what an instrument can be.
    """
    v = {name.split('.', 1)[1]: value for name, value in values.items()}
    return ObserverConfig(
        frame=str(v['frame']), pose=tuple(float(x) for x in v['pose']),
        marker=tuple(float(x) for x in v['marker']), noise=float(v['noise']),
        angle_noise=float(v['angle_noise']), rate=float(v['rate']),
        latency=float(v['latency']), platform=bool(v['platform']), seed=int(v['seed']))


@dataclass(frozen=True)
class Observation:
    """One observation, in the instrument's frame: when it was taken and when it is published."""

    stamp: float
    publish_at: float
    marker: np.ndarray
    platform: tuple | None     # (P as (2,) array, inclination in rad) or None


class Observer:
    """Turn plant samples into the instrument's observations (its rate, noise and latency)."""

    def __init__(self, cfg: ObserverConfig):
        self.cfg = cfg
        self._rng = np.random.default_rng(cfg.seed)
        self._next = None

    def observe(self, when, payload, p, theta):
        """Return the Observation of a sample at ``when`` (s), or None between two of its own.

        ``payload``, ``p``: the payload's and the platform's reference points in cdpc_base (m);
        ``theta``: the platform's inclination (rad).
        """
        period = 1.0 / self.cfg.rate
        if self._next is not None and when < self._next - 1e-9:
            return None
        self._next = when + period if self._next is None or when - self._next > period \
            else self._next + period
        cfg = self.cfg
        seen = to_frame(cfg.pose, np.add(payload, cfg.marker)) + self._rng.normal(0, cfg.noise, 2)
        platform = None
        if cfg.platform:
            platform = (to_frame(cfg.pose, p) + self._rng.normal(0, cfg.noise, 2),
                        float(theta) - cfg.pose[2] + self._rng.normal(0, cfg.angle_noise))
        return Observation(when, when + cfg.latency, seen, platform)


__all__ = ['from_frame', 'Observation', 'observer_config', 'Observer', 'ObserverConfig',
           'PARAMETERS', 'to_frame']
