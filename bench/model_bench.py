# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Model library: compensated IK per call, equilibrium solvers, workspace grid, a checked plan.

``python -m bench.model_bench [--quick]``. Baselines measured in the same run: scipy.optimize.root
on the same four equations (W t + w_e = 0, unknowns theta, t1, t2, t3) at the same tolerance, a
per-point Python loop over the workspace grid, and for the checked trajectory of the demo's
pick-and-place (planned, ZV-shaped, every sample through the exact compensated inverse
kinematics, as the kinematics node sends it to the motor bridge) its number of samples times one
warm-started inverse kinematics call.
"""

import argparse
import math
import time

import numpy as np
from scipy.optimize import root

from cdpc_ros.paths import default_crane
from cdpc_ros.model import certified as fast_path, consistency, statics, wrench
from cdpc_ros.model.kinematics import inverse_kinematics
from cdpc_ros.model.workspace import workspace_grid
from cdpc_ros.planning import trajectory as tj
from cdpc_ros.planning.motion import Planner
from cdpc_ros.timing.loop import run_to_end

#: The demo's pick-and-place with the kinematics node's default limits (start, pick, place m).
START, PICK, PLACE = (-0.5, 0.9), (-0.5, 0.6), (0.45, 0.9)
LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


def _median_us(fn, n):
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def checked_plan(crane, rate, mass=5.0):
    """Plan and check the demo's pick-and-place at ``rate`` Hz; (plan s, check s, samples)."""
    t0 = time.perf_counter()
    planner = Planner(crane, 'exact', LIMITS, 'zv')
    start, _ = planner.task_point(START, 0.0, planner.travel_height)
    plan = run_to_end(planner.pick_and_place(start, 0.0, PICK, PLACE, mass))
    t1 = time.perf_counter()
    check = tj.check_plan(crane, plan, 1.0 / rate, 'exact')
    return t1 - t0, time.perf_counter() - t1, check.samples


def main(argv=None):
    """Run the model benchmarks and print the table."""
    p = argparse.ArgumentParser()
    p.add_argument('--quick', action='store_true')
    args = p.parse_args(argv)
    crane = default_crane()
    rng = np.random.default_rng(0)
    n = 300 if args.quick else 2000

    # 1. compensated IK per call, warm started as in the control loop (exact compensation)
    targets = [(rng.uniform(-0.5, 0.5), rng.uniform(0.6, 1.4)) for _ in range(n)]
    ik0 = [inverse_kinematics(crane, t, 5.0, 2.4) for t in targets[:1]][0]
    path = [(ik0.p[0] * 0 + 0.3 * math.sin(i / 200), 1.0 + 0.1 * math.cos(i / 300))
            for i in range(n)]
    state = {'theta': ik0.theta}

    def ik(i):
        sol = inverse_kinematics(crane, path[i], 5.0, 2.4, 'exact', theta_guess=state['theta'])
        state['theta'] = sol.theta

    ik_us = _median_us(ik, n)
    ik_cold_us = _median_us(lambda i: inverse_kinematics(crane, targets[i], 5.0, 2.4), n // 5)

    # 2. equilibrium per pose: ours (local solve from theta = 0, and the full all-roots search)
    #    against scipy.optimize.root from the same start at the same tolerance
    poses = [(rng.uniform(-0.7, 0.7), rng.uniform(0.8, 2.8), rng.uniform(0, 10))
             for _ in range(n // 4)]

    def four_equations(z, x, y, m):
        return wrench.wrench_matrix(crane, (x, y), z[0]) @ z[1:] + \
            wrench.external_wrench(crane, z[0], m)

    t_scipy = _median_us(lambda i: root(four_equations, [0.0, 20.0, 20.0, 40.0],
                                        args=poses[i], tol=1e-12), len(poses))
    t_local = _median_us(lambda i: statics.equilibrium_near(
        crane, poses[i][:2], poses[i][2], 0.0, check_stability=False), len(poses))
    t_local_stab = _median_us(lambda i: statics.equilibrium_near(crane, poses[i][:2],
                                                                 poses[i][2], 0.0), len(poses))
    t_all = _median_us(lambda i: statics.equilibria(crane, poses[i][:2], poses[i][2]),
                       len(poses))

    def stable(search, i):
        try:
            search(i)
        except ValueError:   # outside the stable workspace: both searches say so
            pass

    # the distribute_tensions handler (outward float search) against the same choice made from
    # every root (vectorised scan, select_equilibrium)
    t_select = _median_us(lambda i: stable(lambda j: statics.select_equilibrium(
        statics.equilibria(crane, poses[j][:2], poses[j][2])), i), len(poses))

    def time_stable():
        return _median_us(lambda i: stable(lambda j: statics.stable_equilibrium(
            crane, poses[j][:2], poses[j][2]), i), len(poses))

    t_stable = time_stable()
    # its two paths: how often the certified Newton root answers, and the grid search alone
    table_grid = fast_path._sample_table(crane)[0]
    certified = 0
    for x, y, m in poses:
        k = consistency._Kernel(crane, m, True)
        curv = fast_path._curvature_bound(crane, k, x, y)
        certified += fast_path._certified_root(k, x, y, curv, table_grid) is not None
    certify, statics._certified_root = statics._certified_root, lambda *args: None
    try:
        t_grid_search = time_stable()
    finally:
        statics._certified_root = certify
    # roots: ours versus a 1e-4 rad scan of the same consistency function
    missed_ours = missed_scipy = total = 0
    grid = np.arange(-math.pi / 2 + 1e-9, math.pi / 2, 1e-4)
    for x, y, m in poses:
        k = consistency._Kernel(crane, m, True)
        g = consistency._consistency(k, x, y, grid, np)
        scan = grid[:-1][np.sign(g[:-1]) != np.sign(g[1:])]
        ours = np.array([e.theta for e in statics.equilibria(crane, (x, y), m)])
        sol = root(four_equations, [0.0, 20.0, 20.0, 40.0], args=(x, y, m), tol=1e-12)
        theirs = np.array([sol.x[0]]) if sol.success else np.array([])
        for r in scan:
            total += 1
            missed_ours += not (len(ours) and np.min(np.abs(ours - r)) < 2e-4)
            missed_scipy += not (len(theirs) and np.min(np.abs(theirs - r)) < 2e-4)

    # 3. workspace grid: vectorised against a per-point loop (timed on a subsample)
    side = 100 if args.quick else 400
    x = np.linspace(-1.0, 1.0, side)
    y = np.linspace(0.3, 2.95, side)
    t0 = time.perf_counter()
    workspace_grid(crane, 5.0, x, y)
    t_grid = time.perf_counter() - t0
    sub = [(rng.uniform(-1, 1), rng.uniform(0.3, 2.95)) for _ in range(200)]
    t0 = time.perf_counter()
    for px, py in sub:
        try:
            eq = statics.stable_equilibrium(crane, (px, py), 5.0)
            statics.tension_margin(crane, eq.tensions)
        except ValueError:
            pass
    t_loop = (time.perf_counter() - t0) / len(sub) * side * side

    plans = {rate: min((checked_plan(crane, rate) for _ in range(1 if args.quick else 3)),
                       key=lambda r: r[0] + r[1]) for rate in (100.0, 200.0)}

    print('\n== model library (bench/model_bench.py) ==')
    print(f'compensated IK, exact, warm start:  median {ik_us:8.1f} us/call   (goal <= 100 us)')
    print(f'compensated IK, exact, cold start:  median {ik_cold_us:8.1f} us/call')
    print(f'scipy.optimize.root, 4 equations:   median {t_scipy:8.1f} us/pose  (baseline)')
    print(f'equilibrium_near (local, theta):    median {t_local:8.1f} us/pose  '
          f'-> {t_scipy / t_local:5.1f}x faster (goal >= 10x)')
    print(f'  ... with the stability check:      median {t_local_stab:8.1f} us/pose  '
          f'-> {t_scipy / t_local_stab:5.1f}x faster')
    print(f'equilibria (every root):            median {t_all:8.1f} us/pose  '
          f'-> {t_scipy / t_all:5.1f}x faster')
    print(f'select_equilibrium(equilibria):     median {t_select:8.1f} us/pose  (baseline)')
    print(f'stable_equilibrium (the service):   median {t_stable:8.1f} us/pose  '
          f'-> {t_select / t_stable:5.1f}x faster; certified Newton root at {certified} of '
          f'{len(poses)} poses')
    print(f'  ... its grid search alone:         median {t_grid_search:8.1f} us/pose  '
          f'-> {t_select / t_grid_search:5.1f}x faster')
    print(f'roots of a 1e-4 rad scan: {total}; missed by equilibria: {missed_ours}, '
          f'by scipy root: {missed_scipy}')
    print(f'workspace {side}x{side}: vectorised {t_grid:6.2f} s ({side * side / t_grid:9.0f} '
          f'poses/s), per-point loop {t_loop:7.1f} s -> {t_loop / t_grid:5.0f}x '
          f'(goal 400x400 <= 2 s)')
    for rate, (t_plan, t_check, samples) in plans.items():
        model = samples * ik_us * 1e-6
        print(f'checked trajectory, demo pick-and-place at {rate:3.0f} Hz: {samples} samples, '
              f'plan {t_plan * 1e3:5.1f} ms + check {t_check * 1e3:6.1f} ms = '
              f'{(t_plan + t_check) * 1e3:6.1f} ms; {samples} x one IK call {model * 1e3:6.1f} ms '
              f'(baseline) -> {(t_plan + t_check) / model:4.2f}x (goal 200 Hz <= 100 ms)')
    return {'ik_us': ik_us, 'scipy_us': t_scipy, 'local_us': t_local, 'all_us': t_all,
            'stable_us': t_stable, 'select_us': t_select, 'grid_search_us': t_grid_search,
            'certified': certified,
            'missed': missed_ours, 'grid_s': t_grid, 'loop_s': t_loop, 'plans': plans}


if __name__ == '__main__':
    main()
