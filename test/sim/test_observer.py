# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The simulated instrument (cdpc_ros.sim.observer): its frame, marker, noise, rate, latency."""

import math

import numpy as np
import pytest

from cdpc_ros.sim.observer import (from_frame, observer_config, Observer, ObserverConfig,
                                   PARAMETERS, to_frame)


def test_a_point_of_the_frame_is_where_its_pose_puts_it():
    pose = (1.6, 0.3, math.radians(30.0))
    # the frame's x axis points 30 deg above the base's: (1, 0) in it is (cos, sin) from origin
    np.testing.assert_allclose(from_frame(pose, (1.0, 0.0)),
                               (1.6 + math.cos(pose[2]), 0.3 + math.sin(pose[2])))
    np.testing.assert_allclose(from_frame(pose, (0.0, 0.0)), (1.6, 0.3))
    pts = np.random.default_rng(0).normal(size=(20, 2))
    np.testing.assert_allclose(from_frame(pose, to_frame(pose, pts)), pts, atol=1e-12)
    # distances are kept (a rigid motion)
    d = np.linalg.norm(pts[1:] - pts[:-1], axis=1)
    q = to_frame(pose, pts)
    np.testing.assert_allclose(np.linalg.norm(q[1:] - q[:-1], axis=1), d)


def test_observations_see_the_marker_with_the_noise_at_the_rate_and_latency():
    cfg = ObserverConfig(pose=(1.0, -0.2, 0.4), marker=(0.01, 0.05), noise=0.0003, rate=50.0,
                         latency=0.03, seed=4)
    obs = Observer(cfg)
    payload, p, theta = np.array([0.3, 1.1]), np.array([0.1, 2.4]), 0.02
    seen = [obs.observe(t, payload, p, theta) for t in np.arange(0.0, 20.0, 0.01)]   # 100 Hz
    got = [s for s in seen if s is not None]
    assert len(got) == pytest.approx(20.0 * 50.0, abs=1)
    assert all(s.publish_at - s.stamp == pytest.approx(0.03) for s in got)
    back = from_frame(cfg.pose, np.array([s.marker for s in got])) - cfg.marker
    err = back - payload
    assert np.abs(err.mean(axis=0)).max() < 4 * 0.0003 / math.sqrt(len(got))
    assert np.std(err, axis=0) == pytest.approx([0.0003, 0.0003], rel=0.1)
    p_back = from_frame(cfg.pose, np.array([s.platform[0] for s in got]))
    assert np.abs(p_back.mean(axis=0) - p).max() < 1e-4
    assert np.mean([s.platform[1] for s in got]) + cfg.pose[2] == pytest.approx(theta, abs=2e-4)


def test_without_platform_only_the_payload_is_seen():
    obs = Observer(ObserverConfig(platform=False))
    assert obs.observe(0.0, (0.0, 1.0), (0.0, 2.4), 0.0).platform is None


@pytest.mark.parametrize('name, value, words', [
    ('observer.rate', 0.0, 'observer.rate must be > 0'),
    ('observer.noise', -1.0, 'observer.noise must be'),
    ('observer.latency', math.nan, 'observer.latency must be'),
    ('observer.pose', [1.0, 2.0], 'observer.pose must be 3'),
    ('observer.marker', [1.0, math.inf], 'observer.marker must be 2 finite'),
    ('observer.frame', 'a frame', 'observer.frame must be a frame name'),
])
def test_an_instrument_that_cannot_be_is_refused_naming_its_parameter(name, value, words):
    values = {n: d for n, d, *_ in PARAMETERS}
    assert observer_config(values) == ObserverConfig()
    values[name] = value
    with pytest.raises(ValueError, match=words):
        observer_config(values)
