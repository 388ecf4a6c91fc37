# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The payload's sway at place, by shaper and payload, on the plant without timing or drives.

The demo's pick-and-place (from (-0.5, 0.9) empty, pick (-0.5, 0.6), place (0.45, 0.9)) planned
with the kinematics node's default parameters, per compensation and shaping, played on the MuJoCo
plant by cdpc_ros.sim.replay: every 5 ms the inverse kinematics of the plan's task state, the
winches paying out linearly in between. The columns are the demo's: the cycle time (and its
ratio to the exact, unshaped cycle), the peak-to-peak x sway over the place dwell and the mean's
distance from the place point. ``make demo`` measures the same with the drives, the CAN bus and
real time in the loop. With ``--drives`` each plan is also played through the bridge's CANopen
master and the simulated CiA 402 drives in lockstep (cdpc_ros.sim.replay.replay_through_drives),
planned from the pose the crane powers on in near the start, as the kinematics node plans from
the measured winch angles.

``scripts/with_env.sh python scripts/sway_table.py [--drives]`` prints it (one minute; four with
the drives).
"""

import argparse

from cdpc_ros.planning import trajectory as tj
from cdpc_ros.timing.loop import run_to_end
from cdpc_ros.planning.motion import Planner
from cdpc_ros.paths import config_path, default_crane
from cdpc_ros.canopen_master.config import read_drives_yaml
from cdpc_ros.sim.plant_model import PlantConfig
from cdpc_ros.sim.replay import place_sway, replay, replay_through_drives

START, PICK, PLACE = (-0.5, 0.9), (-0.5, 0.6), (0.45, 0.9)
LIMITS = tj.Limits((0.5, 0.2, 0.15), (1.0, 0.5, 0.4), (5.0, 2.5, 2.0))


def pick_and_place(crane, shaping, mass, mode='exact', start=None):
    """Return the demo's pick-and-place plan for one shaper and payload (kg).

    From the task state ``start`` ``(E_x, P_y, h_l)``; None: the demo's start point.
    """
    planner = Planner(crane, mode, LIMITS, shaping)
    if start is None:
        start, _ = planner.task_point(START, 0.0, planner.travel_height)
    return run_to_end(planner.pick_and_place(start, 0.0, PICK, PLACE, mass))


def row(crane, cfg, configs, mode, shaping, mass):
    """(cycle time s, sway p-p m, error at place m, the same two through the drives)."""
    plan = pick_and_place(crane, shaping, mass, mode)
    times, payload = replay(crane, cfg, plan, mode)
    sway, error = place_sway(plan, times, payload, PLACE)
    if configs is None:
        return plan.duration, sway, error, None, None
    cycle = plan.duration
    plan, times, payload = replay_through_drives(
        crane, cfg, configs, (*START, Planner.travel_height),
        lambda start: pick_and_place(crane, shaping, mass, mode, start), mode=mode)
    return (cycle, sway, error) + place_sway(plan, times, payload, PLACE)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--masses', type=float, nargs='+', default=[0.0, 5.0, 10.0])
    parser.add_argument('--runs', nargs='+',
                        default=['exact:none', 'exact:zv', 'exact:zvd', 'icr:zv', 'none:zv'],
                        help='compensation:sway_shaping of each run, as make demo takes them')
    parser.add_argument('--drives', action='store_true',
                        help='also play each plan through the CANopen master and the simulated '
                        'drives (two more columns; about 10 s a run)')
    args = parser.parse_args(argv)
    runs = [tuple(run.split(':')) for run in args.runs]
    crane, cfg = default_crane(), PlantConfig.from_yaml(config_path('crane.yaml'))
    configs = read_drives_yaml(config_path('drives.yaml')) if args.drives else None
    extra = (' | via drives: sway p-p | error', '|----------------------|---------') \
        if args.drives else ('', '')
    print('compensation | shaping |  mass |  cycle | vs unshaped |  sway p-p | error at place'
          + extra[0])
    print('-------------|---------|-------|--------|-------------|-----------|---------------'
          + extra[1])
    for mass in args.masses:
        base = pick_and_place(crane, 'none', mass).duration     # the unshaped cycle
        for mode, shaping in runs:
            cycle, sway, error, sway2, error2 = row(crane, cfg, configs, mode, shaping, mass)
            more = f' | {sway2 * 1e3:17.3f} mm | {error2 * 1e3:5.3f} mm' if configs else ''
            print(f'{mode:>12s} | {shaping:>7s} | {mass:2.0f} kg | {cycle:4.1f} s | '
                  f'{cycle / base:11.3f} | {sway * 1e3:6.3f} mm | {error * 1e3:9.3f} mm' + more)


if __name__ == '__main__':
    main()
