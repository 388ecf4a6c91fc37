# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""statics_node: tension distribution, inclination and workspace services of the crane.

Services (relative names, so a namespace or remapping moves them):
``cdpc/distribute_tensions``, ``cdpc/compute_inclination``, ``cdpc/compute_workspace``.
Every request that cannot be answered gets ``success: false`` and a message; the node keeps
serving.
"""

import collections
import math
import time

from cdpc_interfaces.srv import ComputeInclination, ComputeWorkspace, DistributeTensions
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from cdpc_ros.ros.conversions import xy_to_point
from cdpc_ros.model import inclination as inc
from cdpc_ros.model import statics
from cdpc_ros.model import workspace as ws
from cdpc_ros.model.params import check_finite, check_mass
from cdpc_ros.ros.parameters import declare_crane_parameters, declare_table
from cdpc_ros.ros.spin import executor_row, run
from cdpc_ros.ros.diagnostics import Diagnostics

METHODS = ('exact', 'icr')


#: Largest workspace.max_points: a grid that answers within about 1.5 s on the 2-core test
#: machine (400 x 400 points of the full model take 1.05 s, bench/model_bench.py); a larger one
#: would hold every request queued behind it.
MAX_GRID_POINTS = 250_000


#: The statics node's own parameters (cdpc_ros.ros.parameters.declare_table's rows).
PARAMETERS = (
    ('inclination_method', 'exact', 'default method of compute_inclination when the request '
     'names none', dict(values=METHODS, effect='at the next request')),
    ('workspace.max_points', 250000, 'largest workspace grid a request may ask for (250000 '
     'points answer in about 1.5 s on the 2-core test machine)',
     dict(low=1, high=MAX_GRID_POINTS, integer=True, effect='at the next request')),
    ('workspace.y_min', 0.0, 'lowest platform height of the workspace grid (m): the floor',
     dict(effect='at the next request')),
    ('diagnostics_period', 1.0, 'period of the /diagnostics status (s)',
     dict(read_only=True, low=0.01, high=60.0)),
    # rclpy's EventsExecutor: about 0.06 ms less per call than the SingleThreadedExecutor,
    # which visits all 19 of this node's entities in Python at every wake (bench/ros_bench.py);
    # 'single' falls back on it
    executor_row('events'),
)


class StaticsNode(Node):
    """Serve the crane's static model (cdpc_ros.model) over ROS 2 services."""

    def __init__(self, **kwargs):
        super().__init__('statics', **kwargs)
        self.crane = declare_crane_parameters(self)
        declare_table(self, PARAMETERS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._stats = {'served': 0, 'failed': 0, 'last_error': ''}
        self._started = time.monotonic()
        self._durations = collections.deque(maxlen=1000)   # seconds per request, last 1000
        self.create_service(DistributeTensions, 'cdpc/distribute_tensions',
                            self._guard(self._distribute_tensions))
        self.create_service(ComputeInclination, 'cdpc/compute_inclination',
                            self._guard(self._compute_inclination))
        self.create_service(ComputeWorkspace, 'cdpc/compute_workspace',
                            self._guard(self._compute_workspace))
        self._diagnostics = Diagnostics(self)
        self.create_timer(self.get_parameter('diagnostics_period').value, self._publish_status)
        self.get_logger().info('statics node serving cdpc/distribute_tensions, '
                               'cdpc/compute_inclination, cdpc/compute_workspace')

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == 'inclination_method' and p.value not in METHODS:
                return SetParametersResult(
                    successful=False, reason=f'inclination_method must be one of {METHODS}')
            if p.name == 'workspace.y_min' and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason='workspace.y_min must be finite')
        return SetParametersResult(successful=True)

    def _guard(self, handler):
        """Wrap a handler: any error becomes success false with its message, never a crash."""
        def callback(request, response):
            t0 = time.perf_counter()
            try:
                handler(request, response)
                response.success = True
                response.message = ''
                self._stats['served'] += 1
            except Exception as err:  # noqa: B902 - a request must never kill the node
                kind = type(response)
                response = kind()
                response.success = False
                response.message = str(err) if isinstance(err, ValueError) else \
                    f'internal error: {type(err).__name__}: {err}'
                self._stats['failed'] += 1
                self._stats['last_error'] = response.message
                if not isinstance(err, ValueError):
                    self.get_logger().error(response.message)
            self._durations.append(time.perf_counter() - t0)
            return response
        return callback

    def _distribute_tensions(self, req, res):
        check_mass('payload mass', req.payload_mass, self.crane.max_payload)
        eq = statics.stable_equilibrium(self.crane, (req.x, req.y), req.payload_mass)
        res.tensions = eq.tensions              # float64 arrays of the fields' sizes
        res.theta = eq.theta
        res.delta_t = eq.delta_t
        res.margin, res.feasible = statics.tension_margin(self.crane, eq.tensions)
        res.stiffness = eq.stiffness.ravel()
        res.stable = eq.stable

    def _compute_inclination(self, req, res):
        check_mass('payload mass', req.payload_mass, self.crane.max_payload)
        method = req.method or self.get_parameter('inclination_method').value
        r = inc.inclination(self.crane, (req.x, req.y), req.payload_mass, req.hoist_length,
                            method)
        res.theta_natural = r.theta_natural
        res.theta_loaded = r.theta_loaded
        res.theta_parasitic = r.theta_parasitic
        res.roots_natural = list(r.roots_natural)
        res.roots_loaded = list(r.roots_loaded)
        res.end_effector_natural = xy_to_point(r.end_effector_natural)
        res.end_effector_loaded = xy_to_point(r.end_effector_loaded)
        res.positioning_error = r.positioning_error

    def _compute_workspace(self, req, res):
        crane = self.crane
        m = check_finite('total mass', req.total_mass)
        if m < crane.mass:
            raise ValueError(f'total mass {m} kg is less than the platform mass {crane.mass} kg')
        check_mass('payload mass (total minus platform)', m - crane.mass, crane.max_payload)
        step = check_finite('resolution', req.resolution)
        if step <= 0:
            raise ValueError(f'resolution must be > 0 m, got {step}')
        lo, hi = crane.frame_x
        y_min = self.get_parameter('workspace.y_min').value
        y_max = float(np.max(crane.a[:, 1]))
        nx = int(math.floor((hi - lo) / step)) + 1
        if not y_min < y_max:
            raise ValueError(f'workspace.y_min {y_min} m is not below the exit points at '
                             f'{y_max} m: the grid would be empty (set it to the floor height)')
        ny = int(math.floor((y_max - y_min) / step)) + 1
        limit = self.get_parameter('workspace.max_points').value
        if nx * ny > limit:
            raise ValueError(f'resolution {step} m asks for {nx} x {ny} points, more than '
                             f'workspace.max_points = {limit}')
        height = ws.required_height(crane, m, req.max_payload_height)
        res.required_ceiling_distance = height.ceiling_distance
        res.required_building_height = height.building_height
        bx, y12, y3 = ws.boundary_curves(crane, m)
        res.boundary_x, res.boundary_y12, res.boundary_y3 = bx.tolist(), y12.tolist(), y3.tolist()
        gx = lo + step * np.arange(nx)
        gy = y_min + step * np.arange(ny)
        feasible, _, _ = ws.workspace_grid(crane, m - crane.mass, gx, gy)
        res.grid_x, res.grid_y = gx.tolist(), gy.tolist()
        res.feasible = feasible.ravel().tolist()

    def _publish_status(self):
        s = self._stats
        level = 'OK' if not s['failed'] else 'WARN'
        self._diagnostics.publish([('services', level,
                                    f"{s['served']} served, {s['failed']} refused",
                                    {'served': s['served'], 'refused': s['failed'],
                                     'handler_ms_p50': self._percentile_ms(50),
                                     'handler_ms_p99': self._percentile_ms(99),
                                     'last_refusal': s['last_error'],
                                     'uptime_s': f'{time.monotonic() - self._started:.0f}'})])

    def _percentile_ms(self, q):
        return f'{np.percentile(self._durations, q) * 1e3:.3f}' if self._durations else 'n/a'


def main(args=None):
    """Run the statics node (``ros2 run cdpc_ros statics_node``)."""
    raise SystemExit(run(StaticsNode, args))


if __name__ == '__main__':
    main()
