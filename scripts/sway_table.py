# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The payload's sway at place, by shaper and payload, on the plant without timing or drives.

The demo's pick-and-place (from (-0.5, 0.9) empty, pick (-0.5, 0.6), place (0.45, 0.9)) planned
with the kinematics node's default parameters, per compensation and shaping, played on the MuJoCo
plant by cdpc_ros.sim.replay: every 5 ms the inverse kinematics of the plan's task state, the
winches paying out linearly in between. The columns are the demo's: the cycle time (and its
ratio to the exact, unshaped cycle), the peak-to-peak x sway over the place dwell and the mean's
distance from the place point. ``make demo`` measures the same with the drives, the CAN bus and
real time in the loop.

``scripts/with_env.sh python scripts/sway_table.py`` prints it (about a minute).
"""

import argparse

from cdpc_ros import trajectory as tj
from cdpc_ros.loop import run_to_end
from cdpc_ros.motion import Planner
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.sim.plant import PlantConfig
from cdpc_ros.sim.replay import place_sway, replay

START, PICK, PLACE = (-0.5, 0.9), (-0.5, 0.6), (0.45, 0.9)
LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


def pick_and_place(crane, shaping, mass, mode='exact'):
    """Return the demo's pick-and-place plan for one shaper and payload (kg)."""
    planner = Planner(crane, mode, LIMITS, shaping)
    start, _ = planner.task_point(START, 0.0, planner.travel_height)
    return run_to_end(planner.pick_and_place(start, 0.0, PICK, PLACE, mass))


def row(crane, cfg, mode, shaping, mass):
    """(cycle time s, sway p-p m, error at place m) of one run."""
    plan = pick_and_place(crane, shaping, mass, mode)
    times, payload = replay(crane, cfg, plan, mode)
    sway, error = place_sway(plan, times, payload, PLACE)
    return plan.duration, sway, error


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--masses', type=float, nargs='+', default=[0.0, 5.0, 10.0])
    parser.add_argument('--runs', nargs='+',
                        default=['exact:none', 'exact:zv', 'exact:zvd', 'icr:zv', 'none:zv'],
                        help='compensation:sway_shaping of each run, as make demo takes them')
    args = parser.parse_args(argv)
    runs = [tuple(run.split(':')) for run in args.runs]
    crane, cfg = default_crane(), PlantConfig.from_yaml(config_path('crane.yaml'))
    print('compensation | shaping |  mass |  cycle | vs unshaped |  sway p-p | error at place')
    print('-------------|---------|-------|--------|-------------|-----------|---------------')
    for mass in args.masses:
        base = row(crane, cfg, 'exact', 'none', mass)[0]
        for mode, shaping in runs:
            cycle, sway, error = row(crane, cfg, mode, shaping, mass)
            print(f'{mode:>12s} | {shaping:>7s} | {mass:2.0f} kg | {cycle:4.1f} s | '
                  f'{cycle / base:11.3f} | {sway * 1e3:6.3f} mm | {error * 1e3:9.3f} mm')


if __name__ == '__main__':
    main()
